"""The Episode record: validation on construction (naming the field) and exact, idempotent values."""

from __future__ import annotations

import numpy as np
import pytest

from autoop.data.episode import GRID_TOL, Episode, EpisodeMeta, frames_in, grid_times
from factories import make_episode
from interface import MOODS, SCHEMA_VERSION, CommandBatch
from interface.behaviors import behavior
from interface.channels import NUM_CHANNELS
from interface.errors import UnknownNameError, ValidationError
from interface.modes import MODES

WALK, STAND = MODES.index("walk"), MODES.index("stand")
NOD, DANCE = behavior("nod").id, behavior("dance").id


def _parts(ep: Episode) -> dict:
    return dict(meta=ep.meta, human_pose=np.array(ep.human_pose, dtype=np.float64),
                robot_pose=np.array(ep.robot_pose, dtype=np.float64),
                human_tracked=np.array(ep.human_tracked), commands=ep.commands)


def _with(ep: Episode, **changes) -> Episode:
    parts = _parts(ep)
    parts.update(changes)
    return Episode(**parts)


# --------------------------------------------------------------------------------------------- valid


def test_valid_episode_arrays_and_properties():
    ep = make_episode(1, n=100)
    assert len(ep) == 100
    assert ep.fps == 50
    assert ep.human_pose.dtype == np.float32 and ep.human_pose.shape == (100, 7)
    assert ep.robot_pose.dtype == np.float32 and ep.robot_pose.shape == (100, 7)
    assert ep.human_tracked.dtype == np.bool_ and (~ep.human_tracked).any()
    assert ep.duration == pytest.approx(2.0)
    np.testing.assert_array_equal(ep.capture_time, 10.0 + np.arange(100) / 50)
    for arr in (ep.human_pose, ep.robot_pose, ep.human_tracked):
        assert not arr.flags.writeable
    # stored quaternions are unit and sign-canonical (w >= 0)
    for pose in (ep.human_pose, ep.robot_pose):
        np.testing.assert_allclose(np.linalg.norm(pose[:, 3:].astype(np.float64), axis=1), 1.0, atol=1e-6)
        assert (pose[:, 3] >= 0).all()


def test_constructor_copies_its_inputs():
    ep = make_episode(2, n=10)
    tracked = np.ones(10, dtype=bool)
    human = np.array(ep.human_pose, dtype=np.float64)
    e2 = _with(ep, human_tracked=tracked, human_pose=human)
    tracked[:] = False
    human[:, 0] = 99.0
    assert e2.human_tracked.all()
    assert not (e2.human_pose[:, 0] == 99.0).any()


def test_revalidating_stored_values_is_the_identity():
    """Building an Episode from another's (float32) arrays must give back the very same numbers:
    this is what reading a dataset does. Re-normalizing float32 quaternions in float64 used to move
    about 1 % of them by one ulp."""
    ep = make_episode(3, n=2000)
    again = Episode(ep.meta, ep.human_pose, ep.robot_pose, ep.human_tracked, ep.commands)
    np.testing.assert_array_equal(again.human_pose, ep.human_pose)
    np.testing.assert_array_equal(again.robot_pose, ep.robot_pose)
    assert again == ep


def test_quaternions_are_normalized_and_canonicalized():
    ep = make_episode(4, n=5)
    human = np.array(ep.human_pose, dtype=np.float64)
    human[:, 3:] *= -1.0005  # flipped sign, slightly off unit (within tolerance)
    e2 = _with(ep, human_pose=human)
    np.testing.assert_allclose(e2.human_pose, ep.human_pose, atol=1e-6)
    assert (e2.human_pose[:, 3] >= 0).all()
    # also when given as float32
    e3 = _with(ep, human_pose=human.astype(np.float32))
    np.testing.assert_allclose(e3.human_pose, ep.human_pose, atol=1e-6)
    assert (e3.human_pose[:, 3] >= 0).all()


def test_equality_sees_every_part():
    ep = make_episode(5, n=30)
    assert ep == make_episode(5, n=30)
    assert ep != make_episode(6, n=30)
    tracked = np.array(ep.human_tracked)
    tracked[7] = not tracked[7]
    assert ep != _with(ep, human_tracked=tracked)
    assert ep != _with(ep, meta=EpisodeMeta("sad"))
    robot = np.array(ep.robot_pose, dtype=np.float64)
    robot[3, 0] += 0.5
    assert ep != _with(ep, robot_pose=robot)


def test_single_frame_episode_is_valid():
    ep = make_episode(7, n=1)
    assert len(ep) == 1


def test_grid_helpers():
    np.testing.assert_array_equal(grid_times(2.0, 3), [2.0, 2.02, 2.04])
    assert frames_in(1.0) == 51
    assert frames_in(0.0) == 1
    assert frames_in(0.019) == 1


# --------------------------------------------------------------------------------------------- invalid


@pytest.mark.parametrize("name", ["human_pose", "robot_pose"])
@pytest.mark.parametrize("shape", [(40, 6), (39, 7), (40, 7, 1)])
def test_wrong_pose_shape_names_the_field(name, shape):
    ep = make_episode(8, n=40)
    with pytest.raises(ValidationError) as ei:
        _with(ep, **{name: np.zeros(shape)})
    assert ei.value.field == name
    assert str(shape) in str(ei.value)


@pytest.mark.parametrize("tracked", [np.ones(40, dtype=np.int64), np.ones(39, dtype=bool), np.ones((40, 1), dtype=bool)])
def test_wrong_tracked_names_the_field(tracked):
    ep = make_episode(9, n=40)
    with pytest.raises(ValidationError) as ei:
        _with(ep, human_tracked=tracked)
    assert ei.value.field == "human_tracked"


@pytest.mark.parametrize("name", ["human_pose", "robot_pose"])
@pytest.mark.parametrize("col,comp", [(0, "x"), (2, "z"), (3, "qw"), (6, "qz")])
def test_nan_or_inf_in_poses_names_the_field(name, col, comp):
    ep = make_episode(10, n=40)
    for bad in (np.nan, np.inf):
        arr = np.array(getattr(ep, name), dtype=np.float64)
        arr[17, col] = bad
        with pytest.raises(ValidationError) as ei:
            _with(ep, **{name: arr})
        assert ei.value.field == f"{name}.{comp}"
        assert "17" in str(ei.value)


@pytest.mark.parametrize("name", ["human_pose", "robot_pose"])
@pytest.mark.parametrize(("col", "comp", "value"), [(0, "x", 1e39), (1, "y", -1e30), (2, "z", 50.5)])
def test_implausible_position_names_the_field_and_frame(name, col, comp, value):
    """Issue 21: a position beyond a capture volume's tens of metres (1e39 became float32 inf, 1e30 a
    normalization std of 1e28) is refused when the episode is made, before a writer sees it."""
    ep = make_episode(10, n=40)
    arr = np.array(getattr(ep, name), dtype=np.float64)
    arr[23, col] = value
    with pytest.raises(ValidationError, match=r"outside the plausible range \[-50, 50\] m") as ei:
        _with(ep, **{name: arr})
    assert ei.value.field == f"{name}.{comp}" and ei.value.where == "frame 23" and ei.value.value == value
    arr[23, col] = 49.9 if value > 0 else -49.9  # tens of metres: accepted
    assert _with(ep, **{name: arr})


@pytest.mark.parametrize("name", ["human_pose", "robot_pose"])
@pytest.mark.parametrize("scale", [1.01, 0.99, 0.0])
def test_non_unit_quaternion_beyond_tolerance(name, scale):
    ep = make_episode(11, n=40)
    arr = np.array(getattr(ep, name), dtype=np.float64)
    arr[23, 3:] *= scale
    with pytest.raises(ValidationError) as ei:
        _with(ep, **{name: arr})
    assert name in str(ei.value)
    assert "quaternion" in str(ei.value)


def test_quaternion_just_within_tolerance_is_accepted():
    ep = make_episode(12, n=40)
    arr = np.array(ep.human_pose, dtype=np.float64)
    arr[23, 3:] *= 1.0009
    e2 = _with(ep, human_pose=arr)
    assert np.linalg.norm(e2.human_pose[23, 3:].astype(np.float64)) == pytest.approx(1.0, abs=1e-6)


@pytest.mark.parametrize("offset", [0.003, 2 * GRID_TOL, -0.005])
def test_times_off_the_grid(offset):
    ep = make_episode(13, n=40)
    t = np.array(ep.commands.t)
    t[25:] += offset
    commands = CommandBatch(t, ep.commands.axes, ep.commands.mode, ep.commands.behavior)
    with pytest.raises(ValidationError) as ei:
        _with(ep, commands=commands)
    assert ei.value.field == "commands.t"
    assert ei.value.where == "frame 25"


def test_times_on_a_100hz_grid_refused():
    ep = make_episode(14, n=40)
    commands = CommandBatch(3.0 + np.arange(40) / 100, ep.commands.axes, ep.commands.mode, ep.commands.behavior)
    with pytest.raises(ValidationError) as ei:
        _with(ep, commands=commands)
    assert ei.value.field == "commands.t"


def test_grid_tolerates_rounding_at_large_clock_values():
    ep = make_episode(15, n=200, start=86_400.0 * 30)  # a month of session clock
    assert len(ep) == 200


def test_wrong_fps_refused():
    ep = make_episode(16, n=10)
    with pytest.raises(ValidationError) as ei:
        Episode(ep.meta, ep.human_pose, ep.robot_pose, ep.human_tracked, ep.commands, fps=30)
    assert ei.value.field == "fps"


def test_empty_episode_refused():
    ep = make_episode(17, n=3)
    empty = CommandBatch(np.zeros(0), np.zeros((0, NUM_CHANNELS)), np.zeros(0, np.int8), np.zeros(0, np.int16))
    with pytest.raises(ValidationError) as ei:
        Episode(ep.meta, np.zeros((0, 7)), np.zeros((0, 7)), np.zeros(0, bool), empty)
    assert ei.value.field == "commands"


def test_behavior_not_allowed_in_mode_refused():
    ep = make_episode(18, n=40)
    beh = np.array(ep.commands.behavior)
    beh[3] = DANCE  # frame 3 is in walk mode; dance is stand-only
    with pytest.raises(ValidationError) as ei:
        CommandBatch(ep.commands.t, ep.commands.axes, ep.commands.mode, beh)
    assert "frame 3" in str(ei.value)


def test_trigger_channel_out_of_range_refused():
    ep = make_episode(19, n=40)
    axes = np.array(ep.commands.axes)
    axes[4, -1] = -0.5  # gait.energy is a trigger in [0, 1]
    with pytest.raises(ValidationError) as ei:
        CommandBatch(ep.commands.t, axes, ep.commands.mode, ep.commands.behavior)
    assert "gait.energy" in str(ei.value)


# --------------------------------------------------------------------------------------------- meta


def test_meta_defaults_and_to_dict():
    m = EpisodeMeta("shy", seed=None, extra={"a": [1, 2], "b": {"c": "d"}})
    d = m.to_dict()
    assert d == {"mood": "shy", "embodiment": "unknown", "operator": "unknown", "participant": "unknown",
                 "source": "unknown", "schema_version": SCHEMA_VERSION, "seed": None,
                 "extra": {"a": [1, 2], "b": {"c": "d"}}}
    assert EpisodeMeta("shy", extra={"a": [1, 2], "b": {"c": "d"}}) == m


@pytest.mark.parametrize("mood", MOODS)
def test_every_mood_accepted(mood):
    assert EpisodeMeta(mood).mood == mood


@pytest.mark.parametrize("mood", ["ecstatic", "Happy", ""])
def test_unknown_mood(mood):
    with pytest.raises(UnknownNameError) as ei:
        EpisodeMeta(mood)
    assert ei.value.kind == "mood"
    assert ei.value.name == mood
    assert "mood" in str(ei.value)


@pytest.mark.parametrize("version", [0, SCHEMA_VERSION + 1])
def test_wrong_schema_version(version):
    with pytest.raises(ValidationError) as ei:
        EpisodeMeta("happy", schema_version=version)
    assert ei.value.field == "schema_version"
    assert ei.value.value == version


def test_extra_must_be_json_serializable():
    with pytest.raises(ValidationError) as ei:
        EpisodeMeta("happy", extra={"when": object()})
    assert ei.value.field == "extra"
