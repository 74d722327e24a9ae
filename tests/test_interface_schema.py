"""The static schema: channels, bindings, modes, moods, the behavior catalog and schema_dict()."""

from __future__ import annotations

import json

import numpy as np
import pytest

import interface
from interface.behaviors import (
    BEHAVIOR_NAMES,
    CATALOG,
    MAX_BEHAVIORS_PER_MOOD,
    NONE,
    NUM_BEHAVIOR_CLASSES,
    Behavior,
    behavior,
    behavior_id,
    behavior_name,
    behaviors_for_mood,
    check_behavior_mode,
    mood_behavior_mask,
)
from interface.channels import (
    AXES_CONTROLS,
    BUTTONS,
    CHANNEL_NAMES,
    CHANNELS,
    MODE_TOGGLE_BUTTON,
    MODIFIER_BUTTON,
    NUM_CHANNELS,
    Binding,
    Channel,
    channel,
    channel_index,
)
from interface.errors import UnknownNameError, ValidationError
from interface.modes import MODES, SAFE_MODE, mode_index, mode_name
from interface.moods import MOOD_TABLE, MOODS, mood_index, mood_name
from interface.poses import POSE_FIELDS
from interface.safety import SafetyConfig
from interface.schema import schema_dict
from interface.timing import CONTROL_HZ, DT
from interface.validation import HIGH, LOW, NEUTRAL
from interface.version import SCHEMA_VERSION

EXPECTED_CHANNELS = (
    "walk.vx",
    "walk.vy",
    "walk.yaw_rate",
    "head.pitch",
    "head.yaw",
    "head.roll",
    "head.height",
    "torso.pitch",
    "torso.roll",
    "gait.energy",
)
EXPECTED_MOODS = ("default", "happy", "sad", "angry", "shy")


# --------------------------------------------------------------------------------------------- channels


def test_exactly_ten_channels_in_vector_order():
    assert NUM_CHANNELS == 10
    assert len(CHANNELS) == 10
    assert CHANNEL_NAMES == EXPECTED_CHANNELS
    assert tuple(c.name for c in CHANNELS) == EXPECTED_CHANNELS
    assert len(set(CHANNEL_NAMES)) == 10


@pytest.mark.parametrize("i,name", list(enumerate(EXPECTED_CHANNELS)))
def test_channel_lookup_and_index(i, name):
    assert channel_index(name) == i
    assert channel(name) is CHANNELS[i]


def test_channel_kinds_and_ranges():
    kinds = {c.name: c.kind for c in CHANNELS}
    assert kinds["gait.energy"] == "trigger"
    assert all(k == "stick" for n, k in kinds.items() if n != "gait.energy")
    for c in CHANNELS:
        if c.kind == "stick":
            assert (c.low, c.high) == (-1.0, 1.0), c.name
        else:
            assert (c.low, c.high) == (0.0, 1.0), c.name
        assert c.low <= c.neutral <= c.high
        assert c.neutral == 0.0
        assert c.slew_rate > 0
        assert c.unit in {"m/s", "rad/s", "rad", "m", "1"}
        assert c.meaning


def test_low_high_neutral_arrays_match_channels_and_are_read_only():
    np.testing.assert_array_equal(LOW, [c.low for c in CHANNELS])
    np.testing.assert_array_equal(HIGH, [c.high for c in CHANNELS])
    np.testing.assert_array_equal(NEUTRAL, [c.neutral for c in CHANNELS])
    np.testing.assert_array_equal(LOW, [-1] * 9 + [0])
    np.testing.assert_array_equal(HIGH, [1] * 10)
    for arr in (LOW, HIGH, NEUTRAL):
        assert arr.shape == (10,)
        assert arr.dtype == np.float64
        with pytest.raises(ValueError):
            arr[0] = 0.5


def test_units():
    units = {c.name: c.unit for c in CHANNELS}
    assert units["walk.vx"] == units["walk.vy"] == "m/s"
    assert units["walk.yaw_rate"] == "rad/s"
    assert units["head.height"] == "m"
    assert units["gait.energy"] == "1"
    for n in ("head.pitch", "head.yaw", "head.roll", "torso.pitch", "torso.roll"):
        assert units[n] == "rad"


def test_every_channel_has_a_binding_or_explicit_none_for_each_mode():
    assert MODES == ("walk", "stand")
    for c in CHANNELS:
        assert set(c.bindings) == set(MODES), c.name
        for m in MODES:
            b = c.bindings[m]
            assert b is None or isinstance(b, Binding), (c.name, m)
            if b is not None:
                assert b.control in AXES_CONTROLS
                assert b.modifier is None or b.modifier in BUTTONS
    # Explicit None where a channel is not driven (checked by key presence above, and here by value).
    assert CHANNELS[channel_index("walk.vx")].bindings["stand"] is None
    assert CHANNELS[channel_index("torso.pitch")].bindings["walk"] is None
    assert CHANNELS[channel_index("gait.energy")].bindings["stand"] is None


def test_walk_channels_driven_only_in_walk_and_torso_only_in_stand():
    for n in ("walk.vx", "walk.vy", "walk.yaw_rate", "gait.energy"):
        assert channel(n).bindings["walk"] is not None
        assert channel(n).bindings["stand"] is None
    for n in ("torso.pitch", "torso.roll"):
        assert channel(n).bindings["walk"] is None
        assert channel(n).bindings["stand"] is not None
    for n in ("head.pitch", "head.yaw", "head.roll", "head.height"):
        assert channel(n).bindings["walk"] is not None
        assert channel(n).bindings["stand"] is not None


@pytest.mark.parametrize("mode", MODES)
def test_no_two_channels_share_a_control_and_modifier_in_a_mode(mode):
    keys = [
        (c.bindings[mode].control, c.bindings[mode].modifier) for c in CHANNELS if c.bindings[mode] is not None
    ]
    assert len(keys) == len(set(keys)), keys
    assert len(keys) >= 1


def test_trigger_channels_are_bound_to_triggers_and_sticks_to_sticks():
    for c in CHANNELS:
        for b in c.bindings.values():
            if b is None:
                continue
            if c.kind == "trigger":
                assert "trigger" in b.control, c.name
            else:
                assert "stick" in b.control, c.name


def test_reserved_buttons_are_not_used_as_channel_modifiers_other_than_lb():
    for c in CHANNELS:
        for b in c.bindings.values():
            if b is not None and b.modifier is not None:
                assert b.modifier == MODIFIER_BUTTON
    assert MODE_TOGGLE_BUTTON != MODIFIER_BUTTON
    assert MODE_TOGGLE_BUTTON in BUTTONS and MODIFIER_BUTTON in BUTTONS


def test_binding_rejects_unknown_control_and_modifier():
    with pytest.raises(UnknownNameError, match="left_stick_y"):
        Binding("left_stik_y")
    with pytest.raises(UnknownNameError):
        Binding("left_stick_y", modifier="ZZ")
    assert Binding("left_stick_x", "LB", inverted=True).describe() == "LB + left_stick_x (inverted)"
    assert Binding("right_stick_x", inverted=True).describe() == "right_stick_x (inverted)"
    assert Binding("left_stick_y", "LB").describe() == "LB + left_stick_y"
    assert Binding("right_trigger").describe() == "right_trigger"


def test_channel_constructor_checks():
    good = {"walk": None, "stand": None}
    Channel("x.y", "stick", 0.0, "1", "test", good)
    with pytest.raises(ValueError, match="bindings must name every mode"):
        Channel("x.y", "stick", 0.0, "1", "test", {"walk": None})
    with pytest.raises(ValueError, match="neutral"):
        Channel("x.y", "trigger", -0.5, "1", "test", good)
    with pytest.raises(ValueError, match="trigger"):
        Channel("x.y", "trigger", 0.0, "1", "test", {"walk": Binding("left_stick_x"), "stand": None})


def test_unknown_channel_lookup_suggests_close_names():
    with pytest.raises(UnknownNameError) as ei:
        channel("walk.vz")
    msg = str(ei.value)
    assert "unknown channel 'walk.vz'" in msg
    assert "did you mean" in msg and "'walk.vx'" in msg
    assert ei.value.kind == "channel"
    assert ei.value.name == "walk.vz"
    assert isinstance(ei.value, LookupError)
    with pytest.raises(UnknownNameError, match="at row 3"):
        channel_index("nope", where="row 3")


# -------------------------------------------------------------------------------------- modes and moods


def test_modes():
    assert SAFE_MODE == "stand"
    assert [mode_index(m) for m in MODES] == [0, 1]
    assert [mode_name(i) for i in range(2)] == ["walk", "stand"]
    with pytest.raises(UnknownNameError, match="did you mean 'walk'"):
        mode_index("wlak")
    for bad in (2, -1, True, 0.5):
        with pytest.raises(UnknownNameError):
            mode_name(bad)


def test_five_moods():
    assert len(MOOD_TABLE) == 5
    assert MOODS == EXPECTED_MOODS
    for i, m in enumerate(MOOD_TABLE):
        assert m.description
        assert mood_index(m.name) == i
        assert mood_name(i) == m.name
    with pytest.raises(UnknownNameError, match="did you mean 'happy'"):
        mood_index("hapy")
    for bad in (5, -1, False, 1.5):
        with pytest.raises(UnknownNameError):
            mood_name(bad)


# ------------------------------------------------------------------------------------ behavior catalog


def test_catalog_ids_are_one_to_k_in_order():
    k = len(CATALOG)
    assert k >= 1
    assert [b.id for b in CATALOG] == list(range(1, k + 1))
    assert NUM_BEHAVIOR_CLASSES == k + 1
    assert BEHAVIOR_NAMES[0] == NONE == "none"
    for b in CATALOG:
        assert BEHAVIOR_NAMES[b.id] == b.name
        assert behavior_id(b.name) == b.id
        assert behavior_name(b.id) == b.name
        assert behavior(b.name) is b


def test_catalog_names_and_buttons_unique_and_valid():
    names = [b.name for b in CATALOG]
    assert len(set(names)) == len(names)
    assert NONE not in names
    buttons = [b.button for b in CATALOG]
    assert len(set(buttons)) == len(buttons), buttons
    for b in CATALOG:
        parts = b.button.split("+")
        assert all(p in BUTTONS for p in parts), b.button
        assert b.button not in (MODE_TOGGLE_BUTTON, MODIFIER_BUTTON)
        assert MODE_TOGGLE_BUTTON not in parts
        if len(parts) > 1:
            assert parts[0] == MODIFIER_BUTTON
        assert b.duration > 0
        assert b.modes and set(b.modes) <= set(MODES)
        assert b.moods and set(b.moods) <= set(MOODS)
        assert b.description


@pytest.mark.parametrize("mood", EXPECTED_MOODS)
def test_each_mood_uses_one_to_eight_behaviors(mood):
    used = behaviors_for_mood(mood)
    assert 1 <= len(used) <= MAX_BEHAVIORS_PER_MOOD == 8
    assert all(mood in b.moods for b in used)
    assert used == tuple(b for b in CATALOG if mood in b.moods)


@pytest.mark.parametrize("mood", EXPECTED_MOODS)
def test_mood_behavior_mask(mood):
    mask = mood_behavior_mask(mood)
    assert len(mask) == NUM_BEHAVIOR_CLASSES
    assert mask[0] is True  # none always allowed
    allowed = {b.id for b in behaviors_for_mood(mood)}
    for i in range(1, NUM_BEHAVIOR_CLASSES):
        assert mask[i] == (i in allowed)
    assert sum(mask) == len(allowed) + 1


def test_mood_lookup_of_unknown_mood():
    with pytest.raises(UnknownNameError):
        behaviors_for_mood("grumpy")
    with pytest.raises(UnknownNameError):
        mood_behavior_mask("grumpy")


def test_behavior_lookups():
    assert behavior_id(None) == 0
    assert behavior_id("none") == 0
    with pytest.raises(UnknownNameError) as ei:
        behavior_id("danse")
    assert "did you mean 'dance'" in str(ei.value)
    with pytest.raises(UnknownNameError):
        behavior("none")  # not a catalog entry
    assert behavior_name(0) == "none"
    for bad in (-1, NUM_BEHAVIOR_CLASSES, True, 1.5):
        with pytest.raises(ValidationError) as vi:
            behavior_name(bad)
        assert vi.value.field == "behavior"


def test_check_behavior_mode():
    check_behavior_mode(None, "walk")
    check_behavior_mode("none", "walk")
    check_behavior_mode("dance", "stand")
    check_behavior_mode("nod", "walk")
    check_behavior_mode("nod", "stand")
    with pytest.raises(ValidationError) as ei:
        check_behavior_mode("dance", "walk", where="frame 7")
    assert ei.value.field == "behavior"
    assert ei.value.value == "dance"
    assert ei.value.where == "frame 7"
    assert "walk" in str(ei.value) and "frame 7" in str(ei.value)


def test_behavior_constructor_checks():
    Behavior(99, "t", "A", 1.0, ("walk",), ("happy",), "d")
    with pytest.raises(UnknownNameError):
        Behavior(99, "t", "Q", 1.0, ("walk",), ("happy",), "d")
    with pytest.raises(ValueError, match="reserved"):
        Behavior(99, "t", "RB", 1.0, ("walk",), ("happy",), "d")
    with pytest.raises(ValueError, match="reserved"):
        Behavior(99, "t", "LB", 1.0, ("walk",), ("happy",), "d")
    with pytest.raises(UnknownNameError):
        Behavior(99, "t", "A", 1.0, ("run",), ("happy",), "d")
    with pytest.raises(UnknownNameError):
        Behavior(99, "t", "A", 1.0, ("walk",), ("grumpy",), "d")
    with pytest.raises(ValueError, match="duration"):
        Behavior(99, "t", "A", 0.0, ("walk",), ("happy",), "d")


# ------------------------------------------------------------------------------------------ schema_dict


def test_schema_dict_is_json_serializable_and_round_trips():
    d = schema_dict()
    text = json.dumps(d, allow_nan=False)
    assert json.loads(text) == d


def test_schema_dict_top_level():
    d = schema_dict()
    assert d["schema_version"] == SCHEMA_VERSION == 1
    assert d["fps"] == CONTROL_HZ == 50
    assert DT == pytest.approx(1 / 50)
    assert d["modes"] == list(MODES)
    assert d["safe_mode"] == SAFE_MODE
    assert d["mode_toggle_button"] == MODE_TOGGLE_BUTTON
    assert d["modifier_button"] == MODIFIER_BUTTON
    assert d["pose_fields"] == list(POSE_FIELDS) == ["x", "y", "z", "qw", "qx", "qy", "qz"]
    assert d["deadman_timeout"] == SafetyConfig().deadman_timeout
    assert d["none_behavior"] == NONE
    assert d["max_behaviors_per_mood"] == MAX_BEHAVIORS_PER_MOOD


def test_schema_dict_channels_consistent():
    chans = schema_dict()["channels"]
    assert [c["name"] for c in chans] == list(CHANNEL_NAMES)
    for i, (c, ch) in enumerate(zip(chans, CHANNELS)):
        assert c["index"] == i
        assert c["kind"] == ch.kind
        assert c["range"] == [ch.low, ch.high]
        assert c["neutral"] == ch.neutral
        assert c["unit"] == ch.unit
        assert c["meaning"] == ch.meaning
        assert c["slew_rate"] == ch.slew_rate
        assert set(c["bindings"]) == set(MODES)
        for m in MODES:
            b = ch.bindings[m]
            assert c["bindings"][m] == (None if b is None else b.describe())


def test_schema_dict_moods_and_behaviors_consistent():
    d = schema_dict()
    assert [m["name"] for m in d["moods"]] == list(MOODS)
    assert [m["description"] for m in d["moods"]] == [m.description for m in MOOD_TABLE]
    assert d["behavior_classes"] == list(BEHAVIOR_NAMES)
    assert len(d["behaviors"]) == len(CATALOG)
    for e, b in zip(d["behaviors"], CATALOG):
        assert e == {
            "id": b.id,
            "name": b.name,
            "button": b.button,
            "duration": b.duration,
            "modes": list(b.modes),
            "moods": list(b.moods),
            "description": b.description,
        }
    assert set(d["behaviors_per_mood"]) == set(MOODS)
    for m, names in d["behaviors_per_mood"].items():
        assert names == [b.name for b in behaviors_for_mood(m)]
        assert 1 <= len(names) <= MAX_BEHAVIORS_PER_MOOD


def test_schema_dict_is_a_fresh_copy():
    d = schema_dict()
    d["channels"][0]["name"] = "tampered"
    d["modes"].append("fly")
    assert schema_dict()["channels"][0]["name"] == "walk.vx"
    assert schema_dict()["modes"] == ["walk", "stand"]


def test_package_exports():
    for name in (
        "CHANNELS", "CHANNEL_NAMES", "CATALOG", "CommandFrame", "CommandBatch", "SafetyLayer", "SafetyConfig",
        "ValidationError", "UnknownNameError", "InterfaceError", "schema_dict", "validate_axes", "clamp_axes",
        "to_heading_frame", "from_heading_frame", "yaw_of", "check_poses", "SCHEMA_VERSION",
    ):
        assert hasattr(interface, name), name
        assert name in interface.__all__
    assert issubclass(interface.ValidationError, interface.InterfaceError)
    assert issubclass(interface.ValidationError, ValueError)
    assert issubclass(interface.UnknownNameError, interface.InterfaceError)
