"""Capabilities: the physical meaning of normalized channels, and complete declarations."""

from __future__ import annotations

import pytest

from embodiments.capabilities import Capabilities, ChannelMap, unsupported
from interface import CATALOG, CHANNEL_NAMES, UnknownNameError


def test_stick_mapping_is_piecewise_linear_about_neutral():
    m = ChannelMap("walk.vx", True, -0.3, 0.5, "m/s", "root speed")
    assert m.to_physical(0.0) == 0.0
    assert m.to_physical(1.0) == pytest.approx(0.5)
    assert m.to_physical(-1.0) == pytest.approx(-0.3)
    assert m.to_physical(0.5) == pytest.approx(0.25)
    assert m.to_physical(-0.5) == pytest.approx(-0.15)
    for v in (-1.0, -0.3, 0.0, 0.4, 1.0):
        assert m.to_normalized(m.to_physical(v)) == pytest.approx(v)
    assert m.to_normalized(9.0) == 1.0  # clipped into the channel's range


def test_trigger_mapping_and_unsupported():
    m = ChannelMap("gait.energy", True, 0.2, 1.0, "1", "gait level")
    assert m.to_physical(0.0) == pytest.approx(0.2) and m.to_physical(1.0) == pytest.approx(1.0)
    u = unsupported("head.height", "no neck")
    assert not u.supported and u.to_physical(0.7) == 0.0


def _caps(**kw) -> Capabilities:
    base = dict(name="x", description="d", channels=tuple(unsupported(c, "n/a") for c in CHANNEL_NAMES),
                behaviors=(), unsupported_behaviors={b.name: "none" for b in CATALOG})
    base.update(kw)
    return Capabilities(**base)


def test_capabilities_must_declare_everything():
    caps = _caps()
    assert len(caps.unsupported_report()) == len(CHANNEL_NAMES) + len(CATALOG)
    with pytest.raises(ValueError, match="every channel in interface order"):
        _caps(channels=tuple(unsupported(c, "n/a") for c in reversed(CHANNEL_NAMES)))
    with pytest.raises(ValueError, match="declare every catalog behavior"):
        _caps(unsupported_behaviors={})
    with pytest.raises(UnknownNameError, match="moonwalk"):
        _caps(behaviors=("moonwalk",))
    with pytest.raises(UnknownNameError):
        ChannelMap("walk.vz", True)
