"""Who drove which frames of a teleoperated episode, and which frames are the operator's labels.

A teleoperation session (:mod:`autoop.teleop`) records, in the episode metadata (``meta.extra``), frame
intervals as ``[[start, stop], ...]``: half-open ``[start, stop)`` frame indices of the episode, sorted,
disjoint:

* ``"interventions"``: present only when a model was in the loop (shared autonomy): the frames the
  *operator* drove after taking over; every other frame is the model's command.
* ``"deadman"``: the frames where the dead-man was released: no command reached the robot and the
  recorded command is what the robot's safety layer sent (the ramp to the safe stand).

:func:`label_mask` says which frames are the operator's own choice: every frame, minus the model's frames
where ``interventions`` is present, minus the dead-man frames. Training cuts a window only where its N
future frames all are (:func:`autoop.train.windows.make_windows`): human-gated data aggregation (the
operator is the expert where he took over). An episode without these keys (a collection, an import) is
all labels, as before.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from autoop.errors import DatasetError

#: ``meta.extra`` keys of the frame intervals.
INTERVENTIONS_KEY: str = "interventions"
DEADMAN_KEY: str = "deadman"


def intervals(mask: Sequence[bool] | np.ndarray) -> list[list[int]]:
    """The runs of True in ``mask`` as half-open ``[start, stop)`` frame intervals."""
    m = np.asarray(mask, dtype=bool).astype(np.int8)
    edges = np.diff(np.concatenate([[0], m, [0]]))
    starts, stops = np.flatnonzero(edges == 1), np.flatnonzero(edges == -1)
    return [[int(a), int(b)] for a, b in zip(starts, stops)]


def mask_of(spans: Any, n: int, where: str = "episode", key: str = INTERVENTIONS_KEY) -> np.ndarray:
    """The ``(n,)`` bool mask of intervals ``spans``; refused unless sorted, disjoint and inside ``0..n``."""
    out = np.zeros(n, dtype=bool)
    if not isinstance(spans, list):
        raise DatasetError(where, f"meta.extra {key!r}: expected a list of [start, stop] frames, got {spans!r}")
    last = 0
    for s in spans:
        ok = (isinstance(s, list) and len(s) == 2 and all(isinstance(v, int) and not isinstance(v, bool) for v in s))
        if not ok or not (last <= s[0] < s[1] <= n):
            raise DatasetError(where, f"meta.extra {key!r}: {s!r} is not a sorted, disjoint [start, stop) interval "
                                      f"of frames in 0..{n}")
        out[s[0]:s[1]] = True
        last = s[1]
    return out


def label_mask(extra: Mapping[str, Any], n: int, where: str = "episode") -> np.ndarray | None:
    """``(n,)`` bool: the frames that are the operator's own commands; None when all are (no intervals)."""
    if INTERVENTIONS_KEY not in extra and DEADMAN_KEY not in extra:
        return None
    labels = (mask_of(extra[INTERVENTIONS_KEY], n, where, INTERVENTIONS_KEY) if INTERVENTIONS_KEY in extra
              else np.ones(n, dtype=bool))
    if DEADMAN_KEY in extra:
        labels &= ~mask_of(extra[DEADMAN_KEY], n, where, DEADMAN_KEY)
    return labels


def windows_with_labels(labels: np.ndarray | None, starts: np.ndarray, future: int) -> np.ndarray:
    """Of window starts ``k`` (first future frame), those whose frames ``k..k+future-1`` are all labels."""
    if labels is None:
        return starts
    bad = np.concatenate([[0], np.cumsum(~labels)])
    return starts[bad[starts + future] - bad[starts] == 0]
