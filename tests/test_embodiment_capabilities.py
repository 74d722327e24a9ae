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


def test_energy_gain_raises_the_forward_end_with_gait_energy():
    from embodiments.bdx.adapter import CAPABILITIES
    from interface import NEUTRAL, channel_index

    m = ChannelMap("walk.vx", True, -0.3, 0.5, "m/s", energy_gain=0.2)
    assert m.to_physical(1.0, 0.0) == pytest.approx(0.5)
    assert m.to_physical(1.0, 1.0) == pytest.approx(0.6)
    assert m.to_physical(-1.0, 1.0) == pytest.approx(-0.3)  # backward is not boosted
    assert m.to_normalized(0.3, 1.0) == pytest.approx(0.5)
    for e in (0.0, 0.4, 1.0):
        assert m.to_physical(m.to_normalized(0.42, e), e) == pytest.approx(0.42)
    with pytest.raises(ValueError, match="stick channels only"):
        ChannelMap("gait.energy", True, 0.0, 1.0, "1", energy_gain=0.1)
    axes = NEUTRAL.copy()
    axes[channel_index("walk.vx")] = 1.0
    axes[channel_index("gait.energy")] = 1.0
    assert CAPABILITIES.to_physical(axes)["walk.vx"] == pytest.approx(0.55)
