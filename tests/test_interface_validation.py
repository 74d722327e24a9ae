"""Strict validation and reported clamping of command vectors."""

from __future__ import annotations

import math

import numpy as np
import pytest

from interface.channels import CHANNEL_NAMES, NUM_CHANNELS
from interface.errors import UnknownNameError, ValidationError
from interface.validation import HIGH, LOW, NEUTRAL, ClampReport, axes_from_mapping, clamp_axes, validate_axes


def _vec(**values: float) -> np.ndarray:
    v = np.zeros(NUM_CHANNELS)
    for k, x in values.items():
        v[CHANNEL_NAMES.index(k.replace("__", "."))] = x
    return v


# ------------------------------------------------------------------------------------------ accepting


def test_valid_vector_returned_as_float64():
    v = [0.5, -0.5, 1.0, -1.0, 0.0, 0.25, -0.25, 0.1, -0.1, 1.0]
    out = validate_axes(v)
    assert out.dtype == np.float64
    assert out.shape == (10,)
    np.testing.assert_array_equal(out, v)


def test_boundaries_are_inclusive():
    validate_axes(LOW)
    validate_axes(HIGH)
    validate_axes(NEUTRAL)


def test_valid_batch_any_leading_shape():
    rng = np.random.default_rng(0)
    batch = rng.uniform(LOW, HIGH, size=(3, 4, 10))
    out = validate_axes(batch)
    assert out.shape == (3, 4, 10)
    np.testing.assert_array_equal(out, batch)
    ints = np.zeros((5, 10), dtype=np.int32)
    assert validate_axes(ints).dtype == np.float64
    f32 = np.zeros((2, 10), dtype=np.float32)
    assert validate_axes(f32).dtype == np.float64


def test_mapping_fills_neutral():
    out = validate_axes({"walk.vx": 0.5, "gait.energy": 0.7})
    expected = NEUTRAL.copy()
    expected[0] = 0.5
    expected[9] = 0.7
    np.testing.assert_array_equal(out, expected)
    np.testing.assert_array_equal(validate_axes({}), NEUTRAL)
    # The module constant is not mutated by building vectors from it.
    np.testing.assert_array_equal(NEUTRAL, np.zeros(10))


# ------------------------------------------------------------------------------------ non-finite values


@pytest.mark.parametrize("bad", [math.nan, math.inf, -math.inf])
@pytest.mark.parametrize("i", range(NUM_CHANNELS))
def test_non_finite_names_channel(i, bad):
    v = np.zeros(NUM_CHANNELS)
    v[i] = bad
    name = CHANNEL_NAMES[i]
    with pytest.raises(ValidationError) as ei:
        validate_axes(v)
    e = ei.value
    assert e.field == f"axes[{name}]"
    assert f"axes[{name}]" in str(e)
    assert "finite" in str(e)
    if math.isnan(bad):
        assert math.isnan(e.value)
        assert "nan" in str(e)
    else:
        assert e.value == bad
        assert "inf" in str(e)
    assert e.where is None


def test_non_finite_in_mapping_names_channel():
    with pytest.raises(ValidationError) as ei:
        validate_axes({"head.yaw": float("nan")})
    assert ei.value.field == "axes[head.yaw]"


def test_nan_reported_before_range():
    v = _vec(walk__vx=5.0, head__roll=math.nan)
    with pytest.raises(ValidationError) as ei:
        validate_axes(v)
    assert ei.value.field == "axes[head.roll]"


# ------------------------------------------------------------------------------------------- shapes


@pytest.mark.parametrize(
    "shape", [(), (9,), (11,), (0,), (10, 9), (3, 11), (10, 1)]
)
def test_wrong_shapes(shape):
    with pytest.raises(ValidationError) as ei:
        validate_axes(np.zeros(shape))
    e = ei.value
    assert e.field == "axes"
    assert str(shape) in str(e.value)
    assert "walk.vx" in str(e)  # lists the channel order
    with pytest.raises(ValidationError):
        clamp_axes(np.zeros(shape))


def test_ragged_or_non_numeric_input():
    with pytest.raises(ValidationError) as ei:
        validate_axes([[0.0] * 10, [0.0] * 9])
    assert ei.value.field == "axes"
    with pytest.raises(ValidationError):
        validate_axes(["a"] * 10)
    with pytest.raises(ValidationError):
        validate_axes(None)


def test_mapping_value_not_a_number():
    with pytest.raises(ValidationError) as ei:
        validate_axes({"walk.vy": "fast"})
    assert ei.value.field == "axes[walk.vy]"
    assert ei.value.value == "fast"
    with pytest.raises(ValidationError) as ei:
        validate_axes({"walk.vy": True})
    assert ei.value.field == "axes[walk.vy]"
    assert "bool" in str(ei.value)


# ------------------------------------------------------------------------------------------ ranges


@pytest.mark.parametrize(
    "name,value",
    [
        ("walk.vx", 1.0000001),
        ("walk.vx", -1.5),
        ("walk.vy", 2.0),
        ("walk.yaw_rate", -1.01),
        ("head.pitch", 1.2),
        ("head.yaw", -3.0),
        ("head.roll", 1.5),
        ("head.height", -1.0001),
        ("torso.pitch", 7.0),
        ("torso.roll", -2.0),
        ("gait.energy", -0.01),
        ("gait.energy", 1.01),
    ],
)
def test_out_of_range_names_channel_and_value(name, value):
    v = np.zeros(NUM_CHANNELS)
    v[CHANNEL_NAMES.index(name)] = value
    with pytest.raises(ValidationError) as ei:
        validate_axes(v)
    e = ei.value
    assert e.field == f"axes[{name}]"
    assert e.value == value
    msg = str(e)
    assert msg.startswith(f"axes[{name}]={value!r}")
    assert "outside" in msg
    kind = "trigger" if name == "gait.energy" else "stick"
    assert kind in msg
    assert ("[0, 1]" if kind == "trigger" else "[-1, 1]") in msg


def test_trigger_negative_is_out_of_range_but_stick_negative_is_fine():
    validate_axes(_vec(walk__vx=-1.0))
    with pytest.raises(ValidationError, match=r"axes\[gait.energy\]"):
        validate_axes(_vec(gait__energy=-0.5))


def test_first_bad_channel_reported():
    v = _vec(walk__vy=3.0, torso__roll=3.0)
    with pytest.raises(ValidationError) as ei:
        validate_axes(v)
    assert ei.value.field == "axes[walk.vy]"


# ------------------------------------------------------------------------------------- batch errors


def test_batch_range_error_names_frame():
    batch = np.zeros((6, 10))
    batch[4, 2] = 1.5
    with pytest.raises(ValidationError) as ei:
        validate_axes(batch)
    e = ei.value
    assert e.field == "axes[walk.yaw_rate]"
    assert e.value == 1.5
    assert e.where == "frame 4"
    assert "at frame 4" in str(e)


def test_batch_nan_error_names_frame_and_caller_location():
    batch = np.zeros((6, 10))
    batch[2, 9] = np.nan
    with pytest.raises(ValidationError) as ei:
        validate_axes(batch, where="episode_3.parquet")
    e = ei.value
    assert e.field == "axes[gait.energy]"
    assert e.where == "episode_3.parquet, frame 2"
    assert "episode_3.parquet, frame 2" in str(e)


def test_batch_3d_frame_index():
    batch = np.zeros((2, 3, 10))
    batch[1, 2, 5] = -4.0
    with pytest.raises(ValidationError) as ei:
        validate_axes(batch)
    assert ei.value.field == "axes[head.roll]"
    assert ei.value.where == "frame 1,2"


def test_batch_reports_earliest_frame():
    batch = np.zeros((5, 10))
    batch[3, 0] = 2.0
    batch[1, 8] = 2.0
    with pytest.raises(ValidationError) as ei:
        validate_axes(batch)
    assert ei.value.where == "frame 1"
    assert ei.value.field == "axes[torso.roll]"


def test_single_vector_where_passes_through():
    with pytest.raises(ValidationError) as ei:
        validate_axes(_vec(head__pitch=9.0), where="row 12")
    assert ei.value.where == "row 12"
    assert str(ei.value).endswith("outside the stick range [-1, 1]")
    assert "at row 12" in str(ei.value)


# ------------------------------------------------------------------------------------- unknown names


def test_unknown_channel_name_in_mapping():
    with pytest.raises(UnknownNameError) as ei:
        validate_axes({"walk.vxx": 0.1})
    e = ei.value
    assert e.kind == "channel"
    assert e.name == "walk.vxx"
    assert "did you mean" in str(e)
    assert "'walk.vx'" in str(e)
    assert set(CHANNEL_NAMES) == set(e.known)


def test_unknown_channel_name_hint_head():
    with pytest.raises(UnknownNameError) as ei:
        axes_from_mapping({"head.pich": 0.1}, where="line 4")
    assert "did you mean 'head.pitch'" in str(ei.value)
    assert "at line 4" in str(ei.value)
    assert ei.value.where == "line 4"


def test_unknown_channel_without_close_match_has_no_hint():
    with pytest.raises(UnknownNameError) as ei:
        validate_axes({"zzzzzzzz": 0.1})
    assert "did you mean" not in str(ei.value)
    assert "known channels: walk.vx" in str(ei.value)


# ------------------------------------------------------------------------------------------- clamp


def test_clamp_in_range_is_identity_and_empty_report():
    v = _vec(walk__vx=0.3, gait__energy=1.0)
    out, rep = clamp_axes(v)
    np.testing.assert_array_equal(out, v)
    assert rep.total == 0
    assert dict(rep.per_channel) == {}
    assert not rep
    assert rep.to_dict() == {"total": 0, "per_channel": {}}


def test_clamp_single_vector():
    v = _vec(walk__vx=1.5, walk__vy=-2.0, gait__energy=-0.2, head__yaw=0.9)
    out, rep = clamp_axes(v)
    np.testing.assert_array_equal(out, _vec(walk__vx=1.0, walk__vy=-1.0, gait__energy=0.0, head__yaw=0.9))
    assert rep.total == 3
    assert dict(rep.per_channel) == {"walk.vx": 1, "walk.vy": 1, "gait.energy": 1}
    assert rep
    # The input is not modified.
    assert v[0] == 1.5


def test_clamp_batch_exact_per_channel_counts():
    rng = np.random.default_rng(42)
    batch = rng.uniform(-2.0, 2.0, size=(200, 10))
    out, rep = clamp_axes(batch)
    assert out.shape == batch.shape
    assert (out >= LOW).all() and (out <= HIGH).all()
    expected = {}
    for i, n in enumerate(CHANNEL_NAMES):
        count = int(((batch[:, i] < LOW[i]) | (batch[:, i] > HIGH[i])).sum())
        if count:
            expected[n] = count
    assert dict(rep.per_channel) == expected
    assert rep.total == sum(expected.values())
    # In-range values untouched, out-of-range values at the bound.
    inside = (batch >= LOW) & (batch <= HIGH)
    np.testing.assert_array_equal(out[inside], batch[inside])
    np.testing.assert_array_equal(out[batch > HIGH], np.broadcast_to(HIGH, batch.shape)[batch > HIGH])
    np.testing.assert_array_equal(out[batch < LOW], np.broadcast_to(LOW, batch.shape)[batch < LOW])


def test_clamp_hand_counted_batch():
    batch = np.zeros((4, 10))
    batch[0, 0] = 1.1
    batch[1, 0] = -1.1
    batch[2, 0] = 0.99  # inside
    batch[3, 9] = -0.5
    batch[0, 9] = 2.0
    batch[2, 6] = -1.0  # on the bound: not moved
    out, rep = clamp_axes(batch)
    assert dict(rep.per_channel) == {"walk.vx": 2, "gait.energy": 2}
    assert rep.total == 4
    assert out[0, 0] == 1.0 and out[1, 0] == -1.0 and out[2, 0] == 0.99
    assert out[3, 9] == 0.0 and out[0, 9] == 1.0 and out[2, 6] == -1.0


def test_clamp_3d_batch_counts():
    batch = np.zeros((2, 3, 10))
    batch[:, :, 4] = 5.0
    out, rep = clamp_axes(batch)
    assert rep.per_channel == {"head.yaw": 6}
    assert rep.total == 6
    assert (out[:, :, 4] == 1.0).all()


@pytest.mark.parametrize("bad", [math.nan, math.inf, -math.inf])
def test_clamp_still_rejects_non_finite(bad):
    batch = np.zeros((3, 10))
    batch[2, 3] = bad
    batch[0, 0] = 5.0  # would be clamped, but the NaN wins
    with pytest.raises(ValidationError) as ei:
        clamp_axes(batch)
    assert ei.value.field == "axes[head.pitch]"
    assert ei.value.where == "frame 2"


def test_clamp_accepts_mapping():
    out, rep = clamp_axes({"torso.pitch": -3.0})
    assert out[CHANNEL_NAMES.index("torso.pitch")] == -1.0
    assert rep.per_channel == {"torso.pitch": 1}


def test_clamp_report_addition():
    a = ClampReport(3, {"walk.vx": 2, "gait.energy": 1})
    b = ClampReport(2, {"walk.vx": 1, "head.yaw": 1})
    c = a + b
    assert c.total == 5
    assert dict(c.per_channel) == {"walk.vx": 3, "gait.energy": 1, "head.yaw": 1}
    assert a.per_channel == {"walk.vx": 2, "gait.energy": 1}  # operands untouched
    assert (ClampReport() + ClampReport()).total == 0
