"""The argument layer (autoop/cli/args.py; issue 21, item 1): the cases of the issue, each refused with one
line that names the option, the value and what is expected, before any file is written and before any
simulator or model work. docs/robustness.md ("The argument layer") lists these messages."""

from __future__ import annotations

import argparse

import pytest

from autoop.cli import args as a
from autoop.cli.main import main, parse_args
from autoop.errors import CheckpointError
from autoop.model import load_checkpoint
from autoop.model.checkpoint import DEFAULT_CHECKPOINT

# (command line, the message after "autoop: error: "); {tmp} is the test's folder, which holds an empty
# folder DS, a study S0 and a regular file "afile"; {ckpt} is the shipped checkpoint.
WINDOW = "[1, 25] (the window of {ckpt}: 25 frames)"
CASES = [
    ("data collect --out {tmp}/X --minutes default=0.5 --episode-seconds nan",
     "--episode-seconds: expected a finite number >= 5, got nan"),
    ("data collect --out {tmp}/X --minutes default=0.5 --episode-seconds -3",
     "--episode-seconds: expected a finite number >= 5, got -3"),
    ("data collect --out {tmp}/X --minutes default=0.5 --participants 0",
     "--participants: expected an integer in [1, 2147483647], got 0"),
    ("data collect --out {tmp}/X --minutes default=0.5 --seed -1",
     "--seed: expected an integer in [0, 4294967295], got -1"),
    ("train --data {tmp}/DS --out {tmp}/R --seed -1", "--seed: expected an integer in [0, 4294967295], got -1"),
    ("demo --out {tmp}/demo --seed -1", "--seed: expected an integer in [0, 4294967295], got -1"),
    ("study schedule paper --out {tmp}/S --seed -1", "--seed: expected an integer in [0, 4294967295], got -1"),
    ("study schedule paper --out {tmp}/S --participants 0",
     "--participants: expected an integer in [1, 2147483647], got 0"),
    ("eval --data {tmp}/DS --seconds 0", "--seconds: expected a finite number > 0, got 0"),
    ("eval --data {tmp}/DS --seconds -3", "--seconds: expected a finite number > 0, got -3"),
    ("eval --data {tmp}/DS --seconds nan", "--seconds: expected a finite number > 0, got nan"),
    ("eval --data {tmp}/DS --checkpoint {ckpt} --guidance nan", "--guidance: expected a finite number >= 0, got nan"),
    ("eval --data {tmp}/DS --checkpoint {ckpt} --replan-every 0",
     "--replan-every: expected an integer in [1, 2147483647], got 0"),
    ("data collect --out {tmp}/X --minutes default=0.5 --workers 0",
     "--workers: expected an integer in [1, 2147483647], got 0"),
    ("eval --data {tmp}/DS --workers 0", "--workers: expected an integer in [1, 2147483647], got 0"),
    ("demo --out {tmp}/demo --workers 0", "--workers: expected an integer in [1, 2147483647], got 0"),
    ("embodiment check bdx --random-seconds -5", "--random-seconds: expected a finite number > 0, got -5"),
    ("experiments diversity --checkpoint {ckpt} --out {tmp}/D --runs 0",
     "--runs: expected an integer in [1, 2147483647], got 0"),
    ("experiments diversity --checkpoint {ckpt} --out {tmp}/D --seconds -1",
     "--seconds: expected a finite number > 0, got -1"),
    ("study power --sims 0", "--sims: expected an integer in [1, 2147483647], got 0"),
    ("experiments table --data {tmp}/DS --out {tmp}/T --seeds 0",
     "--seeds: expected an integer in [1, 2147483647], got 0"),
    ("experiments table --data {tmp}/DS --out {tmp}/T --seconds 0", "--seconds: expected a finite number > 0, got 0"),
    ("experiments table --data {tmp}/DS --out {tmp}/T --variants ours,foo",
     ("--variants: unknown variant 'foo'; known variants: transformer, ours, w_dropout, wo_human, wo_commands, "
     "ours75, ours50")),
    ("experiments table --data {tmp}/DS --out {tmp}/T --variants=",
     ("--variants: expected a comma-separated list of variants (known variants: transformer, ours, w_dropout, "
     "wo_human, wo_commands, ours75, ours50), got ''")),
    ("study analyze {tmp}/S0 --alpha 1.5", "--alpha: expected a finite number in (0, 0.5), got 1.5"),
    ("study analyze {tmp}/S0 --alpha nan", "--alpha: expected a finite number in (0, 0.5), got nan"),
    ("data import docs/examples/session.csv {tmp}/DS2 --max-gap nan", "--max-gap: expected a finite number > 0, got nan"),
    ("data import docs/examples/session.csv {tmp}/DS2 --embodiment nao",
     "--embodiment: unknown embodiment 'nao'; known embodiments: bdx, g1, talos, unknown"),
    ("data collect --out {tmp}/X --minutes default=0.5,default=1",
     ("--minutes: expected mood=minutes pairs, e.g. default=8,angry=6 (moods: default, happy, sad, angry, shy), "
     "each mood once; got default twice")),
    ("data collect --out {tmp}/X --minutes=",
     ("--minutes: expected mood=minutes pairs, e.g. default=8,angry=6 (moods: default, happy, sad, angry, shy), "
     "at least one above 0; got ''")),
    ("data collect --out {tmp}/afile/X --minutes default=0.5",
     "--out: expected a path where a directory can be written, got '{tmp}/afile/X': {tmp}/afile is a file"),
    ("data import docs/examples/session.csv {tmp}/afile/DS",
     "out: expected a path where a directory can be written, got '{tmp}/afile/DS': {tmp}/afile is a file"),
    ("eval --data {tmp}/DS --out {tmp}/afile/E",
     "--out: expected a path where a directory can be written, got '{tmp}/afile/E': {tmp}/afile is a file"),
    ("eval --data {tmp}/DS --video {tmp}/afile/v.mp4",
     "--video: expected a path where a file can be written, got '{tmp}/afile/v.mp4': {tmp}/afile is a file"),
    ("data plot {tmp}/DS --out {tmp}/afile/P",
     "--out: expected a path where a directory can be written, got '{tmp}/afile/P': {tmp}/afile is a file"),
    ("study schedule paper --out {tmp}/afile/S",
     "--out: expected a path where a directory can be written, got '{tmp}/afile/S': {tmp}/afile is a file"),
    ("study report {tmp}/S0 --out {tmp}/afile/report.md",
     "--out: expected a path where a file can be written, got '{tmp}/afile/report.md': {tmp}/afile is a file"),
    ("train --data {tmp}/DS --out {tmp}/afile/R",
     "--out: expected a path where a directory can be written, got '{tmp}/afile/R': {tmp}/afile is a file"),
    ("eval --data {tmp}/DS --smoothing-sigma -1", "--smoothing-sigma: expected a finite number >= 0, got -1"),
    ("eval --data {tmp}/DS --checkpoint {tmp}/runs/nonexist",
     "--checkpoint: expected an existing checkpoint, got '{tmp}/runs/nonexist': no such checkpoint"),
]


@pytest.fixture(scope="module")
def tmp(tmp_path_factory):
    root = tmp_path_factory.mktemp("args")
    (root / "DS").mkdir()
    (root / "runs").mkdir()
    (root / "afile").write_text("a regular file\n")
    assert main(["study", "schedule", "paper", "--out", str(root / "S0")]) == 0
    return root


def _files(root):
    return sorted(p.relative_to(root) for p in root.rglob("*"))


@pytest.mark.parametrize(("line", "message"), CASES, ids=[c[0].split(" --")[0] + " " + c[0].split()[-1] for c in CASES])
def test_issue_21_cases_get_one_clear_line_at_argument_checking(line, message, tmp, capsys):
    fill = {"tmp": str(tmp), "ckpt": str(DEFAULT_CHECKPOINT)}
    argv = [s.format(**fill) for s in line.split()]
    capsys.readouterr()
    before = _files(tmp)
    with pytest.raises(a.UsageError):  # refused while parsing: no command code ran
        parse_args(argv)
    capsys.readouterr()
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert err.splitlines()[-1] == "autoop: error: " + message.format(**fill)
    assert "Traceback" not in err
    assert _files(tmp) == before  # nothing written


def test_replan_every_longer_than_the_window_is_refused_naming_it_before_any_rollout(tmp, capsys):
    out = tmp / "E1000"
    code = main(["eval", "--data", str(tmp / "DS"), "--checkpoint", str(DEFAULT_CHECKPOINT), "--replan-every",
                 "1000", "--out", str(out)])
    assert code == 2
    err = capsys.readouterr().err.strip()
    assert err == f"autoop: error: --replan-every: expected an integer in {WINDOW.format(ckpt=DEFAULT_CHECKPOINT)}, got 1000"
    assert not out.exists()


def test_a_missing_checkpoint_is_named_not_its_parents_config(tmp_path):
    with pytest.raises(CheckpointError) as e:
        load_checkpoint(tmp_path / "runs" / "nonexist")
    assert str(e.value).startswith(f"{tmp_path / 'runs' / 'nonexist'}: no such checkpoint")
    assert "config.json" not in str(e.value).split(":")[0]


def test_number_validators_share_one_message():
    for bad in ("nan", "inf", "-inf", "", "x", "1e999"):
        with pytest.raises(argparse.ArgumentTypeError, match="expected a finite number > 0, got"):
            a.SECONDS(bad)
    assert a.SECONDS("0.5") == 0.5 and a.COUNT(" 3 ") == 3 and a.SEED("0") == 0
    with pytest.raises(argparse.ArgumentTypeError, match=r"expected an integer in \[1, 2147483647\], got 1.5"):
        a.COUNT("1.5")
    assert a.ALPHA.expected() == "a finite number in (0, 0.5)"
    assert a.plain(12.4222) == "12.4222" and a.plain(3.0) == "3"


def test_minutes_and_counts():
    assert a.minutes("default=8, angry=6") == {"default": 8.0, "angry": 6.0}
    for bad in ("", ",", "default", "grumpy=1", "default=nan", "default=-1", "default=0", "default=1,default=2"):
        with pytest.raises(argparse.ArgumentTypeError, match="expected mood=minutes pairs"):
            a.minutes(bad)
    assert a.counts("5,10, 20") == [5, 10, 20]
    for bad in ("", "0", "5,x", "1.5"):
        with pytest.raises(argparse.ArgumentTypeError, match="expected comma-separated integers"):
            a.counts(bad)


def test_paths(tmp_path):
    (tmp_path / "f").write_text("")
    (tmp_path / "d").mkdir()
    assert a.OutPath("dir").check(tmp_path / "d") is None  # an existing folder (a run to resume)
    assert a.OutPath("dir").check(tmp_path / "new" / "deeper") is None
    assert a.OutPath("file").check(tmp_path / "f") is None
    for kind, bad, why in (("dir", "f", "it is a file"), ("file", "d", "it is a directory"),
                           ("dir", "f/x/y", "f is a file"), ("file", "f/x.npz", "f is a file")):
        assert a.OutPath(kind).check(tmp_path / bad).endswith(why)
    assert a.InPath("dir").check(tmp_path / "d") is None and a.InPath("file").check(tmp_path / "f") is None
    assert a.InPath("dir", "dataset directory").check(tmp_path / "x").endswith("no such dataset directory")
    assert a.InPath("dir").check(tmp_path / "f").endswith("not a directory")
    assert a.InPath("file").check(tmp_path / "d").endswith("not a regular file")
    for t in (a.OutPath("dir"), a.InPath("file")):
        with pytest.raises(argparse.ArgumentTypeError, match="got an empty path"):
            t(" ")


def test_the_restated_minimum_episode_length_is_collects():
    from autoop.cli.data_cmd import MIN_EPISODE_SECONDS
    from autoop.hri import collect

    assert MIN_EPISODE_SECONDS == collect.MIN_EPISODE_SECONDS


def test_the_literal_choices_are_the_models_and_the_parser_imports_no_torch():
    """args.py spells the heads' read-outs and the sampler's variances out (importing them would load torch
    at every ``autoop --help``); every subcommand that offers them offers exactly the model's."""
    import argparse
    import subprocess
    import sys

    from autoop.cli.main import build_parser
    from autoop.model.config import DISCRETE
    from autoop.model.diffusion import SAMPLER_VARIANCES

    expected = {"discrete": DISCRETE, "sampler_variance": SAMPLER_VARIANCES}
    seen = {"discrete": 0, "sampler_variance": 0}

    def walk(parser: argparse.ArgumentParser) -> None:
        for act in parser._actions:
            if isinstance(act, argparse._SubParsersAction):
                for sub in act.choices.values():
                    walk(sub)
            elif act.dest in seen and act.choices is not None:
                assert tuple(act.choices) == expected[act.dest], (parser.prog, act.dest)
                seen[act.dest] += 1

    walk(build_parser())
    assert seen["discrete"] >= 3 and seen["sampler_variance"] >= 3, seen
    code = "import sys, autoop.cli.main as m; m.build_parser(); print('torch' in sys.modules)"
    assert subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout.strip() == "False"


def test_the_runtime_options_reach_the_runtime_config(tmp):
    from autoop.eval.evaluate import runtime_config

    ds = str(tmp / "DS")
    args = parse_args(["eval", "--data", ds, "--smoothing-sigma", "4", "--sampler-temperature", "0.5"])
    rt = runtime_config(**a.runtime_overrides(args))
    assert rt.smoothing_sigma == 4.0 and rt.sampler_temperature == 0.5
    assert runtime_config(**a.runtime_overrides(parse_args(["eval", "--data", ds]))).smoothing_sigma == 2.0
