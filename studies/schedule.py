"""Counterbalanced schedules: which participant sees which condition in which trial.

* A block whose conditions are each shown once uses a balanced Latin square (Williams design): every
  condition appears in every position equally often and follows every other condition equally often
  (n orders for an even number of conditions, 2n for an odd number).
* A block with repeats (operator recognition: each setting twice) uses every distinct order of the
  multiset (6 for operator/model x 2).

Orders are dealt to participants in shuffled cycles, so order counts differ by at most one and are equal
when the number of participants is a multiple of the number of orders (the schedule says whether they are).
The seed chooses the relabelling of the square and the dealing; the same seed gives the same schedule.
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass

import numpy as np

from studies.protocol import Block, Protocol


@dataclass(frozen=True)
class Trial:
    """One scheduled trial. ``trial`` is 1-based within the participant's block; ``order`` indexes the
    block's list of orders."""

    participant: str
    block: str
    trial: int
    condition: str
    seconds: float
    order: int


@dataclass(frozen=True)
class Schedule:
    protocol: str
    seed: int
    participants: tuple[str, ...]
    trials: tuple[Trial, ...]
    order_counts: dict[str, tuple[int, ...]]

    def balanced(self, block: str) -> bool:
        return len(set(self.order_counts[block])) == 1

    def of(self, participant: str, block: str | None = None) -> list[Trial]:
        return [t for t in self.trials if t.participant == participant and (block is None or t.block == block)]


def williams_square(n: int) -> list[list[int]]:
    """Balanced Latin square rows over ``0..n-1`` (first-order carry-over balanced)."""
    if n < 1:
        raise ValueError("n must be positive")
    first = [0]
    lo, hi = 1, n - 1
    for k in range(1, n):
        if k % 2:
            first.append(lo)
            lo += 1
        else:
            first.append(hi)
            hi -= 1
    rows = [[(x + r) % n for x in first] for r in range(n)]
    if n % 2:
        rows += [list(reversed(row)) for row in rows]
    return rows


def block_orders(block: Block, rng: np.random.Generator) -> list[tuple[str, ...]]:
    """Every order of a block's trials (see the module docstring), conditions relabelled by ``rng``."""
    conds = list(block.conditions)
    if block.repeats == 1:
        perm = rng.permutation(len(conds))
        return [tuple(conds[perm[i]] for i in row) for row in williams_square(len(conds))]
    items = [c for c in conds for _ in range(block.repeats)]
    return sorted(set(itertools.permutations(items)))


def participant_ids(n: int) -> tuple[str, ...]:
    width = max(2, len(str(n)))
    return tuple(f"P{i + 1:0{width}d}" for i in range(n))


def make_schedule(protocol: Protocol, participants: int | None = None, seed: int = 0) -> Schedule:
    n = protocol.participants if participants is None else participants
    if n < 1:
        raise ValueError("participants must be at least 1")
    rng = np.random.default_rng(seed)
    ids = participant_ids(n)
    trials: list[Trial] = []
    counts: dict[str, tuple[int, ...]] = {}
    for block in protocol.blocks:
        orders = block_orders(block, rng)
        dealt: list[int] = []
        while len(dealt) < n:
            dealt += [int(i) for i in rng.permutation(len(orders))]
        dealt = dealt[:n]
        counts[block.id] = tuple(dealt.count(i) for i in range(len(orders)))
        for pid, o in zip(ids, dealt):
            trials += [Trial(pid, block.id, k + 1, c, block.trial_seconds, o) for k, c in enumerate(orders[o])]
    trials.sort(key=lambda t: (ids.index(t.participant), [b.id for b in protocol.blocks].index(t.block), t.trial))
    return Schedule(protocol.name, seed, ids, tuple(trials), counts)
