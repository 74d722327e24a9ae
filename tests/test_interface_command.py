"""CommandFrame and CommandBatch: validation on construction and exact round trips."""

from __future__ import annotations

import dataclasses
import json
import math

import numpy as np
import pytest

from interface.behaviors import BEHAVIOR_NAMES, CATALOG, NUM_BEHAVIOR_CLASSES, behavior_id
from interface.channels import CHANNEL_NAMES, NUM_CHANNELS
from interface.command import CommandBatch, CommandFrame, behavior_names, mode_names, safe_stand
from interface.errors import UnknownNameError, ValidationError
from interface.modes import MODES
from interface.timing import DT
from interface.validation import HIGH, LOW, NEUTRAL


def _axes(**values: float) -> np.ndarray:
    v = np.zeros(NUM_CHANNELS)
    for k, x in values.items():
        v[CHANNEL_NAMES.index(k.replace("__", "."))] = x
    return v


STAND_ONLY = [b.name for b in CATALOG if b.modes == ("stand",)]
BOTH = [b.name for b in CATALOG if set(b.modes) == {"walk", "stand"}]


def _random_frames(n: int, seed: int = 0) -> list[CommandFrame]:
    rng = np.random.default_rng(seed)
    frames = []
    for i in range(n):
        mode = MODES[int(rng.integers(2))]
        allowed = [None] + [b.name for b in CATALOG if mode in b.modes]
        beh = allowed[int(rng.integers(len(allowed)))] if rng.random() < 0.3 else None
        frames.append(CommandFrame(0.5 + i * DT, rng.uniform(LOW, HIGH), mode, beh))
    return frames


# ------------------------------------------------------------------------------------- CommandFrame


def test_frame_basic_and_defaults():
    f = CommandFrame(1.25, _axes(walk__vx=0.5))
    assert f.t == 1.25 and isinstance(f.t, float)
    assert f.mode == "walk"
    assert f.behavior is None
    assert f.axes.dtype == np.float64 and f.axes.shape == (10,)
    assert f.axis("walk.vx") == 0.5
    assert f.axis("gait.energy") == 0.0


def test_frame_accepts_mapping_axes():
    f = CommandFrame(0.0, {"head.yaw": -0.25}, "stand")
    assert f.axis("head.yaw") == -0.25
    assert np.count_nonzero(f.axes) == 1


def test_frame_none_string_behavior_normalized():
    f = CommandFrame(0.0, NEUTRAL, "walk", "none")
    assert f.behavior is None


def test_frame_axes_read_only_and_copied():
    src = _axes(walk__vx=0.5)
    f = CommandFrame(0.0, src)
    with pytest.raises(ValueError):
        f.axes[0] = 1.0
    src[0] = -0.9  # mutating the source does not change the frame
    assert f.axis("walk.vx") == 0.5
    with pytest.raises(dataclasses.FrozenInstanceError):
        f.mode = "stand"  # type: ignore[misc]


def test_frame_invalid_axes():
    with pytest.raises(ValidationError) as ei:
        CommandFrame(0.0, _axes(walk__vy=1.5))
    assert ei.value.field == "axes[walk.vy]"
    assert ei.value.value == 1.5
    with pytest.raises(ValidationError) as ei:
        CommandFrame(0.0, _axes(head__height=math.nan))
    assert ei.value.field == "axes[head.height]"
    with pytest.raises(ValidationError) as ei:
        CommandFrame(0.0, np.zeros(9))
    assert ei.value.field == "axes"
    with pytest.raises(ValidationError) as ei:
        CommandFrame(0.0, np.zeros((2, 10)))  # a batch is not a frame
    assert ei.value.field == "axes"


@pytest.mark.parametrize("t", [math.nan, math.inf, -math.inf, "soon", None])
def test_frame_invalid_time(t):
    with pytest.raises(ValidationError) as ei:
        CommandFrame(t, NEUTRAL)
    assert ei.value.field == "t"


def test_frame_unknown_mode():
    with pytest.raises(UnknownNameError) as ei:
        CommandFrame(0.0, NEUTRAL, "stnad")
    assert ei.value.kind == "mode"
    assert "did you mean 'stand'" in str(ei.value)


def test_frame_unknown_behavior():
    with pytest.raises(UnknownNameError) as ei:
        CommandFrame(0.0, NEUTRAL, "stand", "danc")
    assert ei.value.kind == "behavior"
    assert "did you mean 'dance'" in str(ei.value)


def test_frame_behavior_not_allowed_in_mode():
    with pytest.raises(ValidationError) as ei:
        CommandFrame(0.0, NEUTRAL, "walk", "dance")
    assert ei.value.field == "behavior"
    assert ei.value.value == "dance"
    assert "'walk'" in str(ei.value)
    assert "stand" in str(ei.value)
    CommandFrame(0.0, NEUTRAL, "stand", "dance")


@pytest.mark.parametrize("name", STAND_ONLY)
def test_every_stand_only_behavior_rejected_in_walk(name):
    with pytest.raises(ValidationError):
        CommandFrame(0.0, NEUTRAL, "walk", name)
    assert CommandFrame(0.0, NEUTRAL, "stand", name).behavior == name


@pytest.mark.parametrize("name", BOTH)
def test_both_mode_behaviors_accepted(name):
    for m in MODES:
        assert CommandFrame(0.0, NEUTRAL, m, name).behavior == name


def test_frame_equality():
    a = CommandFrame(0.1, _axes(walk__vx=0.2), "walk", "nod")
    assert a == CommandFrame(0.1, _axes(walk__vx=0.2), "walk", "nod")
    assert a != CommandFrame(0.1, _axes(walk__vx=0.3), "walk", "nod")
    assert a != CommandFrame(0.2, _axes(walk__vx=0.2), "walk", "nod")
    assert a != CommandFrame(0.1, _axes(walk__vx=0.2), "stand", "nod")
    assert a != CommandFrame(0.1, _axes(walk__vx=0.2), "walk", None)
    assert a != "not a frame"


def test_frame_replace_revalidates():
    a = CommandFrame(0.0, NEUTRAL, "stand", "dance")
    b = a.replace(t=1.0)
    assert b.t == 1.0 and b.behavior == "dance" and a.t == 0.0
    with pytest.raises(ValidationError):
        a.replace(mode="walk")  # dance is stand-only
    with pytest.raises(ValidationError):
        a.replace(axes=_axes(gait__energy=-1.0))


def test_neutral_and_safe_stand():
    n = CommandFrame.neutral(2.0)
    assert n.t == 2.0 and n.mode == "walk" and n.behavior is None
    np.testing.assert_array_equal(n.axes, NEUTRAL)
    s = safe_stand(3.0)
    assert s.mode == "stand" and s.behavior is None and s.t == 3.0
    np.testing.assert_array_equal(s.axes, NEUTRAL)
    assert s == CommandFrame.neutral(3.0, "stand")


def test_frame_clamped():
    f, rep = CommandFrame.clamped(0.0, _axes(walk__vx=1.3, gait__energy=-0.1), "walk")
    assert f.axis("walk.vx") == 1.0
    assert f.axis("gait.energy") == 0.0
    assert rep.per_channel == {"walk.vx": 1, "gait.energy": 1}
    with pytest.raises(ValidationError):
        CommandFrame.clamped(0.0, _axes(walk__vx=math.nan))


def test_frame_repr_mentions_nonzero_channels():
    r = repr(CommandFrame(0.0, _axes(head__yaw=0.5), "stand", "nod"))
    assert "head.yaw" in r and "walk.vx" not in r and "'nod'" in r


# ------------------------------------------------------------------------------- frame serialization


def test_frame_to_dict_layout():
    f = CommandFrame(0.5, _axes(walk__vx=0.25), "stand", "bow")
    d = f.to_dict()
    assert set(d) == {"t", "axes", "mode", "behavior"}
    assert d["t"] == 0.5
    assert list(d["axes"]) == list(CHANNEL_NAMES)
    assert d["axes"]["walk.vx"] == 0.25
    assert all(type(v) is float for v in d["axes"].values())
    assert d["mode"] == "stand" and d["behavior"] == "bow"


def test_frame_dict_and_json_round_trip_exact():
    for f in _random_frames(50, seed=1):
        assert CommandFrame.from_dict(f.to_dict()) == f
        g = CommandFrame.from_json(f.to_json())
        assert g == f
        np.testing.assert_array_equal(g.axes, f.axes)  # bit-exact
        assert g.t == f.t
        # JSON is plain.
        assert json.loads(f.to_json()) == f.to_dict()


def test_frame_from_dict_list_axes_and_defaults():
    f = CommandFrame.from_dict({"t": 0, "axes": [0.1] * 9 + [0.2]})
    assert f.mode == "walk" and f.behavior is None
    assert f.axis("gait.energy") == 0.2
    g = CommandFrame.from_dict({"t": 0, "axes": {"walk.vx": 0.1}})
    assert g.axis("walk.vx") == 0.1 and g.axis("walk.vy") == 0.0


def test_frame_from_dict_unknown_keys():
    d = CommandFrame.neutral().to_dict()
    d["speed"] = 1
    d["extra"] = 2
    with pytest.raises(ValidationError) as ei:
        CommandFrame.from_dict(d)
    assert ei.value.field == "command"
    assert ei.value.value == ["extra", "speed"]
    assert "unknown keys" in str(ei.value)


@pytest.mark.parametrize("key", ["t", "axes"])
def test_frame_from_dict_missing_keys(key):
    d = CommandFrame.neutral().to_dict()
    del d[key]
    with pytest.raises(ValidationError) as ei:
        CommandFrame.from_dict(d, where="line 9")
    assert ei.value.field == key
    assert "missing" in str(ei.value)
    assert ei.value.where == "line 9"


def test_frame_from_dict_not_a_mapping():
    with pytest.raises(ValidationError) as ei:
        CommandFrame.from_dict([1, 2, 3])
    assert ei.value.field == "command"


def test_frame_from_dict_adds_location_to_errors():
    d = CommandFrame.neutral().to_dict()
    d["axes"]["walk.yaw_rate"] = 4.0
    with pytest.raises(ValidationError) as ei:
        CommandFrame.from_dict(d, where="cmd.jsonl:7")
    assert ei.value.field == "axes[walk.yaw_rate]"
    assert ei.value.value == 4.0
    assert ei.value.where == "cmd.jsonl:7"
    d = CommandFrame.neutral().to_dict()
    d["behavior"] = "dance"
    with pytest.raises(ValidationError) as ei:
        CommandFrame.from_dict(d, where="cmd.jsonl:8")
    assert ei.value.field == "behavior" and ei.value.where == "cmd.jsonl:8"


def test_frame_from_dict_unknown_channel():
    with pytest.raises(UnknownNameError) as ei:
        CommandFrame.from_dict({"t": 0.0, "axes": {"walk.yaw": 0.1}})
    assert "walk.yaw_rate" in str(ei.value)


def test_frame_from_json_invalid():
    with pytest.raises(ValidationError) as ei:
        CommandFrame.from_json("{not json", where="stdin")
    assert ei.value.field == "command"
    assert "not valid JSON" in str(ei.value)
    with pytest.raises(ValidationError):
        CommandFrame.from_json('{"t": NaN, "axes": []}')


# ------------------------------------------------------------------------------------- CommandBatch


def test_batch_from_frames_dtypes_and_values():
    frames = _random_frames(40, seed=2)
    b = CommandBatch.from_frames(frames)
    assert len(b) == 40
    assert b.t.dtype == np.float64 and b.t.shape == (40,)
    assert b.axes.dtype == np.float32 and b.axes.shape == (40, 10)
    assert b.mode.dtype == np.int8 and b.mode.shape == (40,)
    assert b.behavior.dtype == np.int16 and b.behavior.shape == (40,)
    for i, f in enumerate(frames):
        assert b.t[i] == f.t
        np.testing.assert_array_equal(b.axes[i], f.axes.astype(np.float32))
        assert MODES[b.mode[i]] == f.mode
        assert b.behavior[i] == behavior_id(f.behavior)
    assert any(f.behavior for f in frames)  # the sample exercises behaviors


def test_batch_getitem_and_iter():
    frames = _random_frames(10, seed=3)
    b = CommandBatch.from_frames(frames)
    for f, g in zip(frames, b):
        assert g.t == f.t and g.mode == f.mode and g.behavior == f.behavior
        np.testing.assert_array_equal(g.axes, f.axes.astype(np.float32).astype(np.float64))
    assert b[3].mode == frames[3].mode
    assert len(list(b)) == 10


def test_batch_dict_and_json_round_trip_exact():
    b = CommandBatch.from_frames(_random_frames(60, seed=4))
    d = b.to_dict()
    assert set(d) == {"t", "axes", "mode", "behavior"}
    assert list(d["axes"]) == list(CHANNEL_NAMES)
    assert all(len(v) == 60 for v in d["axes"].values())
    assert set(d["mode"]) <= set(MODES)
    assert all(x is None or x in BEHAVIOR_NAMES[1:] for x in d["behavior"])
    b2 = CommandBatch.from_dict(d)
    assert b2 == b
    b3 = CommandBatch.from_json(b.to_json())
    assert b3 == b
    for k in ("t", "axes", "mode", "behavior"):
        assert getattr(b3, k).dtype == getattr(b, k).dtype
        np.testing.assert_array_equal(getattr(b3, k), getattr(b, k))
    # Frames from the batch re-stack to the same batch.
    assert CommandBatch.from_frames(list(b)) == b


def test_batch_equality_detects_differences():
    frames = _random_frames(5, seed=5)
    b = CommandBatch.from_frames(frames)
    changed = list(frames)
    changed[2] = changed[2].replace(t=changed[2].t + 1e-3)
    assert CommandBatch.from_frames(changed) != b
    assert b != "x"


def test_batch_empty_and_single():
    e = CommandBatch.from_frames([])
    assert len(e) == 0 and e.axes.shape == (0, 10)
    assert CommandBatch.from_dict(e.to_dict()) == e
    s = CommandBatch.from_frames([CommandFrame(1.0, NEUTRAL)])
    assert len(s) == 1
    assert CommandBatch.from_json(s.to_json()) == s


def test_batch_arrays_read_only_and_copied():
    t = np.arange(3) * DT
    axes = np.zeros((3, 10), dtype=np.float32)
    mode = np.zeros(3, dtype=np.int8)
    beh = np.zeros(3, dtype=np.int16)
    b = CommandBatch(t, axes, mode, beh)
    for name in ("t", "axes", "mode", "behavior"):
        arr = getattr(b, name)
        assert not arr.flags.writeable, name
        with pytest.raises(ValueError):
            arr[0] = 1
    axes[0, 0] = 0.7
    t[1] = 99.0
    assert b.axes[0, 0] == 0.0 and b.t[1] == DT


def test_batch_slice():
    b = CommandBatch.from_frames(_random_frames(10, seed=6))
    s = b.slice(2, 5)
    assert len(s) == 3
    np.testing.assert_array_equal(s.t, b.t[2:5])
    np.testing.assert_array_equal(s.axes, b.axes[2:5])


def _arrays(n: int = 5):
    return (
        np.arange(n) * DT,
        np.zeros((n, 10), dtype=np.float32),
        np.zeros(n, dtype=np.int8),
        np.zeros(n, dtype=np.int16),
    )


@pytest.mark.parametrize("bad_t,frame", [([0.0, 0.1, 0.1, 0.3], 2), ([0.0, 0.1, 0.05, 0.3], 2), ([1.0, 0.0, 2.0, 3.0], 1)])
def test_batch_rejects_non_increasing_t(bad_t, frame):
    _, axes, mode, beh = _arrays(4)
    with pytest.raises(ValidationError) as ei:
        CommandBatch(np.array(bad_t), axes, mode, beh)
    assert ei.value.field == "t"
    assert ei.value.where == f"frame {frame}"
    assert ei.value.value == bad_t[frame]


def test_batch_rejects_non_finite_t():
    t, axes, mode, beh = _arrays()
    t[3] = np.nan
    with pytest.raises(ValidationError) as ei:
        CommandBatch(t, axes, mode, beh)
    assert ei.value.field == "t" and ei.value.where == "frame 3"


def test_batch_rejects_wrong_shapes():
    t, axes, mode, beh = _arrays(5)
    with pytest.raises(ValidationError) as ei:
        CommandBatch(t.reshape(5, 1), axes, mode, beh)
    assert ei.value.field == "t"
    with pytest.raises(ValidationError) as ei:
        CommandBatch(t, axes[:4], mode, beh)
    assert ei.value.field == "axes" and "(4, 10)" in str(ei.value.value)
    with pytest.raises(ValidationError) as ei:
        CommandBatch(t, axes[:, :9], mode, beh)
    assert ei.value.field == "axes"
    with pytest.raises(ValidationError) as ei:
        CommandBatch(t, axes, mode[:3], beh)
    assert ei.value.field == "mode"
    with pytest.raises(ValidationError) as ei:
        CommandBatch(t, axes, mode, beh.reshape(5, 1))
    assert ei.value.field == "behavior"


def test_batch_rejects_bad_axes_and_names_frame():
    t, axes, mode, beh = _arrays(5)
    axes[3, 9] = 1.5
    with pytest.raises(ValidationError) as ei:
        CommandBatch(t, axes, mode, beh)
    assert ei.value.field == "axes[gait.energy]"
    assert ei.value.where == "frame 3"
    axes[3, 9] = 0.0
    axes[1, 1] = np.nan
    with pytest.raises(ValidationError) as ei:
        CommandBatch(t, axes, mode, beh)
    assert ei.value.field == "axes[walk.vy]" and ei.value.where == "frame 1"


@pytest.mark.parametrize("name,code,count", [("mode", 2, len(MODES)), ("mode", -1, len(MODES)),
                                              ("behavior", NUM_BEHAVIOR_CLASSES, NUM_BEHAVIOR_CLASSES),
                                              ("behavior", -3, NUM_BEHAVIOR_CLASSES)])
def test_batch_rejects_out_of_range_codes(name, code, count):
    t, axes, mode, beh = _arrays(5)
    arrays = {"mode": mode.astype(np.int64), "behavior": beh.astype(np.int64)}
    arrays[name][4] = code
    with pytest.raises(ValidationError) as ei:
        CommandBatch(t, axes, arrays["mode"], arrays["behavior"])
    assert ei.value.field == name
    assert ei.value.value == code
    assert ei.value.where == "frame 4"
    assert f"0..{count - 1}" in str(ei.value)


def test_batch_codes_float_integers_ok_fractional_rejected():
    t, axes, _, _ = _arrays(3)
    b = CommandBatch(t, axes, np.array([0.0, 1.0, 1.0]), np.array([0.0, 0.0, 1.0]))
    assert b.mode.dtype == np.int8 and b.mode.tolist() == [0, 1, 1]
    assert b.behavior.tolist() == [0, 0, 1]
    with pytest.raises(ValidationError) as ei:
        CommandBatch(t, axes, np.array([0.0, 0.5, 1.0]), np.zeros(3))
    assert ei.value.field == "mode" and ei.value.where == "frame 1"
    with pytest.raises(ValidationError) as ei:
        CommandBatch(t, axes, np.zeros(3), np.array([0.0, 0.0, np.nan]))
    assert ei.value.field == "behavior" and ei.value.where == "frame 2"


def test_batch_rejects_behavior_in_wrong_mode_and_names_frame():
    t, axes, mode, beh = _arrays(6)
    mode[:] = 1  # stand
    mode[4] = 0  # walk
    beh[1] = behavior_id("dance")  # fine in stand
    beh[4] = behavior_id("dance")  # not in walk
    with pytest.raises(ValidationError) as ei:
        CommandBatch(t, axes, mode, beh)
    assert ei.value.field == "behavior"
    assert ei.value.value == "dance"
    assert ei.value.where == "frame 4"
    assert "frame 4" in str(ei.value)
    beh[4] = behavior_id("nod")  # allowed in both
    CommandBatch(t, axes, mode, beh)


def test_batch_from_dict_errors():
    d = CommandBatch.from_frames(_random_frames(4, seed=7)).to_dict()
    for key in ("t", "axes", "mode", "behavior"):
        bad = dict(d)
        del bad[key]
        with pytest.raises(ValidationError) as ei:
            CommandBatch.from_dict(bad)
        assert ei.value.field == key
    bad = dict(d, axes=dict(d["axes"]))
    del bad["axes"]["head.roll"]
    with pytest.raises(ValidationError) as ei:
        CommandBatch.from_dict(bad)
    assert ei.value.field == "axes[head.roll]"
    bad = dict(d, axes=dict(d["axes"], **{"head.rol": [0.0] * 4}))
    with pytest.raises(UnknownNameError) as ui:
        CommandBatch.from_dict(bad)
    assert "did you mean 'head.roll'" in str(ui.value)
    bad = dict(d, axes=[[0.0] * 10] * 4)
    with pytest.raises(ValidationError) as ei:
        CommandBatch.from_dict(bad)
    assert ei.value.field == "axes"
    bad = dict(d, mode=["walk", "walk", "fly", "walk"])
    with pytest.raises(UnknownNameError) as ui:
        CommandBatch.from_dict(bad)
    assert ui.value.where == "frame 2"
    bad = dict(d, behavior=[None, None, None, "dnace"])
    with pytest.raises(UnknownNameError) as ui:
        CommandBatch.from_dict(bad)
    assert ui.value.where == "frame 3"
    bad = dict(d, mode=["walk"] * 4, behavior=[None, "dance", None, None])
    with pytest.raises(ValidationError) as ei:
        CommandBatch.from_dict(bad)
    assert ei.value.where == "frame 1"


def test_batch_from_json_invalid():
    with pytest.raises(ValidationError, match="not valid JSON"):
        CommandBatch.from_json("[1, 2")


def test_mode_and_behavior_name_helpers():
    assert mode_names(np.array([0, 1, 0])) == ["walk", "stand", "walk"]
    assert behavior_names(np.array([0, 1])) == ["none", BEHAVIOR_NAMES[1]]
    with pytest.raises(ValidationError):
        behavior_names(np.array([NUM_BEHAVIOR_CLASSES]))
