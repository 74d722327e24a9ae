"""The registry: built-ins, plug-ins through the ``autoop.embodiments`` entry-point group, clear errors."""

from __future__ import annotations

import sys
import textwrap

import pytest

import embodiments
from embodiments.bdx.adapter import Bdx
from embodiments.registry import Registry
from interface import UnknownNameError


def test_builtin_bdx_is_registered():
    assert embodiments.get("bdx") is Bdx
    assert "bdx" in embodiments.names()


def test_plugin_registers_through_an_entry_point(tmp_path, monkeypatch):
    """A robot in another installed package is found without editing ours."""
    pkg = tmp_path / "myrobots"
    pkg.mkdir()
    (pkg / "__init__.py").write_text(textwrap.dedent('''
        from embodiments.bdx.adapter import Bdx

        class Mini(Bdx):
            name = "mini"
    '''))
    dist = tmp_path / "myrobots-0.1.dist-info"
    dist.mkdir()
    (dist / "METADATA").write_text("Metadata-Version: 2.1\nName: myrobots\nVersion: 0.1\n")
    (dist / "entry_points.txt").write_text("[autoop.test_embodiments]\nmini = myrobots:Mini\n")
    monkeypatch.syspath_prepend(str(tmp_path))
    reg = Registry(group="autoop.test_embodiments")
    reg.register(Bdx)
    assert reg.names() == ["bdx", "mini"]
    assert reg.get("mini").__name__ == "Mini"
    sys.modules.pop("myrobots", None)


def test_broken_plugin_is_named(tmp_path, monkeypatch):
    dist = tmp_path / "broken-0.1.dist-info"
    dist.mkdir()
    (dist / "METADATA").write_text("Metadata-Version: 2.1\nName: broken\nVersion: 0.1\n")
    (dist / "entry_points.txt").write_text("[autoop.test_broken]\nghost = no_such_module:Robot\n")
    monkeypatch.syspath_prepend(str(tmp_path))
    reg = Registry(group="autoop.test_broken")
    with pytest.raises(RuntimeError, match=r"plug-in 'ghost'.*no_such_module"):
        reg.names()


def test_registering_twice_under_one_name_is_refused():
    reg = Registry(group="autoop.none")
    reg.register(Bdx)

    class Other(Bdx):
        name = "bdx"

    with pytest.raises(ValueError, match="taken"):
        reg.register(Other)
    with pytest.raises(TypeError, match=r"not an embodiments.Embodiment"):
        reg.register(int, "int")  # type: ignore[arg-type]
    with pytest.raises(UnknownNameError):
        reg.get("nope")
