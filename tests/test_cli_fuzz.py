"""Fuzz over the command line (issue 21): random bad values for every numeric, name and path option of every
command, found by walking the argparse parsers (a new option is covered without touching this file).

Every case must be refused by the argument layer (autoop/cli/args.py) while the command line is parsed, so
it is cheap and does no simulator or model work; then ``main`` must return 2 with one ``autoop: error:``
line naming the option. A case fails on a Python traceback (any exception out of ``main``), on a hang
(30 s per case, SIGALRM), on an exit 0 with a non-finite number in the output, or on a value that the
parser accepts (it would start real work: a finding to fix in the layer).
"""

from __future__ import annotations

import argparse
import contextlib
import io
import random
import re
import signal
from pathlib import Path

import pytest

from autoop.cli import args as a
from autoop.cli.main import build_parser, main, parse_args

SEED = 21
CASES = 320
CASE_TIMEOUT_S = 30

#: Templates filled in per run: {dir} an existing directory, {file} a regular file, {missing} a path that
#: does not exist.
_PATH_BAD = {
    "in": ["", " ", "{missing}", "{file}/x", "{missing}/deeper/x"],
    "out": ["", " ", "{file}/x", "{file}/x/y"],
}
_NUMBER_BAD = ["nan", "NaN", "inf", "-inf", "", "abc", "1e999", "-nan", "0x10", "1,5", "--"]


def _leaves(parser: argparse.ArgumentParser, prefix: tuple[str, ...] = ()):
    subs = [act for act in parser._actions if isinstance(act, argparse._SubParsersAction)]
    if not subs:
        yield prefix, parser
    for act in subs:
        for name, sub in act.choices.items():
            yield from _leaves(sub, (*prefix, name))


def _option(act: argparse.Action) -> str:
    return act.option_strings[-1] if act.option_strings else act.dest


def _fuzzable(act: argparse.Action) -> bool:
    return act.type is not None and not isinstance(act, argparse._HelpAction)


def _bad_numbers(n: a.Number, rng: random.Random) -> list[str]:
    out = list(_NUMBER_BAD)
    if n.kind is int:
        out += ["1.5", "1e3", "2.0", str(rng.uniform(-1e6, 1e6))]
    if n.low is not None:
        out += [a.plain(n.low - 1), a.plain(n.low - rng.uniform(1, 1e9))]
        if n.kind is float:
            out.append(repr(n.low - rng.uniform(1e-9, 1.0)))
        if n.low_open:
            out.append(a.plain(n.low))
    if n.high is not None:
        out += [a.plain(n.high + 1), a.plain(n.high * 10 + rng.uniform(1, 1e6)), "1e308"]
        if n.kind is int:
            out.append(str(10**30))
        if n.high_open:
            out.append(a.plain(n.high))
    return out


def _bad_values(act: argparse.Action, rng: random.Random) -> list[str]:
    t = act.type
    if isinstance(t, a.Number):
        return _bad_numbers(t, rng)
    if isinstance(t, a.InPath):
        wrong_kind = {"dir": ["{file}"], "file": ["{dir}"], "any": []}[t.kind]
        return _PATH_BAD["in"] + wrong_kind
    if isinstance(t, a.OutPath):
        return _PATH_BAD["out"] + (["{file}"] if t.kind == "dir" else ["{dir}"])
    if isinstance(t, a.Name):
        first = t.names()[0]
        return ["", "nonexistent-name", first.upper() + "x", f" {first}", f"{first},{first}"]
    if isinstance(t, a.NameList):
        known = list(t.known() if callable(t.known) else t.known)
        return ["", ",", " , ", "foo", f"{known[0]},{known[0]}", f"{known[0]},foo"]
    if t is a.minutes:
        return ["", ",", "default", "default=x", "default=nan", "default=-1", "default=inf", "grumpy=1",
                "default=0.5,default=1", "default=0", "default=0,sad=0", "=1", "default=1e999"]
    if t is a.variant_results:
        return ["", "ours", "=x", "nope=x", "ours=", "ours=,", "ours=x,,y", "ours=x,x", " =x", "ours+=x",
                "ours+a b=x", "nope+hc=x"]
    if t is a.compare_pair:
        return ["", "ours", "ours,ours", "ours,nope", "ours,transformer,ours", "ours+,ours", ","]
    if t is a.PRIOR_STEP:
        return ["", "-1", "1.5", "nan", "nones", str(10**30)]
    if t is a.counts:
        return ["", ",", "0", "5,x", "-1", "5,0", "1.5", "nan", str(10**30)]
    raise AssertionError(f"option {_option(act)}: type {t!r} is not one of autoop/cli/args.py's validators")


def _good_value(act: argparse.Action) -> str:
    """A value the layer accepts, for the required arguments around a fuzzed one."""
    t = act.type
    if isinstance(t, a.InPath):
        return "{file}" if t.kind == "file" else "{dir}"
    if isinstance(t, a.OutPath):
        return "{missing}" if t.kind == "dir" else "{missing}.npz"
    if isinstance(t, a.Name):
        return t.names()[0]
    if t is a.variant_results:
        return "ours={dir}"
    if t is a.compare_pair:
        return "ours,transformer"
    if act.choices:
        return next(iter(act.choices))
    return "x"  # a free-form string (a protocol name, a participant id)


def _argv(path: tuple[str, ...], parser: argparse.ArgumentParser, fuzzed: argparse.Action, bad: str) -> list[str]:
    """``path OPTIONS -- POSITIONALS``: the fuzzed option as ``--opt=VALUE`` (a value may start with "-")."""
    positionals, options = [], []
    for act in parser._actions:
        if act.option_strings:
            if act is fuzzed:
                options.append(f"{act.option_strings[-1]}={bad}")
            elif act.required:
                options += [act.option_strings[-1], _good_value(act)]
        elif not isinstance(act, argparse._SubParsersAction):
            positionals.append(bad if act is fuzzed else _good_value(act))
    return [*path, *options, "--", *positionals] if positionals else [*path, *options]


def _all_cases() -> list[tuple[tuple[str, ...], str, str]]:
    rng = random.Random(SEED)
    cases = []
    for path, parser in _leaves(build_parser()):
        for act in parser._actions:
            if _fuzzable(act):
                cases += [(path, _option(act), v) for v in _bad_values(act, rng)]
    rng.shuffle(cases)
    # every option at least once, then a seeded draw of the rest
    first, rest, seen = [], [], set()
    for c in cases:
        (rest if (c[0], c[1]) in seen else first).append(c)
        seen.add((c[0], c[1]))
    return first + rest[: max(0, CASES - len(first))]


def test_every_typed_option_uses_the_argument_layer():
    """No subcommand parses a number or a path with a bare int/float/Path: each goes through
    autoop/cli/args.py (so a new option gets the shared checks, and this fuzz covers it)."""
    rng = random.Random(0)
    found = 0
    for path, parser in _leaves(build_parser()):
        for act in parser._actions:
            assert act.type not in (int, float, Path, str), (path, _option(act), act.type)
            if _fuzzable(act):
                assert _bad_values(act, rng)
                found += 1
    assert found >= 60  # every command's numbers, names and paths


@pytest.fixture(scope="module")
def sandbox(tmp_path_factory) -> dict[str, str]:
    root = tmp_path_factory.mktemp("fuzz")
    (root / "dir").mkdir()
    (root / "file").write_text("a regular file\n")
    return {"dir": str(root / "dir"), "file": str(root / "file"), "missing": str(root / "missing")}


class _Timeout(Exception):
    pass


def _alarm(signum, frame):
    raise _Timeout(f"more than {CASE_TIMEOUT_S} s")


_NONFINITE = re.compile(r"(?<![\w.])[-+]?(nan|inf|infinity)(?![\w])", re.IGNORECASE)


@pytest.mark.parametrize(("path", "option", "bad"), _all_cases(),
                         ids=lambda v: v if isinstance(v, str) else " ".join(v))
def test_a_bad_value_is_refused_at_argument_checking(path, option, bad, sandbox):
    parser = dict(_leaves(build_parser()))[path]
    act = next(x for x in parser._actions if _option(x) == option)
    argv = [s.format(**sandbox) for s in _argv(path, parser, act, bad)]
    old = signal.signal(signal.SIGALRM, _alarm)
    signal.alarm(CASE_TIMEOUT_S)
    out, err = io.StringIO(), io.StringIO()
    try:
        with contextlib.redirect_stdout(io.StringIO()), contextlib.redirect_stderr(io.StringIO()):
            try:
                parse_args(argv)
            except a.UsageError:
                refused = True
            else:
                refused = False
        with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
            code = main(argv) if refused else None
    finally:
        signal.alarm(0)
        signal.signal(signal.SIGALRM, old)
    stdout, stderr = out.getvalue(), err.getvalue()
    assert refused, f"accepted by the argument layer (the command would start work): {argv}"
    assert "Traceback" not in stderr, stderr
    if code == 0:
        assert not _NONFINITE.search(stdout), stdout
    assert code == 2, (argv, code, stderr)
    lines = [ln for ln in stderr.splitlines() if ln.startswith("autoop: error: ")]
    assert len(lines) == 1, stderr
    assert lines[0].startswith(f"autoop: error: {option}:") or f"{option}" in lines[0], lines[0]
    assert "np.float" not in lines[0] and "np.int" not in lines[0], lines[0]


def test_the_draw_is_seeded_and_covers_every_option():
    assert _all_cases() == _all_cases()
    options = {(p, _option(x)) for p, parser in _leaves(build_parser()) for x in parser._actions if _fuzzable(x)}
    assert {(c[0], c[1]) for c in _all_cases()} == options
    assert 200 <= len(_all_cases()) <= 400
