"""The safety layer every robot adapter puts between a command source and its motion controller.

It does three things, every control tick:

1. **Slew-rate limits.** No channel moves faster than its limit (normalized units per second; defaults
   from :attr:`interface.channels.Channel.slew_rate`), so a jumpy source (a model switching plans, a
   dropped packet followed by a jump) cannot jerk the robot.
2. **Dead-man timeout.** If no command has arrived for ``deadman_timeout`` seconds, the target becomes
   the safe stand: walking channels ramp to zero under the slew limits while the robot keeps walking
   mode, and once they are neutral the mode switches to ``stand``; every other channel ramps to neutral.
   Behavior events are suppressed while the dead man is engaged. When commands resume, the output ramps
   from where it is to the new commands, again under the slew limits.
3. **Safe stand on request** (:meth:`SafetyLayer.stop`): the same ramp, engaged until :meth:`resume`.

The layer is deterministic and holds no clock of its own: callers pass the time ``now`` in seconds.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field

import numpy as np

from interface.channels import CHANNEL_NAMES, CHANNELS, NUM_CHANNELS, channel_index
from interface.command import CommandFrame
from interface.errors import ValidationError
from interface.modes import SAFE_MODE
from interface.timing import DT
from interface.validation import HIGH, LOW, NEUTRAL

#: Channels that move the robot across the floor; they must be neutral before a safe stand.
WALK_CHANNELS: tuple[str, ...] = ("walk.vx", "walk.vy", "walk.yaw_rate")


@dataclass(frozen=True)
class SafetyConfig:
    """Settings of the safety layer.

    Attributes:
        slew_rates: per-channel limit, normalized units per second; channels not named keep their default.
        deadman_timeout: seconds without a new command before the safe stand engages.
        stand_tolerance: walking channels closer than this to neutral count as stopped.
    """

    slew_rates: Mapping[str, float] = field(default_factory=dict)
    deadman_timeout: float = 0.25
    stand_tolerance: float = 1e-3

    def __post_init__(self) -> None:
        for name, rate in self.slew_rates.items():
            channel_index(name, "SafetyConfig.slew_rates")
            if not (np.isfinite(rate) and rate > 0):
                raise ValidationError(f"slew_rates[{name}]", rate, "must be a positive finite number")
        if not (np.isfinite(self.deadman_timeout) and self.deadman_timeout > 0):
            raise ValidationError("deadman_timeout", self.deadman_timeout, "must be a positive number of seconds")

    def rates(self) -> np.ndarray:
        """Slew limits in vector order."""
        return np.array([self.slew_rates.get(c.name, c.slew_rate) for c in CHANNELS], dtype=np.float64)


@dataclass(frozen=True)
class SafetyStatus:
    """What the safety layer did on one tick.

    Attributes:
        deadman: the dead-man safe stand is engaged (no fresh command).
        stopped: a safe stand requested through :meth:`SafetyLayer.stop` is engaged.
        slew_limited: names of channels whose change was limited this tick.
        suppressed_behavior: a behavior event that was dropped because a safe stand is engaged.
        command_age: seconds since the last command arrived (inf before the first).
    """

    deadman: bool
    stopped: bool
    slew_limited: tuple[str, ...]
    suppressed_behavior: str | None
    command_age: float

    @property
    def safe_stand(self) -> bool:
        return self.deadman or self.stopped


class SafetyLayer:
    """Slew limits, dead-man timeout and safe stand between a command source and a robot."""

    def __init__(self, config: SafetyConfig | None = None) -> None:
        self.config = config or SafetyConfig()
        self._rates = self.config.rates()
        self._walk_idx = np.array([channel_index(n) for n in WALK_CHANNELS])
        self.reset()

    def reset(self, now: float = 0.0, initial: CommandFrame | None = None) -> None:
        """Start over at time ``now`` from ``initial`` (default: the safe stand, with no command yet)."""
        self._output = initial.axes.copy() if initial is not None else NEUTRAL.copy()
        self._mode = initial.mode if initial is not None else SAFE_MODE
        self._last_time = float(now)
        self._last_arrival = float(now) if initial is not None else -np.inf
        self._latest: CommandFrame | None = initial
        self._stopped = False

    def stop(self) -> None:
        """Engage the safe stand until :meth:`resume`."""
        self._stopped = True

    def resume(self) -> None:
        self._stopped = False

    def step(self, now: float, command: CommandFrame | None = None) -> tuple[CommandFrame, SafetyStatus]:
        """Advance to time ``now`` (s); ``command`` is a newly arrived command, or None if none arrived.

        Returns the command that may go to the robot and a :class:`SafetyStatus`.
        """
        if not np.isfinite(now):
            raise ValidationError("now", now, "not a finite time")
        dt = now - self._last_time
        if dt < 0:
            raise ValidationError("now", now, f"time went backwards (last step at {self._last_time})")
        if command is not None:
            self._latest = command
            self._last_arrival = now
        age = now - self._last_arrival
        deadman = age > self.config.deadman_timeout or self._latest is None
        safe = deadman or self._stopped

        if safe:
            target = NEUTRAL
            behavior = None
            suppressed = command.behavior if command is not None else None
        else:
            assert self._latest is not None
            target = self._latest.axes
            behavior = command.behavior if command is not None else None
            suppressed = None

        max_step = self._rates * dt
        gap = target - self._output
        limited = np.abs(gap) > max_step + 1e-12
        # Where the target is within reach (up to float rounding of dt), land on it exactly.
        self._output = np.where(limited, self._output + np.clip(gap, -max_step, max_step), target)
        if safe:
            # Snap the last, sub-tolerance remainder so the stand is exactly neutral.
            close = np.abs(self._output - NEUTRAL) <= self.config.stand_tolerance * 1e-3
            self._output[close] = NEUTRAL[close]
            # Keep walking until the walking channels (as sent this tick) have reached neutral, then stand.
            walking_done = bool(np.all(
                np.abs(self._output[self._walk_idx] - NEUTRAL[self._walk_idx]) <= self.config.stand_tolerance))
            mode = SAFE_MODE if (walking_done or self._mode == SAFE_MODE) else self._mode
        else:
            mode = self._latest.mode
        self._mode = mode
        self._last_time = now
        out = CommandFrame(now, np.clip(self._output, LOW, HIGH), mode, behavior)
        status = SafetyStatus(
            deadman=deadman,
            stopped=self._stopped,
            slew_limited=tuple(CHANNEL_NAMES[i] for i in np.flatnonzero(limited)),
            suppressed_behavior=suppressed,
            command_age=float(age),
        )
        return out, status


def ticks_to_stand(config: SafetyConfig | None = None, start: CommandFrame | None = None, dt: float = DT) -> int:
    """Upper bound on ticks the safe stand needs from ``start`` (default: every walk channel at full scale)."""
    cfg = config or SafetyConfig()
    rates = cfg.rates()
    if start is None:
        dist = np.ones(NUM_CHANNELS)
    else:
        dist = np.abs(start.axes - NEUTRAL)
    return int(np.ceil(np.max(dist / (rates * dt)))) + int(np.ceil(cfg.deadman_timeout / dt)) + 1
