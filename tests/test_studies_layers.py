"""The layers: ``autoop`` uses ``studies``, never the reverse (issue 20, item 3). The simulated study, which
runs the evaluation's rollouts, lives in :mod:`autoop.eval.simulated_study`."""

from __future__ import annotations

import ast
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
STUDIES = ROOT / "studies"
FORBIDDEN = "autoop"


def _imports(path: Path) -> list[tuple[int, str]]:
    """``(line, module)`` of every import in ``path``, at any depth (lazy imports inside functions too), and
    of ``importlib.import_module("...")`` / ``__import__("...")`` calls with a literal name."""
    tree = ast.parse(path.read_text(encoding="utf-8"), str(path))
    out = []
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            out += [(node.lineno, a.name) for a in node.names]
        elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
            out.append((node.lineno, node.module))
        elif isinstance(node, ast.Call) and node.args and isinstance(node.args[0], ast.Constant):
            f = node.func
            name = f.attr if isinstance(f, ast.Attribute) else f.id if isinstance(f, ast.Name) else ""
            if name in ("import_module", "__import__") and isinstance(node.args[0].value, str):
                out.append((node.lineno, node.args[0].value))
    return out


def _offenders(root: Path) -> list[str]:
    return [f"{p.relative_to(root.parent)}:{line}: imports {mod}"
            for p in sorted(root.rglob("*.py")) for line, mod in _imports(p)
            if mod == FORBIDDEN or mod.startswith(FORBIDDEN + ".")]


def test_no_module_under_studies_imports_autoop():
    assert sorted(STUDIES.rglob("*.py")), "no studies package found"
    assert _offenders(STUDIES) == []


def test_the_scan_finds_an_autoop_import_at_any_depth(tmp_path):
    """The scanner itself: a top-level, a lazy (in a function) and an import_module import are all found."""
    pkg = tmp_path / "studies"
    pkg.mkdir()
    (pkg / "ok.py").write_text("import interface\nfrom studies import stats\nimport autoopx\n")
    (pkg / "top.py").write_text("from autoop.atomic import write_text\n")
    (pkg / "lazy.py").write_text("def f():\n    import autoop.eval.evaluate as e\n    return e\n")
    (pkg / "dyn.py").write_text("import importlib\nm = importlib.import_module('autoop.scale')\n")
    assert _offenders(pkg) == ["studies/dyn.py:2: imports autoop.scale", "studies/lazy.py:2: imports autoop.eval.evaluate",
                               "studies/top.py:1: imports autoop.atomic"]


def test_importing_every_studies_module_loads_no_autoop_module():
    mods = sorted(f"studies.{p.stem}" for p in STUDIES.glob("*.py") if p.stem != "__init__")
    code = ("import importlib, sys\n"
            f"for m in {mods!r}:\n    importlib.import_module(m)\n"
            "bad = sorted(m for m in sys.modules if m == 'autoop' or m.startswith('autoop.'))\n"
            "print(' '.join(bad))\n")
    r = subprocess.run([sys.executable, "-c", code], cwd=ROOT, capture_output=True, text=True, timeout=120,
                       check=False)
    assert r.returncode == 0, r.stderr
    assert r.stdout.strip() == ""


def test_study_simulate_lives_in_autoop_eval_and_its_command_still_parses():
    from autoop.cli.main import parse_args
    from autoop.eval import simulated_study

    assert not (STUDIES / "simulate.py").exists()
    args = parse_args(["study", "simulate", "--data", str(ROOT), "--out", "/tmp/unused-sim-out"])
    assert args.func.__module__ == "autoop.cli.study_cmd" and callable(simulated_study.simulate)
