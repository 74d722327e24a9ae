"""The evaluation's robot arguments are typed as the adapter contract's :class:`embodiments.Embodiment`
(and its observations as :class:`embodiments.Observation`), not ``Any`` (issue 20, item 5).

The modules import the contract under ``TYPE_CHECKING`` (the embodiments package loads MuJoCo and every
robot); here that block is run as a type checker reads it and every annotation is resolved."""

from __future__ import annotations

import ast
import importlib
import inspect
import typing
from collections.abc import Callable, Sequence
from pathlib import Path

import pytest

from autoop import video
from autoop.eval import evaluate
from embodiments.contract import Embodiment, Observation

#: The module (``autoop.eval.rollout`` as an attribute of the package is the function of that name).
rollout = importlib.import_module("autoop.eval.rollout")

ROOT = Path(__file__).resolve().parents[1]


def _namespace(module) -> dict:
    """The module's globals plus what its ``if TYPE_CHECKING:`` blocks import."""
    ns = dict(vars(module))
    for node in ast.parse(inspect.getsource(module)).body:
        if isinstance(node, ast.If) and ast.unparse(node.test) in ("TYPE_CHECKING", "typing.TYPE_CHECKING"):
            for imp in node.body:
                assert isinstance(imp, ast.ImportFrom) and imp.level == 0, ast.unparse(imp)
                source = importlib.import_module(imp.module)
                ns.update({a.asname or a.name: getattr(source, a.name) for a in imp.names})
    return ns


def _hints(module, fn) -> dict:
    return typing.get_type_hints(fn, globalns=_namespace(module))


@pytest.mark.parametrize("fn", [rollout.Policy.reset, rollout.ModelPolicy.reset, rollout.ScriptedPolicy.reset,
                                rollout._Run.__init__, rollout.rollout], ids=lambda f: f.__qualname__)
def test_a_robot_argument_is_an_embodiment(fn):
    assert _hints(rollout, fn)["robot"] is Embodiment


def test_the_other_robot_types_of_the_evaluation():
    assert _hints(rollout, rollout.rollouts_batched)["robots"] == Sequence[Embodiment]
    for fn in (rollout.rollout, rollout._Run.__init__):
        assert _hints(rollout, fn)["on_tick"] == Callable[[Embodiment], None] | None
    for fn in (rollout.Policy.act, rollout.ModelPolicy.act, rollout.ScriptedPolicy.act):
        assert _hints(rollout, fn)["obs"] is Observation
    assert typing.get_args(_hints(rollout, rollout._Run.observe)["return"])[-1] is Observation
    assert _hints(evaluate, evaluate._Worker._robots)["return"] == list[Embodiment]
    h = _hints(video, video.video_writer)
    assert h["robot"] is Embodiment and typing.get_args(h["return"])[1] == Callable[[Embodiment], None]


def test_no_robot_parameter_under_autoop_eval_is_untyped_or_any():
    """Every parameter named robot/robots in autoop/eval/ and autoop/video.py names the contract."""
    bad = []
    for path in [*sorted((ROOT / "autoop" / "eval").glob("*.py")), ROOT / "autoop" / "video.py"]:
        for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
            if isinstance(node, ast.FunctionDef | ast.AsyncFunctionDef):
                for arg in [*node.args.posonlyargs, *node.args.args, *node.args.kwonlyargs]:
                    if arg.arg in ("robot", "robots"):
                        ann = ast.unparse(arg.annotation) if arg.annotation is not None else ""
                        if "Embodiment" not in ann or "Any" in ann:
                            bad.append(f"{path.name}:{node.lineno} {node.name}({arg.arg}: {ann or '-'})")
    assert bad == []
