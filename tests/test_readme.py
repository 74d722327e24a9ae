"""Every command README.md shows is exercised by a test, and every flag it shows exists.

README.md's fenced ``bash`` blocks are parsed line by line. Each command that starts with ``autoop``,
``python -m autoop``, ``torchrun`` or ``python benchmarks/...`` must have an entry in :data:`COMMANDS`:

* :class:`Run`: run here, end to end, in README order in one scratch directory (so ``autoop data info
  sim_data`` reads what ``autoop data collect --out sim_data`` wrote), with tiny sizes: ``set`` replaces the
  value of a flag the README command has, ``add`` appends arguments. The README's ``python`` blocks run at
  their place in the same directory, and its ``csv`` blocks are the sheets ``autoop study import`` reads.
* :class:`By`: too expensive here (the full demo, the 37-minute collection, the shipped model's training,
  torchrun, Ray); the named test runs the same command with reduced arguments (``varies``).

Whatever a test changes (``set``, ``add``, ``varies``) must be shown somewhere in README.md, so that a reader
sees the knob; only the flags in :data:`RESOURCE_FLAGS` (how many processes or threads, progress output) are
exempt. A README command without an entry, an entry whose command is gone from the README, a named test that
does not exist, and a flag that the command's parser does not know all fail here.

Paths under ``docs/``, ``autoop/checkpoints/``, ``benchmarks/`` and ``tests/`` are the repository's files;
every other path is relative to the scratch directory.
"""

from __future__ import annotations

import argparse
import ast
import contextlib
import importlib.util
import io
import os
import re
import shlex
import sys
import time
import tomllib
from dataclasses import dataclass, field
from pathlib import Path

import pytest

from autoop.cli.main import build_parser, main

ROOT = Path(__file__).resolve().parents[1]
README = (ROOT / "README.md").read_text(encoding="utf-8")

#: The two set-up commands, exactly (tests/test_cli.py checks that .ci/run runs the second).
SETUP = ("pip install -e . && autoop demo --out demo_out",
         "bash scripts/install-test-browser && pip install -e '.[test]' && python -m pytest -q -m \"not slow\"")

#: Flags that only choose resources or output, not what is computed: a test may add them unannounced.
RESOURCE_FLAGS = frozenset({"--workers", "--threads", "--quiet", "--json"})

#: Path prefixes that name the repository's own files (resolved against the checkout, must exist).
REPO_PATHS = ("docs/", "autoop/checkpoints/", "benchmarks/", "tests/")

QUICK_DEMO = "tests/test_demo.py::test_quick_demo_writes_a_report_that_matches_its_json"
#: slow (not in CI): the command exactly as README.md shows it
FULL_DEMO = "tests/test_demo.py::test_full_default_demo_with_the_shipped_checkpoint"


@dataclass(frozen=True)
class Run:
    """Run here, in README order: ``set`` flag -> value (the flag must be in the command), ``add`` more
    arguments, ``stdin`` typed input."""

    set: dict[str, str] = field(default_factory=dict)
    add: tuple[str, ...] = ()
    stdin: str | None = None


@dataclass(frozen=True)
class By:
    """Exercised by ``tests`` (``path::name``; the first runs in ``-m "not slow"``), which set ``varies``
    differently; ``omits``: flags of the README command that those tests leave at their default."""

    tests: tuple[str, ...]
    varies: tuple[str, ...] = ()
    omits: tuple[str, ...] = ()


FIVE_MOODS_TINY = "default=0.16,happy=0.16,sad=0.16,angry=0.16,shy=0.16"  # 2 episodes of 5 s per mood

#: README command (as ``shlex.join`` writes it, comments dropped) -> how it is exercised.
COMMANDS: dict[str, Run | By] = {
    # set-up
    "autoop demo --out demo_out": By((QUICK_DEMO, FULL_DEMO), varies=("--quick", "--checkpoint")),
    "autoop demo --quick --out demo_quick": By((QUICK_DEMO,), varies=("--checkpoint",)),
    # record or import
    "autoop schema": Run(),
    "autoop schema --json": Run(),
    "autoop data import docs/examples/session.csv my_dataset --embodiment bdx --operator op1 "
    "--participant p01": Run(),
    "autoop data info my_dataset": Run(),
    "autoop data info my_dataset --json": Run(),
    # evaluate on your own human motion
    "autoop data import docs/examples/human_only.csv lab_motion --human-only --split test": Run(),
    "autoop data info lab_motion": Run(),
    "autoop eval --checkpoint autoop/checkpoints/default --data lab_motion --embodiment bdx --seeds 1":
        Run(add=("--seconds", "2", "--workers", "1")),
    # teleoperate
    "autoop teleop --embodiment bdx --out my_teleop --device gamepad --mood happy --operator op1 --participant p01":
        By(("tests/test_teleop.py::test_a_scripted_gamepad_drives_the_robot_and_the_dataset_reads_back_those_commands",),
           varies=("--device", "--script", "--seconds", "--episode-seconds")),
    "autoop teleop --embodiment g1 --out scripted_teleop --device scripted --script docs/examples/teleop-session.json "
    "--mood happy --operator op1": Run(),
    "autoop data info scripted_teleop": Run(),
    # be the participant
    "autoop play --embodiment bdx --person-device keyboard --policy model --viewer browser --port 8080":
        By(("tests/test_browser_view.py::test_the_page_shows_the_scene_and_status_and_its_mood_control_changes_the_session",),
           varies=("--person-device", "--policy", "--port", "--script", "--seconds", "--out")),
    "autoop play --embodiment g1 --person-device scripted --script docs/examples/play-walk.json --policy scripted "
    "--mood happy --viewer none --seconds 7 --no-realtime --out played": Run(set={"--seconds": "4"}),
    "autoop teleop --embodiment bdx --out shared --device gamepad --checkpoint autoop/checkpoints/default "
    "--operator op1 --seconds 600 --episode-seconds 30 --seed 1":
        By(("tests/test_teleop.py::test_a_takeover_and_hand_back_are_recorded_and_marked",),
           varies=("--device", "--script", "--seconds", "--episode-seconds", "--seed", "--mood")),
    # collect
    "autoop data collect --out sim_data --minutes default=2,happy=2,sad=2,angry=2,shy=2 --episode-seconds 30 "
    "--seed 1": Run(set={"--minutes": FIVE_MOODS_TINY, "--episode-seconds": "5"}, add=("--workers", "1")),
    "autoop data collect --out ds37 --minutes default=8,angry=6,sad=8,shy=7,happy=8 --seed 0":
        By(("tests/test_hri_collect.py::test_cli_collect_and_info_and_plot",),
           varies=("--minutes", "--episode-seconds", "--seed")),
    "autoop data info sim_data": Run(),
    "autoop data plot sim_data --out sim_plots": Run(),
    # train
    "autoop train --data sim_data --out runs/tiny --config tiny --seed 0":
        Run(add=("--steps", "10", "--threads", "1", "--quiet")),
    "autoop train --data ds37 --out runs/ours --config default --steps 6000 --seed 0 --threads 1":
        By(("tests/test_train_run.py::test_cli_run_writes_checkpoint_history_and_curve",),
           varies=("--config", "--steps"), omits=("--threads",)),
    # evaluate
    "autoop eval --checkpoint autoop/checkpoints/default --data sim_data --embodiment all --mood all "
    "--seeds 3 --out eval_shipped":
        Run(set={"--mood": "default", "--seeds": "1"}, add=("--seconds", "1", "--workers", "1")),
    "autoop eval --checkpoint runs/tiny --data sim_data --embodiment bdx --seconds 10":
        Run(set={"--seconds": "2"}, add=("--seeds", "1", "--workers", "1")),
    "autoop experiments table --data sim_data --out quick_table --config tiny --variants ours,transformer "
    "--seeds 1 --seconds 10": Run(set={"--seconds": "2"}, add=("--steps", "5", "--workers", "1")),
    "autoop experiments diversity --checkpoint autoop/checkpoints/default --out figures --runs 5":
        Run(set={"--runs": "2"}, add=("--seconds", "2")),
    "autoop demo --checkpoint runs/tiny --out demo_tiny": By((QUICK_DEMO,), varies=("--quick",)),
    "python benchmarks/copycat_probe.py --checkpoint autoop/checkpoints/default --data sim_data "
    "--windows 600": Run(set={"--windows": "40"}),
    "autoop fidelity --set fidelity-v1 --out fid_shipped --embodiment all --seeds 2":
        By(("tests/test_fidelity.py::test_the_command_writes_its_table_figure_and_json_and_refuses_a_used_folder",),
           varies=("--set", "--embodiment", "--seeds")),
    "autoop data dagger --checkpoint autoop/checkpoints/default --out round1.npz --minutes "
    "default=8,angry=6,sad=8,shy=7,happy=8 --seed 101":
        By(("tests/test_hri_dagger.py::test_the_commands_collect_a_round_and_train_on_it",),
           varies=("--minutes", "--seed", "--episode-seconds", "--label-every")),
    "autoop train --data ds37 --extra-windows round1.npz --out runs/dagger1 --seed 0":
        By(("tests/test_hri_dagger.py::test_the_commands_collect_a_round_and_train_on_it",),
           varies=("--config", "--steps")),
    # look at an episode or a rollout
    "autoop view sim_data --episode 0 --out sim_data_episode0.rrd": Run(add=("--no-viewer",)),
    "autoop eval --checkpoint autoop/checkpoints/default --data sim_data --split all --seeds 1 --seconds 10 "
    "--rrd rrd_shipped --video rrd_shipped/rollout.mp4":
        By(("tests/test_view.py::test_eval_writes_the_rrd_of_each_rollout_with_its_video",), varies=("--seconds",)),
    # add a robot
    "autoop embodiment list": Run(),
    "autoop embodiment check bdx --probe forward_50 --probe turn_left": Run(),
    # user study
    "autoop study power --target paper-mood --participants 5,10,20,40": Run(),
    "autoop study schedule paper --participants 20 --seed 0 --out lab/study1": Run(),
    "autoop study schedule docs/examples/study-pilot.toml --seed 1 --out lab/pilot": Run(),
    "autoop study simulate --data sim_data --embodiment bdx --participants 8 --seconds 20 --out lab/sim":
        Run(set={"--participants": "2", "--seconds": "2"}, add=("--workers", "1")),
    # the paper's protocol: 4 operator trials, 4 mood trials, 3 questions; "1" is a valid answer to each
    "autoop study enter lab/study1 --participant P01": Run(stdin="1\n" * 11),
    "autoop study import lab/study1 answers.csv": Run(),
    "autoop study import lab/study1 likert.csv --kind questionnaire": Run(),
    "autoop study analyze lab/study1": Run(),
    "autoop study report lab/study1 --out lab/study1/report.md": Run(),
    # scale out
    "autoop eval --checkpoint autoop/checkpoints/default --data sim_data --embodiment all --mood all "
    "--seeds 5 --backend ray": By(("tests/test_scale.py::test_eval_cli_with_ray_backend_matches_process",),
                        varies=("--mood", "--seeds", "--seconds"), omits=("--embodiment",)),
    "torchrun --standalone --nproc_per_node=2 -m autoop train --data ds37 --out runs/ddp --config default":
        By(("tests/test_train_distributed.py::test_torchrun_two_processes_write_one_loadable_run",),
           varies=("--config", "--steps")),
}

#: What the end-to-end run must leave behind (beyond every command's exit status 0).
OUTPUTS = ("my_dataset/meta/info.json", "lab_motion/meta/info.json", "scripted_teleop/meta/info.json", "played/meta/info.json",
           "sim_data/meta/info.json", "sim_plots/trajectories.png",
           "runs/tiny/model.safetensors", "eval_shipped/eval.md", "quick_table/table.md",
           "lab/study1/schedule.csv", "lab/pilot/schedule.csv", "lab/sim/bdx/responses.csv",
           "lab/study1/responses.csv", "lab/study1/questionnaire.csv", "lab/study1/report.md",
           "sim_data_episode0.rrd")

#: Numbers README.md quotes, and the file it names as their source (each must hold the number).
QUOTED = {
    **dict.fromkeys(("68.9", "62.7", "69.1", "60.7", "77.6", "78.1", "49.0", "54.2", "53.5", "58.2", "64.5",
                     "64.0", "141.2", "156.1", "132.8", "151.5", "133.3", "139.0", "133.4", "136.5", "124.2",
                     "135.3", "124.0", "120.8", "79.7", "78.2", "71.7", "81.3", "85.0", "98.1 %", "94.6 %",
                     "95.0 %", "97.6", "79.5 %", "87.0 %", "75.8 %", "60.8 %", "62.5 %", "57.1 %", "24 of 150",
                     "0.57", "99.6 %", "1624 s", "37-minute", "11.1", "8.5", "12.8", "9.9"), "autoop/checkpoints/default/README.md"),
    **dict.fromkeys(("93.1", "95.6", "87.6", "90.7", "86.7"), "docs/model.md"),
    **dict.fromkeys(("83 %", "43 %", "1.1-1.4 m", "35.2 %", "21.4", "91.0 %", "99.4 %", "74.5 %", "68.7 %",
                     "+12.3", "+15.2", "+17.8", "+5.4", "30.3", "22.1", "34.8 %", "57.2 %", "28.8", "+2.5"),
                    "docs/evaluation.md"),
    **dict.fromkeys(("7 %", "57 %", "5.2", "8.7", "8.9", "16.0", "7.2", "94 %", "14.5",
                     "21.0", "7.6", "9.7", "0.53", "97.1 %", "14.8°"), "docs/model.md"),
    **dict.fromkeys(("\u22125.5", "\u22126.9", "\u22122.3", "4 of 70"), "docs/evaluation.md"),  # U+2212 minus
    **dict.fromkeys(("83.8 %", "97.5 %"), "docs/evaluation.md"),
    **dict.fromkeys(("6.6°", "7.3°", "3-5°", "12-14°", "87 %", "98 %"), "docs/evaluation.md"),
    "67.9 %": "docs/model.md",
    "70 minutes": "docs/fidelity.md", "14.4 minutes": "docs/fidelity.md",
    "20 times": "docs/robustness.md", "25 episodes": "docs/robustness.md", "12 episodes": "docs/robustness.md",
    "0.23 x": "docs/bdx.md", "97-131 s": "docs/hri-data.md", "about 5 min": "docs/studies.md",
    "about 5 minutes on 2 cores": "autoop/cli/demo_cmd.py",
}


# ---- reading README.md ------------------------------------------------------------------------------------

def blocks(lang: str) -> list[str]:
    return re.findall(rf"^```{lang}\n(.*?)^```", README, re.DOTALL | re.MULTILINE)


def bash_lines() -> list[list[str]]:
    """Every command of the bash blocks as tokens (comments dropped, `&&` chains split)."""
    out = []
    for block in blocks("bash"):
        for line in block.replace("\\\n", " ").splitlines():
            tokens = shlex.split(line, comments=True)
            while tokens:
                cut = tokens.index("&&") if "&&" in tokens else len(tokens)
                out.append(tokens[:cut])
                tokens = tokens[cut + 1:]
    return out


def strip_env(tokens: list[str]) -> list[str]:
    """Drop leading ``NAME=value`` assignments."""
    i = 0
    while i < len(tokens) and re.fullmatch(r"[A-Z_][A-Z0-9_]*=.*", tokens[i]):
        i += 1
    return tokens[i:]


def is_checked(tokens: list[str]) -> bool:
    t = strip_env(tokens)
    return bool(t) and (t[0] in ("autoop", "torchrun") or t[:3] == ["python", "-m", "autoop"]
                        or (t[0] == "python" and len(t) > 1 and t[1].startswith("benchmarks/")))


def readme_commands() -> list[str]:
    return [shlex.join(t) for t in bash_lines() if is_checked(t)]


def shown_code() -> str:
    """Everything README.md shows as code: fenced blocks and inline spans."""
    fenced = re.findall(r"^```\w*\n(.*?)^```", README, re.DOTALL | re.MULTILINE)
    return "\n".join(fenced + re.findall(r"`([^`\n]+)`", README))


def flags(tokens: list[str]) -> list[str]:
    return [t.split("=", 1)[0] for t in tokens if t.startswith("--")]


def autoop_argv(tokens: list[str]) -> list[str] | None:
    """The arguments of the ``autoop`` command inside a README command (None for a benchmark)."""
    t = strip_env(tokens)
    if t[0] == "autoop":
        return t[1:]
    if t[:3] == ["python", "-m", "autoop"]:
        return t[3:]
    if t[0] == "torchrun":
        from torch.distributed.run import get_args_parser

        args = get_args_parser().parse_args(t[1:])
        assert args.module and args.training_script == "autoop", f"torchrun must run -m autoop: {t}"
        return list(args.training_script_args)
    return None


def subparser(words: list[str]) -> tuple[argparse.ArgumentParser, list[str]]:
    """The parser of the (sub)command named by the leading words, and the words left."""
    parser = build_parser()
    while words:
        subs = [a for a in parser._actions if isinstance(a, argparse._SubParsersAction)]
        if not subs or words[0] not in subs[0].choices:
            break
        parser, words = subs[0].choices[words[0]], words[1:]
    return parser, words


def options(parser: argparse.ArgumentParser) -> set[str]:
    return {s for a in parser._actions for s in a.option_strings}


def all_options(parser: argparse.ArgumentParser | None = None) -> set[str]:
    parser = parser or build_parser()
    found = options(parser)
    for a in parser._actions:
        if isinstance(a, argparse._SubParsersAction):
            for sub in a.choices.values():
                found |= all_options(sub)
    return found


def load_benchmark(script: str):
    path = ROOT / script
    spec = importlib.util.spec_from_file_location(f"readme_{path.stem}", path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def run_benchmark(script: str, argv: list[str], monkeypatch) -> int:
    """``python benchmarks/X.py ARGS`` in this process (their ``main()`` reads ``sys.argv``)."""
    module = load_benchmark(script)
    monkeypatch.setattr(sys, "argv", [str(ROOT / script), *argv])
    try:
        return int(module.main() or 0)
    except SystemExit as e:
        return e.code if isinstance(e.code, int) else 1


def benchmark_help(script: str, monkeypatch, capsys) -> str:
    capsys.readouterr()
    assert run_benchmark(script, ["--help"], monkeypatch) == 0
    return capsys.readouterr().out


def find_test(test_id: str) -> tuple[str, str]:
    """(the module's source, the test function's source) of ``tests/x.py::name``, or fail."""
    path, _, name = test_id.partition("::")
    file = ROOT / path
    assert file.is_file(), f"{test_id}: no file {path}"
    source = file.read_text(encoding="utf-8")
    for node in ast.parse(source).body:
        if isinstance(node, ast.FunctionDef) and node.name == name:
            return source, ast.get_source_segment(source, node)
    pytest.fail(f"{test_id}: {path} has no test function {name!r}")


# ---- the table against the README ------------------------------------------------------------------------

def test_setup_commands_are_the_two_documented_ones():
    """Each set-up command is a bash block of its own, word for word, the demo first."""
    alone = [b.strip() for b in blocks("bash")]
    for cmd in SETUP:
        assert cmd in alone, f"README.md lost its set-up command (a bash block of its own): {cmd}"
    assert alone.index(SETUP[0]) < alone.index(SETUP[1])
    assert SETUP[1] in (ROOT / ".ci" / "run").read_text()


def test_every_readme_command_has_an_entry_and_every_entry_a_command():
    shown = readme_commands()
    missing = [c for c in shown if c not in COMMANDS]
    assert not missing, "README.md shows commands no test exercises (add to COMMANDS):\n" + "\n".join(missing)
    stale = [c for c in COMMANDS if c not in shown]
    assert not stale, "COMMANDS has entries README.md no longer shows:\n" + "\n".join(stale)
    assert len(shown) == len(set(shown)), "a command is shown twice"


def test_every_command_parses_with_the_flags_it_shows(monkeypatch, capsys):
    helps: dict[str, str] = {}
    for cmd in readme_commands():
        tokens = shlex.split(cmd)
        argv = autoop_argv(tokens)
        if argv is None:  # a benchmark script
            script = strip_env(tokens)[1]
            helps.setdefault(script, benchmark_help(script, monkeypatch, capsys))
            unknown = [f for f in flags(tokens) if f not in helps[script]]
            assert not unknown, f"{cmd}: {script} has no {unknown}"
            continue
        try:
            build_parser().parse_args(argv)
        except SystemExit:
            pytest.fail(f"`{cmd}` does not parse: {capsys.readouterr().err.strip()}")
        for t in tokens:  # the repository's own files it names
            if t.startswith(REPO_PATHS):
                assert (ROOT / t).exists(), f"{cmd}: no {t} in the repository"


def test_inline_commands_and_flags_exist():
    everything = all_options()
    for span in re.findall(r"`([^`\n]+)`", README):
        tokens = span.split()
        if tokens[0] == "autoop":
            parser, words = subparser(tokens[1:])
            unknown = [f for f in flags(words) if f not in options(parser)]
            assert not unknown, f"`{span}`: `{parser.prog}` has no {unknown}"
        elif tokens[0].startswith("--"):
            assert tokens[0].split("=")[0] in everything, f"`{span}`: no autoop command has {tokens[0]}"


def test_other_shell_lines_name_what_exists():
    """``pip install`` extras and ``python -m pytest`` paths of the bash blocks."""
    extras = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]["optional-dependencies"]
    for tokens in bash_lines():
        t = strip_env(tokens)
        if t[:2] == ["pip", "install"]:
            for spec in t[2:]:
                m = re.fullmatch(r"-e|\.(?:\[(\w+)\])?", spec)
                assert m, f"unexpected pip argument {spec!r}"
                extra = m.group(1)
                assert extra is None or extra in extras, f"pyproject.toml has no extra [{extra}]"
        elif t[:3] == ["python", "-m", "pytest"]:
            for arg in t[3:]:
                if arg.startswith("tests/"):
                    assert (ROOT / arg.split("::")[0]).is_file(), f"no {arg}"
        elif t[:1] == ["bash"] and len(t) == 2 and t[1].startswith("scripts/"):
            assert (ROOT / t[1]).is_file(), f"no {t[1]}"
        else:
            assert is_checked(t), f"README.md shows a command this test does not know: {shlex.join(t)}"


def test_run_entries_change_only_what_the_readme_shows():
    code = shown_code()
    for cmd, entry in COMMANDS.items():
        if not isinstance(entry, Run):
            continue
        tokens = shlex.split(cmd)
        for flag in entry.set:
            assert flag in tokens, f"{cmd}: sets {flag}, which the command does not have"
        for flag in flags(list(entry.add)):
            assert flag in RESOURCE_FLAGS or flag in code, f"{cmd}: adds {flag}, which README.md never shows"


def test_named_tests_exist_and_run_the_same_command():
    code = shown_code()
    for cmd, entry in COMMANDS.items():
        if not isinstance(entry, By):
            continue
        tokens = shlex.split(cmd)
        argv = autoop_argv(tokens) or []
        _, words = subparser(argv)
        command_words = argv[: len(argv) - len(words)]
        for test_id in entry.tests:
            module, _function = find_test(test_id)
            for word in command_words:  # e.g. "data", "collect"
                assert f'"{word}"' in module, f"{test_id} does not run `autoop {' '.join(command_words)}`"
            for flag in flags(tokens):
                assert flag in entry.omits or flag in module, f"{test_id}: never passes {flag} ({cmd})"
            for flag in entry.varies:
                assert flag in module, f"{test_id}: does not pass {flag}, which it is said to vary"
        for flag in entry.varies:
            assert flag in code, f"{cmd}: its test varies {flag}; README.md must show it"
        for flag in entry.omits:
            assert flag in tokens, f"{cmd}: omits {flag}, which the command does not have"


def test_quoted_numbers_are_in_the_sources_the_readme_names():
    for number, source in QUOTED.items():
        assert number in README, f"README.md no longer quotes {number!r}; drop it from QUOTED"
        assert number in (ROOT / source).read_text(encoding="utf-8"), \
            f"README.md quotes {number!r} from {source}, which does not say it (any more): update README.md"


def test_links_resolve():
    for target in re.findall(r"\]\(([^)#]+)(?:#[^)]*)?\)", README):
        if "://" not in target:
            assert (ROOT / target).exists(), f"README.md links to a missing file: {target}"


# ---- the commands, end to end ----------------------------------------------------------------------------

def tiny_argv(cmd: str, entry: Run) -> list[str]:
    tokens = strip_env(shlex.split(cmd))
    out, i = [], 0
    while i < len(tokens):
        t = tokens[i]
        if t in entry.set:
            out += [t, entry.set[t]]
            i += 2
            continue
        script = tokens[0] == "python" and i == 1  # run_benchmark finds the script itself
        out.append(str(ROOT / t) if t.startswith(REPO_PATHS) and not script else t)
        i += 1
    out += list(entry.add)
    return out


def csv_sheets() -> dict[str, str]:
    """README.md's csv blocks, by the file name ``autoop study import`` reads them from."""
    names = {"participant,block,trial,response": "answers.csv", "participant,item,score": "likert.csv"}
    sheets = {names[b.splitlines()[0]]: b for b in blocks("csv")}
    assert set(sheets) == set(names.values()), "README.md must show answers.csv and likert.csv"
    return sheets


def test_readme_commands_run_end_to_end(tmp_path, monkeypatch, capsys):
    """Every Run entry and every python block, in README order, in one directory, with tiny sizes."""
    monkeypatch.chdir(tmp_path)
    monkeypatch.setenv("OMP_NUM_THREADS", "1")
    for name, text in csv_sheets().items():
        (tmp_path / name).write_text(text)
    # the bash commands and python blocks in the order README.md shows them
    steps = []
    for m in re.finditer(r"^```(bash|python)\n(.*?)^```", README, re.DOTALL | re.MULTILINE):
        if m.group(1) == "python":
            steps.append(("python", m.group(2)))
        else:
            for line in m.group(2).replace("\\\n", " ").splitlines():
                tokens = shlex.split(line, comments=True)
                if tokens and is_checked(tokens) and isinstance(COMMANDS.get(shlex.join(tokens)), Run):
                    steps.append(("bash", shlex.join(tokens)))
    assert sum(kind == "bash" for kind, _ in steps) == sum(isinstance(e, Run) for e in COMMANDS.values())
    timings = []
    for kind, what in steps:
        capsys.readouterr()
        t0 = time.perf_counter()
        if kind == "python":
            with contextlib.redirect_stdout(io.StringIO()):
                exec(compile(what, "README.md python block", "exec"), {"__name__": "__readme__"})  # noqa: S102 - runs README's own python
            timings.append((time.perf_counter() - t0, what.splitlines()[0]))
            continue
        entry = COMMANDS[what]
        argv = tiny_argv(what, entry)
        if entry.stdin is not None:
            monkeypatch.setattr(sys, "stdin", io.StringIO(entry.stdin))
        if argv[0] == "python":
            code = run_benchmark(argv[1], argv[2:], monkeypatch)
        else:
            code = main(argv[1:])
        timings.append((time.perf_counter() - t0, shlex.join(argv)))
        if code != 0:
            err = capsys.readouterr().err[-3000:]
            pytest.fail(f"`{what}` (run as `{shlex.join(argv)}`) exited {code}:\n{err}")
    capsys.readouterr()
    print("README commands, seconds each (shown with -rP or -s):")
    for seconds, what in timings:
        print(f"{seconds:6.1f}  {what.replace(str(ROOT) + os.sep, '')}")
    missing = [p for p in OUTPUTS if not (tmp_path / p).exists()]
    assert not missing, f"the README's commands did not write {missing}"
    assert list((tmp_path / "figures").glob("*.png")), "experiments diversity wrote no figure"
    from studies.sheets import load_study

    study = load_study(tmp_path / "lab" / "study1")
    by = {p: sum(r.participant == p for r in study.responses) for p in ("P01", "P02")}
    assert by == {"P01": 8, "P02": 4}, by  # P01 typed every trial, P02 came from answers.csv
    assert len(study.answers) == 3 + 2  # P01's three questions, P02's two from likert.csv
