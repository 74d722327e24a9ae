"""The behavior player every robot uses: one clip at a time, timed by the catalog, blended at both ends.

A robot's clips are functions of the phase (0..1 over the behavior's nominal duration, from
:mod:`interface.behaviors`) returning offsets in whatever form its controller uses; the player returns the
offsets with their blend weight (a smoothstep over ``blend`` seconds at the start and the end), so starting
or ending a clip never jumps a joint target. A start while another clip plays is refused (False), and the
adapter reports it.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from typing import Generic, TypeVar

import numpy as np

from interface import behavior

T = TypeVar("T")


class ClipPlayer(Generic[T]):
    def __init__(self, clips: Mapping[str, Callable[[float], T]], blend: float = 0.2) -> None:
        self.clips = clips
        self.blend = blend
        self.name: str | None = None
        self.t = 0.0
        self.duration = 0.0

    def start(self, name: str) -> bool:
        """Start ``name``; False while another clip plays. KeyError for a clip this robot does not have."""
        if self.name is not None:
            return False
        if name not in self.clips:
            raise KeyError(name)
        self.name, self.t, self.duration = name, 0.0, behavior(name).duration
        return True

    def stop(self) -> None:
        self.name = None

    def frame(self, dt: float) -> tuple[T | None, float]:
        """Advance ``dt``; returns the clip's raw offsets and their blend weight, or (None, 0) when idle."""
        if self.name is None:
            return None, 0.0
        self.t += dt
        if self.t >= self.duration:
            self.name = None
            return None, 0.0
        w = min(1.0, self.t / self.blend, (self.duration - self.t) / self.blend)
        return self.clips[self.name](self.t / self.duration), w * w * (3 - 2 * w)


# ---- shapes the clips are written with (phase p in 0..1) ----------------------------------------------------
def wave(p: float, cycles: float) -> float:
    """sin(2 pi cycles p): ``cycles`` full oscillations over the clip."""
    return float(np.sin(2 * np.pi * cycles * p))


def bump(p: float) -> float:
    """One half sine over 0..1, zero outside: a smooth out-and-back."""
    return float(np.sin(np.pi * np.clip(p, 0.0, 1.0)))
