"""The safety layer: slew limits, dead-man timeout, safe stand on request."""

from __future__ import annotations

import math

import numpy as np
import pytest

from interface.channels import CHANNEL_NAMES, CHANNELS, NUM_CHANNELS, channel
from interface.command import CommandFrame, safe_stand
from interface.errors import UnknownNameError, ValidationError
from interface.safety import WALK_CHANNELS, SafetyConfig, SafetyLayer, SafetyStatus, ticks_to_stand
from interface.timing import CONTROL_HZ, DT
from interface.validation import HIGH, LOW, NEUTRAL

VX = CHANNEL_NAMES.index("walk.vx")
WALK_IDX = [CHANNEL_NAMES.index(n) for n in WALK_CHANNELS]
EPS = 1e-9


def _axes(**values: float) -> np.ndarray:
    v = np.zeros(NUM_CHANNELS)
    for k, x in values.items():
        v[CHANNEL_NAMES.index(k.replace("__", "."))] = x
    return v


def _walking_layer(config: SafetyConfig | None = None, t0: float = 0.0) -> SafetyLayer:
    layer = SafetyLayer(config)
    layer.reset(t0, CommandFrame.neutral(t0, "walk"))
    return layer


def _tick(k: int) -> float:
    return k / CONTROL_HZ


def _drive(layer: SafetyLayer, axes, mode: str, ticks: range, behavior=None):
    outs = []
    for k in ticks:
        now = _tick(k)
        outs.append(layer.step(now, CommandFrame(now, axes, mode, behavior)))
    return outs


def test_walk_channels():
    assert WALK_CHANNELS == ("walk.vx", "walk.vy", "walk.yaw_rate")


# ----------------------------------------------------------------------------------------- slew limits


@pytest.mark.parametrize("name", CHANNEL_NAMES)
def test_step_takes_ceil_ticks_and_never_exceeds_rate(name):
    c = channel(name)
    i = CHANNEL_NAMES.index(name)
    rate = c.slew_rate
    expected_ticks = math.ceil(1.0 / (rate * DT))
    layer = _walking_layer()
    target = _axes(**{name.replace(".", "__"): 1.0})
    prev = 0.0
    reached = None
    for k in range(1, expected_ticks + 5):
        out, status = layer.step(_tick(k), CommandFrame(_tick(k), target, "walk"))
        step = out.axes[i] - prev
        assert 0.0 <= step <= rate * DT + EPS, (k, step)
        # Other channels do not move.
        others = np.delete(out.axes, i)
        assert (others == 0.0).all()
        if reached is None:
            if out.axes[i] == 1.0:
                reached = k
                assert name not in status.slew_limited
            else:
                assert status.slew_limited == (name,), k
        else:
            assert out.axes[i] == 1.0 and status.slew_limited == ()
        prev = out.axes[i]
    assert reached == expected_ticks


def test_vx_step_at_50hz_hand_counted():
    # walk.vx limit 4/s -> 0.08 per 20 ms tick: 12 full steps (0.96) and a last 0.04 step.
    assert channel("walk.vx").slew_rate == 4.0
    layer = _walking_layer()
    outs = _drive(layer, _axes(walk__vx=1.0), "walk", range(1, 16))
    vx = [o.axes[VX] for o, _ in outs]
    for k in range(12):
        assert vx[k] == pytest.approx(0.08 * (k + 1), abs=1e-12)
    assert vx[12] == 1.0
    assert vx[13] == vx[14] == 1.0
    assert all(o.mode == "walk" for o, _ in outs)
    assert not any(s.deadman or s.stopped for _, s in outs)


@pytest.mark.parametrize("rate", [1.0, 2.0, 2.5, 3.0, 4.0, 5.0, 7.0, 10.0])
def test_step_with_accumulated_clock(rate):
    """A control loop that does ``now += DT`` must still land exactly on the target in ceil ticks."""
    layer = _walking_layer(SafetyConfig(slew_rates={"walk.vx": rate}))
    target = _axes(walk__vx=1.0)
    now, prev, reached = 0.0, 0.0, None
    for k in range(1, math.ceil(1 / (rate * DT)) + 3):
        now += DT
        out, _ = layer.step(now, CommandFrame(now, target, "walk"))
        assert out.axes[VX] - prev <= rate * DT + EPS
        prev = out.axes[VX]
        if reached is None and out.axes[VX] == 1.0:
            reached = k
    assert reached == math.ceil(1 / (rate * DT))


def test_negative_step_and_reversal():
    layer = _walking_layer()
    outs = _drive(layer, _axes(walk__vx=-1.0), "walk", range(1, 14))
    assert outs[-1][0].axes[VX] == -1.0
    # Full reversal -1 -> +1 takes ceil(2 / 0.08) = 25 ticks.
    outs = _drive(layer, _axes(walk__vx=1.0), "walk", range(14, 14 + 30))
    vx = np.array([o.axes[VX] for o, _ in outs])
    assert (np.diff(np.concatenate([[-1.0], vx])) <= 0.08 + EPS).all()
    assert vx[23] < 1.0 and vx[24] == 1.0


def test_slew_uses_elapsed_time():
    layer = _walking_layer()
    out, st = layer.step(0.1, CommandFrame(0.1, _axes(walk__vx=1.0), "walk"))  # 100 ms -> 0.4
    assert out.axes[VX] == pytest.approx(0.4)
    assert st.slew_limited == ("walk.vx",)
    out, st = layer.step(0.1, CommandFrame(0.1, _axes(walk__vx=1.0), "walk"))  # dt = 0: no motion
    assert out.axes[VX] == pytest.approx(0.4)


def test_custom_slew_rate_applies_only_to_named_channel():
    cfg = SafetyConfig(slew_rates={"head.yaw": 1.0})
    rates = cfg.rates()
    assert rates[CHANNEL_NAMES.index("head.yaw")] == 1.0
    for i, c in enumerate(CHANNELS):
        if c.name != "head.yaw":
            assert rates[i] == c.slew_rate
    layer = _walking_layer(cfg)
    out, _ = layer.step(DT, CommandFrame(DT, _axes(head__yaw=1.0, head__pitch=1.0), "walk"))
    assert out.axes[CHANNEL_NAMES.index("head.yaw")] == pytest.approx(1.0 * DT)
    assert out.axes[CHANNEL_NAMES.index("head.pitch")] == pytest.approx(6.0 * DT)


def test_all_channels_limited_independently_on_random_commands():
    rng = np.random.default_rng(7)
    layer = _walking_layer()
    rates = SafetyConfig().rates()
    prev = NEUTRAL.copy()
    for k in range(1, 200):
        now = _tick(k)
        cmd = CommandFrame(now, rng.uniform(LOW, HIGH), "walk")
        out, status = layer.step(now, cmd)
        delta = np.abs(out.axes - prev)
        assert (delta <= rates * DT + EPS).all()
        assert (out.axes >= LOW).all() and (out.axes <= HIGH).all()
        limited = set(status.slew_limited)
        for i, n in enumerate(CHANNEL_NAMES):
            if n in limited:
                assert abs(cmd.axes[i] - prev[i]) > rates[i] * DT
            else:
                assert out.axes[i] == cmd.axes[i]
        prev = out.axes.copy()


# ----------------------------------------------------------------------------------------- dead man


def _walk_then_stop(ticks_walking: int = 30):
    """Walk at full speed, then stop sending; returns (layer, last command tick)."""
    layer = _walking_layer()
    full = _axes(walk__vx=1.0, walk__vy=-1.0, walk__yaw_rate=1.0, head__pitch=0.5, gait__energy=1.0)
    outs = _drive(layer, full, "walk", range(1, ticks_walking + 1))
    assert outs[-1][0].axes[VX] == 1.0
    return layer, ticks_walking


def test_deadman_ramps_walk_channels_then_switches_to_stand():
    layer, last = _walk_then_stop()
    timeout = layer.config.deadman_timeout
    t_last = _tick(last)
    rates = SafetyConfig().rates()
    prev = None
    engaged_at = stand_at = None
    history = []
    for k in range(last + 1, last + 80):
        now = _tick(k)
        out, st = layer.step(now, None)
        history.append((k, out, st))
        assert st.command_age == pytest.approx(now - t_last)
        if now - t_last <= timeout - 1e-9:
            assert not st.deadman
            assert out.mode == "walk" and out.axes[VX] == 1.0  # holds the last command
        elif now - t_last > timeout + 1e-9:
            assert st.deadman and st.safe_stand and not st.stopped
        if st.deadman and engaged_at is None:
            engaged_at = k
        if prev is not None:
            assert (np.abs(out.axes - prev) <= rates * DT + EPS).all()
        if out.mode == "stand" and stand_at is None:
            stand_at = k
            # Only once every walk channel is neutral.
            assert (out.axes[WALK_IDX] == 0.0).all()
        if stand_at is None and st.deadman:
            assert out.mode == "walk"
        prev = out.axes.copy()
    assert engaged_at is not None and stand_at is not None
    assert _tick(engaged_at) - t_last > timeout
    assert _tick(engaged_at - 1) - t_last <= timeout + 1e-9
    # The ramp starts at once: the first dead-man tick already moves toward neutral.
    first = next(o for k, o, s in history if k == engaged_at)
    assert first.axes[VX] == pytest.approx(1.0 - 0.08)
    assert first.mode == "walk"
    # Walk channels need ceil(1/0.08) = 13 ticks (vx, vy) to reach neutral; mode switches no earlier.
    assert stand_at >= engaged_at + 12
    assert stand_at <= engaged_at + 13 + 1
    # Once in stand it stays there and is exactly the neutral safe stand.
    for k, out, _st in history:
        if k >= stand_at:
            assert out.mode == "stand"
            np.testing.assert_array_equal(out.axes, NEUTRAL)
            assert out == safe_stand(_tick(k))
            assert out.behavior is None


def test_deadman_never_moves_walk_channels_away_from_neutral():
    layer, last = _walk_then_stop()
    prev = np.abs(layer.step(_tick(last + 1), None)[0].axes)
    for k in range(last + 2, last + 60):
        out, _ = layer.step(_tick(k), None)
        assert (np.abs(out.axes) <= prev + 1e-15).all()
        prev = np.abs(out.axes)


def test_deadman_timeout_is_configurable():
    layer = _walking_layer(SafetyConfig(deadman_timeout=0.05))
    _drive(layer, _axes(walk__vx=0.5), "walk", range(1, 20))
    out, st = layer.step(_tick(21), None)  # age 0.04
    assert not st.deadman and out.axes[VX] == 0.5
    out, st = layer.step(_tick(22), None)  # age 0.06
    assert st.deadman and out.axes[VX] == pytest.approx(0.5 - 0.08)


def test_behaviors_suppressed_during_deadman_and_reported():
    layer = SafetyLayer(SafetyConfig(deadman_timeout=0.1))
    layer.reset(0.0, CommandFrame.neutral(0.0, "stand"))
    out, st = layer.step(DT, CommandFrame(DT, NEUTRAL, "stand", "dance"))
    assert out.behavior == "dance" and st.suppressed_behavior is None and not st.deadman
    # A behavior is an event: the last command's behavior is never replayed, neither while the last
    # command is held nor once the dead man engages.
    saw_deadman = False
    for k in range(2, 30):
        out, st = layer.step(k * DT, None)
        assert out.behavior is None
        assert st.suppressed_behavior is None
        if st.deadman:
            saw_deadman = True
            assert st.safe_stand and out == safe_stand(k * DT)
    assert saw_deadman
    # A behavior event that arrives while the safe stand is engaged is dropped and reported.
    layer.stop()
    out, st = layer.step(30 * DT, CommandFrame(30 * DT, NEUTRAL, "stand", "bow"))
    assert out.behavior is None
    assert st.suppressed_behavior == "bow"
    assert st.safe_stand


def test_safe_stand_from_no_command():
    fresh = SafetyLayer()
    out, st = fresh.step(0.0, None)
    assert st.deadman and out == safe_stand(0.0)
    assert math.isinf(st.command_age)


def test_no_command_yet_is_safe_stand():
    layer = SafetyLayer()
    for k in range(5):
        out, st = layer.step(_tick(k), None)
        assert st.deadman and st.safe_stand
        assert out == safe_stand(_tick(k))
        assert st.suppressed_behavior is None


def test_resume_after_deadman_ramps_to_new_command():
    layer, last = _walk_then_stop()
    for k in range(last + 1, last + 60):
        out, st = layer.step(_tick(k), None)
    assert out == safe_stand(_tick(last + 59))
    k0 = last + 60
    cmd_axes = _axes(walk__vx=1.0, head__yaw=-1.0)
    out, st = layer.step(_tick(k0), CommandFrame(_tick(k0), cmd_axes, "walk", "nod"))
    assert not st.deadman and st.command_age == 0.0
    assert out.mode == "walk"
    assert out.behavior == "nod"  # fresh behavior passes through
    assert out.axes[VX] == pytest.approx(0.08)  # ramps, does not jump
    assert out.axes[CHANNEL_NAMES.index("head.yaw")] == pytest.approx(-6.0 * DT)
    assert set(st.slew_limited) == {"walk.vx", "head.yaw"}
    for k in range(k0 + 1, k0 + 20):
        out, st = layer.step(_tick(k), CommandFrame(_tick(k), cmd_axes, "walk"))
        assert not st.deadman
    np.testing.assert_array_equal(out.axes, cmd_axes)


def test_commands_at_rate_never_trigger_deadman():
    layer = _walking_layer()
    for k in range(1, 300):
        _, st = layer.step(_tick(k), CommandFrame(_tick(k), _axes(walk__vx=0.3), "walk"))
        assert not st.deadman and st.command_age == 0.0


def test_deadman_from_stand_mode_stays_stand():
    layer = SafetyLayer()
    layer.reset(0.0, CommandFrame(0.0, _axes(torso__pitch=0.9, head__height=-0.6), "stand"))
    out, st = layer.step(1.0, None)  # well past the timeout, one long tick
    assert st.deadman and out.mode == "stand"
    np.testing.assert_array_equal(out.axes, NEUTRAL)
    out, st = layer.step(1.0 + DT, None)
    assert out == safe_stand(1.0 + DT)


def test_safe_stand_snaps_sub_tolerance_remainder_to_exact_neutral():
    layer = SafetyLayer()
    layer.reset(0.0, CommandFrame(0.0, _axes(head__yaw=5e-7, walk__vx=-5e-7), "stand"))
    layer.stop()
    out, st = layer.step(0.0, None)  # dt = 0: no slew budget, only the snap can make it exact
    assert st.stopped
    assert out == safe_stand(0.0)


# ------------------------------------------------------------------------------------- stop / resume


def test_stop_and_resume():
    layer = _walking_layer()
    cmd_axes = _axes(walk__vx=1.0)
    _drive(layer, cmd_axes, "walk", range(1, 20))
    layer.stop()
    outs = _drive(layer, cmd_axes, "walk", range(20, 60), behavior="nod")
    for out, st in outs:
        assert st.stopped and st.safe_stand and not st.deadman
        assert out.behavior is None
        assert st.suppressed_behavior == "nod"  # behavior dropped and reported
    vx = [o.axes[VX] for o, _ in outs]
    assert vx[0] == pytest.approx(0.92)
    assert outs[-1][0] == safe_stand(_tick(59))
    # The mode stayed walk until vx was neutral.
    first_stand = next(i for i, (o, _) in enumerate(outs) if o.mode == "stand")
    assert all(o.mode == "walk" for o, _ in outs[:first_stand])
    # ... and switched to stand on the very tick vx reached neutral.
    assert outs[first_stand][0].axes[VX] == 0.0
    assert outs[first_stand - 1][0].axes[VX] > layer.config.stand_tolerance
    layer.resume()
    out, st = layer.step(_tick(60), CommandFrame(_tick(60), cmd_axes, "walk"))
    assert not st.stopped and not st.safe_stand
    assert out.mode == "walk" and out.axes[VX] == pytest.approx(0.08)


def test_reset_clears_stop():
    layer = _walking_layer()
    layer.stop()
    layer.reset(0.0, CommandFrame.neutral(0.0, "walk"))
    _, st = layer.step(DT, CommandFrame(DT, NEUTRAL, "walk"))
    assert not st.stopped


# ------------------------------------------------------------------------------------------- clock


def test_time_going_backwards_raises():
    layer = _walking_layer()
    layer.step(1.0, CommandFrame(1.0, NEUTRAL, "walk"))
    with pytest.raises(ValidationError) as ei:
        layer.step(0.99, CommandFrame(0.99, NEUTRAL, "walk"))
    assert ei.value.field == "now"
    assert "backwards" in str(ei.value)
    with pytest.raises(ValidationError):
        layer.step(0.5, None)
    layer.step(1.0, None)  # same time is fine


@pytest.mark.parametrize("bad", [math.nan, math.inf])
def test_non_finite_time_raises(bad):
    with pytest.raises(ValidationError):
        _walking_layer().step(bad, None)


def test_reset_with_time_offset():
    layer = _walking_layer(t0=100.0)
    with pytest.raises(ValidationError):
        layer.step(99.0, None)
    out, _st = layer.step(100.0 + DT, CommandFrame(100.0 + DT, _axes(walk__vx=1.0), "walk"))
    assert out.axes[VX] == pytest.approx(0.08)
    assert out.t == 100.0 + DT


# ------------------------------------------------------------------------------------------- config


def test_config_defaults():
    cfg = SafetyConfig()
    assert cfg.deadman_timeout == 0.25
    np.testing.assert_array_equal(cfg.rates(), [c.slew_rate for c in CHANNELS])


def test_config_rejects_unknown_channel():
    with pytest.raises(UnknownNameError) as ei:
        SafetyConfig(slew_rates={"walk.vxx": 2.0})
    assert "did you mean 'walk.vx'" in str(ei.value)
    assert "SafetyConfig.slew_rates" in str(ei.value)


@pytest.mark.parametrize("rate", [0.0, -1.0, math.nan, math.inf])
def test_config_rejects_bad_rate(rate):
    with pytest.raises(ValidationError) as ei:
        SafetyConfig(slew_rates={"head.yaw": rate})
    assert ei.value.field == "slew_rates[head.yaw]"


@pytest.mark.parametrize("timeout", [0.0, -0.1, math.nan, math.inf])
def test_config_rejects_non_positive_timeout(timeout):
    with pytest.raises(ValidationError) as ei:
        SafetyConfig(deadman_timeout=timeout)
    assert ei.value.field == "deadman_timeout"


def test_status_safe_stand_property():
    assert SafetyStatus(True, False, (), None, 0.0).safe_stand
    assert SafetyStatus(False, True, (), None, 0.0).safe_stand
    assert not SafetyStatus(False, False, (), None, 0.0).safe_stand


def test_ticks_to_stand_bounds_actual_ramp():
    cfg = SafetyConfig()
    bound = ticks_to_stand(cfg)
    layer, last = _walk_then_stop()
    for n in range(1, bound + 1):
        out, _ = layer.step(_tick(last + n), None)
    assert out == safe_stand(_tick(last + bound))
