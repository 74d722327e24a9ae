"""Data-parallel training under ``torchrun``: the process group, the rank's share of a batch, agreement.

``torchrun --nproc_per_node=P -m autoop train ...`` starts P copies of the same command with ``WORLD_SIZE``,
``RANK``, ``LOCAL_RANK``, ``MASTER_ADDR`` and ``MASTER_PORT`` set. :func:`world_from_env` reads them;
:class:`World` then joins the ``gloo`` process group (CPU), and the trainer wraps its model in
``DistributedDataParallel`` (gradients averaged over the ranks in the backward pass). Every rank draws the
same global batch of ``batch_size`` windows and the same augmentation of it, and trains on its own
contiguous slice (``batch_size / P`` windows); only rank 0 writes files and shows a progress bar. Without
``WORLD_SIZE`` (or with 1) nothing here is used and training is the single-process loop, bit for bit.
See docs/scaling.md.
"""

from __future__ import annotations

import os
from collections.abc import Mapping
from dataclasses import dataclass

import torch

from autoop.train.config import ConfigError


@dataclass(frozen=True)
class World:
    """This process's place among the training processes (``size == 1``: a plain single-process run)."""

    rank: int = 0
    size: int = 1
    local_rank: int = 0

    @property
    def distributed(self) -> bool:
        return self.size > 1

    @property
    def main(self) -> bool:
        """Whether this process writes the run directory and reports progress (rank 0)."""
        return self.rank == 0

    def share(self, batch: int, windows: int | None = None) -> slice:
        """This rank's contiguous slice of a global batch of ``batch`` windows (ConfigError if uneven;
        ``windows``: the training windows, named in the error when they are what limits the batch)."""
        if batch % self.size:
            limit = f" (the training set has only {windows} windows)" if windows == batch else ""
            raise ConfigError(f"batch of {batch} windows{limit} does not split evenly over WORLD_SIZE={self.size} "
                              f"training processes; choose a batch_size divisible by {self.size}"
                              + (" and no larger than the training windows" if limit else ""))
        n = batch // self.size
        return slice(self.rank * n, (self.rank + 1) * n)

    def reduce(self, values: Mapping[str, float], stop: bool) -> tuple[dict[str, float], bool]:
        """The mean of ``values`` over the ranks, and whether any rank asked to stop (one all-reduce)."""
        import torch.distributed as dist

        t = torch.tensor([*values.values(), float(stop)], dtype=torch.float64)
        dist.all_reduce(t)
        mean = (t[:-1] / self.size).tolist()
        return dict(zip(values, mean, strict=True)), bool(t[-1] > 0)

    def barrier(self) -> None:
        """Wait for every rank (a no-op in a single process): no rank returns before rank 0 has saved."""
        if self.distributed:
            import torch.distributed as dist

            dist.barrier()


def world_from_env(env: Mapping[str, str] | None = None) -> World:
    """The :class:`World` of ``torchrun``'s variables (a single process when ``WORLD_SIZE`` is unset)."""
    env = os.environ if env is None else env

    def get(name: str, default: int) -> int:
        raw = env.get(name)
        if raw is None or raw == "":
            return default
        try:
            return int(raw)
        except ValueError:
            raise ConfigError(f"environment variable {name}={raw!r} is not an integer") from None

    size = get("WORLD_SIZE", 1)
    rank = get("RANK", 0)
    local = get("LOCAL_RANK", rank)
    if size < 1:
        raise ConfigError(f"WORLD_SIZE={size}: expected a positive integer")
    if not 0 <= rank < size:
        raise ConfigError(f"RANK={rank} is outside 0..{size - 1} (WORLD_SIZE={size})")
    return World(rank, size, local)


def join(world: World) -> bool:
    """Join the ``gloo`` process group of ``world`` unless already joined; True if this call joined it
    (the caller then leaves it with ``torch.distributed.destroy_process_group``)."""
    import torch.distributed as dist

    if not world.distributed:
        return False
    if dist.is_initialized():
        if dist.get_world_size() != world.size or dist.get_rank() != world.rank:
            raise ConfigError(f"the process group already joined (rank {dist.get_rank()} of "
                              f"{dist.get_world_size()}) is not WORLD_SIZE={world.size}, RANK={world.rank}")
        return False
    missing = [v for v in ("MASTER_ADDR", "MASTER_PORT") if not os.environ.get(v)]
    if missing:
        raise ConfigError(f"WORLD_SIZE={world.size} but {' and '.join(missing)} unset: start distributed "
                          "training with torchrun (docs/scaling.md)")
    dist.init_process_group("gloo", rank=world.rank, world_size=world.size)
    return True


class LossModule(torch.nn.Module):
    """``model.loss`` as a module's forward, so that ``DistributedDataParallel`` sees the loss computation."""

    def __init__(self, model: torch.nn.Module) -> None:
        super().__init__()
        self.model = model

    def forward(self, batch: dict[str, torch.Tensor], generator: torch.Generator) -> dict[str, torch.Tensor]:
        return self.model.loss(batch, generator=generator)


def wrap(model: torch.nn.Module) -> torch.nn.Module:
    """``model``'s loss inside ``DistributedDataParallel`` (CPU; parameters unused in a step, such as those of
    a dropped condition, are allowed)."""
    from torch.nn.parallel import DistributedDataParallel

    return DistributedDataParallel(LossModule(model), find_unused_parameters=True)
