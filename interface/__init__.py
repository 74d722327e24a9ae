"""The AutoOp operator-interface schema (version 1): the contract between the model and every robot.

Public API: channels, modes, moods, the behavior catalog, command frames and batches, validation and
clamping, the safety layer, and pose/frame helpers. See ``docs/interface.md``.
"""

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
from interface.channels import CHANNEL_NAMES, CHANNELS, NUM_CHANNELS, Binding, Channel, channel, channel_index
from interface.command import CommandBatch, CommandFrame, safe_stand
from interface.errors import InterfaceError, UnknownNameError, ValidationError
from interface.modes import MODES, SAFE_MODE, mode_index, mode_name
from interface.moods import MOOD_TABLE, MOODS, Mood, mood_index, mood_name
from interface.poses import (
    POSE_DIM,
    POSE_FIELDS,
    canonical_quat,
    check_poses,
    from_heading_frame,
    heading_frame,
    normalize_quat,
    quat_conj,
    quat_from_axis_angle,
    quat_from_yaw,
    quat_mul,
    quat_rotate,
    to_heading_frame,
    wrap_angle,
    yaw_of,
)
from interface.safety import SafetyConfig, SafetyLayer, SafetyStatus
from interface.schema import schema_dict
from interface.timing import CONTROL_HZ, DT
from interface.validation import HIGH, LOW, NEUTRAL, ClampReport, clamp_axes, validate_axes
from interface.version import SCHEMA_VERSION

__all__ = [name for name in dir() if not name.startswith("_")]
