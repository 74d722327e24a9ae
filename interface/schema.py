"""The whole operator-interface schema as one plain dict (what ``autoop schema --json`` prints)."""

from __future__ import annotations

from typing import Any

from interface.behaviors import BEHAVIOR_NAMES, CATALOG, MAX_BEHAVIORS_PER_MOOD, NONE, behaviors_for_mood
from interface.channels import CHANNELS, MODE_TOGGLE_BUTTON, MODIFIER_BUTTON
from interface.modes import MODES, SAFE_MODE
from interface.moods import MOOD_TABLE
from interface.poses import POSE_FIELDS
from interface.safety import SafetyConfig
from interface.timing import CONTROL_HZ
from interface.version import SCHEMA_VERSION


def schema_dict() -> dict[str, Any]:
    """Every channel, mode, mood and behavior of schema version :data:`SCHEMA_VERSION`."""
    rates = SafetyConfig().rates()
    return {
        "schema_version": SCHEMA_VERSION,
        "fps": CONTROL_HZ,
        "channels": [
            {
                "index": i,
                "name": c.name,
                "kind": c.kind,
                "range": [c.low, c.high],
                "neutral": c.neutral,
                "unit": c.unit,
                "meaning": c.meaning,
                "bindings": {m: (b.describe() if b else None) for m, b in c.bindings.items()},
                "slew_rate": float(rates[i]),
            }
            for i, c in enumerate(CHANNELS)
        ],
        "modes": list(MODES),
        "safe_mode": SAFE_MODE,
        "mode_toggle_button": MODE_TOGGLE_BUTTON,
        "modifier_button": MODIFIER_BUTTON,
        "moods": [{"name": m.name, "description": m.description} for m in MOOD_TABLE],
        "behaviors": [
            {
                "id": b.id,
                "name": b.name,
                "button": b.button,
                "duration": b.duration,
                "modes": list(b.modes),
                "moods": list(b.moods),
                "description": b.description,
            }
            for b in CATALOG
        ],
        "behavior_classes": list(BEHAVIOR_NAMES),
        "none_behavior": NONE,
        "max_behaviors_per_mood": MAX_BEHAVIORS_PER_MOOD,
        "behaviors_per_mood": {m.name: [b.name for b in behaviors_for_mood(m.name)] for m in MOOD_TABLE},
        "pose_fields": list(POSE_FIELDS),
        "deadman_timeout": SafetyConfig().deadman_timeout,
    }
