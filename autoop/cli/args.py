"""The CLI's one argument layer: typed validators for every number, name and path an ``autoop`` command takes.

Every option of every subcommand is parsed by one of these ``type=`` callables (or by argparse ``choices``),
so a bad value is refused while the command line is parsed, before any file is read or written and before
any simulator or model work, and the same value gets the same message from every command::

    autoop: error: --seconds: expected a finite number > 0, got nan

(exit code 2, after the subcommand's usage line). The callables:

* :class:`Number`: an integer or a finite float within a range (:data:`COUNT`, :data:`SEED`,
  :data:`SECONDS`, :data:`ALPHA`, ... are the shared instances; ``--workers``, ``--seed``, ``--seconds``
  mean the same everywhere);
* :class:`Name` and :class:`NameList`: one name, or a comma-separated list, out of a known set (the known
  names are listed in the message; the set may be computed when the option is parsed: the registered robots);
* :class:`InPath` (an existing file or directory) and :class:`OutPath` (a file or directory that can be
  created: not empty, not under a regular file, not the other kind where it exists);
* :func:`minutes` (``mood=minutes,...``) and :func:`counts` (``5,10,20``).

:class:`Parser` is the ``argparse.ArgumentParser`` of the command and its subcommands: it prints errors as
``autoop: error: OPTION: ...``. :func:`check_args` holds the rules between options, run after parsing.
Checks that need the model (``--replan-every`` against its window) are made by the command once it has
loaded the checkpoint, before any rollout (:func:`check_runtime_options`).
"""

from __future__ import annotations

import argparse
import math
import os
import re
import sys
from collections.abc import Callable, Iterable
from dataclasses import dataclass
from pathlib import Path
from typing import Any, NoReturn

#: Seeds are drawn from [0, SEED_MAX] (numpy and torch take every one of them).
SEED_MAX: int = 2**32 - 1
#: The largest count any option takes (a process count, a number of simulations...).
COUNT_MAX: int = 2**31 - 1


class UsageError(SystemExit):
    """A command line refused by the argument layer (exit code 2); its message is on stderr already.
    :func:`autoop.cli.main.main` returns 2 for it; other callers of the parser see a SystemExit."""

    def __init__(self, message: str) -> None:
        super().__init__(2)
        self.message = message


class Parser(argparse.ArgumentParser):
    """``autoop``'s parser: every error, from parsing or from :func:`check_args`, as one line
    ``autoop: error: OPTION: ...`` after the usage, exit code 2 (:class:`UsageError`)."""

    def error(self, message: str) -> NoReturn:
        message = message.removeprefix("argument ")
        self.print_usage(sys.stderr)
        print(f"autoop: error: {message}", file=sys.stderr)
        raise UsageError(message)

    def _get_values(self, action: argparse.Action, arg_strings: list[str]) -> Any:
        # Python 3.11's argparse drops a value of "--" ("--seconds=--") and stores [] without calling type=
        if action.option_strings and action.nargs is None and arg_strings == ["--"]:
            raise argparse.ArgumentError(action, f"expected {getattr(action.type, 'expected', lambda: 'a value')()}, "
                                                 "got --")
        return super()._get_values(action, arg_strings)


def _show(text: str) -> str:
    """The value as the user typed it: bare when it reads as one number, else quoted."""
    return text if re.fullmatch(r"[+-]?[\w.]+", text) else repr(text)


def plain(x: float) -> str:
    """A number for a message: ``12.4222``, never ``np.float64(12.4222)``."""
    x = float(x)
    return f"{int(x)}" if x.is_integer() and abs(x) < 1e15 else f"{x:.6g}"


@dataclass(frozen=True)
class Number:
    """An ``int`` or a finite ``float`` in a range; ``low``/``high`` are inclusive unless ``*_open``."""

    kind: type = float
    low: float | None = None
    high: float | None = None
    low_open: bool = False
    high_open: bool = False

    @property
    def __name__(self) -> str:  # argparse names a type by it in some messages
        return "integer" if self.kind is int else "number"

    def expected(self) -> str:
        what = "an integer" if self.kind is int else "a finite number"
        lo = None if self.low is None else plain(self.low)
        hi = None if self.high is None else plain(self.high)
        if lo is not None and hi is not None:
            return f"{what} in {'(' if self.low_open else '['}{lo}, {hi}{')' if self.high_open else ']'}"
        if lo is not None:
            return f"{what} {'>' if self.low_open else '>='} {lo}"
        if hi is not None:
            return f"{what} {'<' if self.high_open else '<='} {hi}"
        return what

    def contains(self, v: float) -> bool:
        if not math.isfinite(v):
            return False
        if self.low is not None and (v <= self.low if self.low_open else v < self.low):
            return False
        return not (self.high is not None and (v >= self.high if self.high_open else v > self.high))

    def __call__(self, text: str) -> Any:
        bad = argparse.ArgumentTypeError(f"expected {self.expected()}, got {_show(text)}")
        try:
            v = int(text.strip(), 10) if self.kind is int else float(text)
        except (ValueError, AttributeError):
            raise bad from None
        if not self.contains(v):
            raise bad
        return v


COUNT = Number(int, 1, COUNT_MAX)  #: --workers, --seeds, --runs, --sims, --steps, --participants, ...
NON_NEGATIVE_COUNT = Number(int, 0, COUNT_MAX)  #: --top-up-rounds
SEED = Number(int, 0, SEED_MAX)  #: --seed, --train-seed
SECONDS = Number(float, 0.0, low_open=True)  #: --seconds, --random-seconds, --max-gap, ...
ALPHA = Number(float, 0.0, 0.5, low_open=True, high_open=True)  #: significance level (TOST uses 1 - 2 alpha)
GUIDANCE = Number(float, 0.0)  #: classifier-free guidance weight w
HOLD_SECONDS = Number(float, 0.0)  #: --mode-hold (0 allowed: no hold)
TEMPERATURE = Number(float, 0.0, low_open=True)  #: --mode-temperature (a softmax temperature, > 0)
#: --sampler-temperature: the factor on the sampler's noise, [0, autoop.model.diffusion.MAX_TEMPERATURE] (kept
#: equal by a test; this module does not import torch)
SAMPLER_TEMPERATURE = Number(float, 0.0, 2.0)
SIGMA_FRAMES = Number(float, 0.0)  #: --smoothing-sigma (frames; 0: no filter)
#: ``--prior-step none``: the sampler starts from noise again (no prior).
NO_PRIOR: int = -1


def PRIOR_STEP(text: str) -> int:
    """``--prior-step``: a diffusion step >= 0 (the model's T is checked by its config), or ``none``
    (:data:`NO_PRIOR`)."""
    if text.strip().lower() == "none":
        return NO_PRIOR
    return NON_NEGATIVE_COUNT(text)


MARGIN = Number(float, 0.0, 1.0, low_open=True, high_open=True)  #: an equivalence margin, a proportion
PORT = Number(int, 0, 65535)  #: --port (0: a free one)
FRAMES = COUNT  #: --replan-every, --label-every (the model's window is checked by the command)


def at_least(low: float, kind: type = float) -> Number:
    """A number >= ``low`` (``--episode-seconds`` >= the shortest episode, ``--episodes`` >= 2...)."""
    return Number(kind, low, COUNT_MAX if kind is int else None)


@dataclass(frozen=True)
class Name:
    """One of a known set of names (``known``: the names, or a function giving them when parsing), or one
    of ``extra`` (``all``)."""

    known: tuple[str, ...] | Callable[[], Iterable[str]]
    extra: tuple[str, ...] = ()
    kind: str = "name"

    @property
    def __name__(self) -> str:
        return self.kind

    def names(self) -> list[str]:
        known = self.known() if callable(self.known) else self.known
        return [*known, *self.extra]

    def __call__(self, text: str) -> str:
        from interface.errors import UnknownNameError

        if text in self.extra:  # "all", "unknown": no need to load the registry
            return text
        names = self.names()
        if text not in names:  # "unknown embodiment 'nao'; known embodiments: bdx, g1, talos"
            raise argparse.ArgumentTypeError(str(UnknownNameError(self.kind, text, names)))
        return text


@dataclass(frozen=True)
class NameList:
    """A comma-separated list of distinct names out of ``known`` (at least one)."""

    known: tuple[str, ...] | Callable[[], Iterable[str]]
    kind: str = "name"

    @property
    def __name__(self) -> str:
        return f"{self.kind} list"

    def __call__(self, text: str) -> list[str]:
        from interface.errors import UnknownNameError

        known = list(self.known() if callable(self.known) else self.known)
        items = [v.strip() for v in text.split(",")]
        if not all(items):
            raise argparse.ArgumentTypeError(f"expected a comma-separated list of {self.kind}s (known "
                                             f"{self.kind}s: {', '.join(known)}), got {text!r}")
        for v in items:
            if v not in known:
                raise argparse.ArgumentTypeError(str(UnknownNameError(self.kind, v, known)))
        if len(set(items)) != len(items):
            raise argparse.ArgumentTypeError(f"expected each {self.kind} once, got {text!r}")
        return items


def _nonempty(text: str, expected: str) -> Path:
    if not text.strip():
        raise argparse.ArgumentTypeError(f"expected {expected}, got an empty path")
    if "\0" in text:
        raise argparse.ArgumentTypeError(f"expected {expected}, got {text!r} (a NUL character)")
    return Path(text)


@dataclass(frozen=True)
class InPath:
    """An existing file (``kind="file"``), directory (``"dir"``) or either (``"any"``); ``noun`` names it
    in the message (``dataset directory``). Parsing checks the text (not empty); :func:`check_args` checks
    the file system after parsing (so that a command line can be parsed, as the README's tests do, where
    its files do not exist)."""

    kind: str = "any"
    noun: str = ""

    @property
    def __name__(self) -> str:
        return "path"

    def expected(self) -> str:
        return f"an existing {self._noun()}"

    def _noun(self) -> str:
        return self.noun or {"file": "file", "dir": "directory", "any": "file or directory"}[self.kind]

    def __call__(self, text: str) -> Path:
        return _nonempty(text, self.expected())

    def check(self, path: Path) -> str | None:
        """What is wrong with ``path`` (None: nothing)."""
        got = f"expected {self.expected()}, got {str(path)!r}"
        try:
            exists, is_dir, is_file = path.exists(), path.is_dir(), path.is_file()
        except OSError as e:  # a name too long, a permission denied on the way
            return f"{got}: {e.strerror}"
        if not exists:
            return f"{got}: no such {self._noun()}"
        if self.kind == "dir" and not is_dir:
            return f"{got}: not a directory"
        if self.kind == "file" and not is_file:
            return f"{got}: not a regular file"
        return None


@dataclass(frozen=True)
class OutPath:
    """A file (``kind="file"``) or directory (``"dir"``) to write: it exists as that kind, or it can be
    created (its nearest existing parent is a writable directory: no part of it is a regular file). Like
    :class:`InPath`, the file system is checked by :func:`check_args`."""

    kind: str = "dir"

    @property
    def __name__(self) -> str:
        return "path"

    def expected(self) -> str:
        return f"a path where a {'directory' if self.kind == 'dir' else 'file'} can be written"

    def __call__(self, text: str) -> Path:
        return _nonempty(text, self.expected())

    def check(self, path: Path) -> str | None:
        got = f"expected {self.expected()}, got {str(path)!r}"
        try:
            if path.exists():
                if self.kind == "dir" and not path.is_dir():
                    return f"{got}: it is a file"
                if self.kind == "file" and path.is_dir():
                    return f"{got}: it is a directory"
                return None
            for parent in path.parents:  # as typed (relative parents end at ".")
                if parent.exists():
                    if not parent.is_dir():
                        return f"{got}: {parent} is a file"
                    if not os.access(parent, os.W_OK | os.X_OK):
                        return f"{got}: {parent} is not writable"
                    break
        except OSError as e:
            return f"{got}: {e.strerror}"
        return None


def minutes(text: str) -> dict[str, float]:
    """``--minutes``: ``mood=minutes`` pairs, each mood once and known, minutes finite and >= 0, some > 0."""
    from interface import MOODS

    expected = f"expected mood=minutes pairs, e.g. default=8,angry=6 (moods: {', '.join(MOODS)})"
    out: dict[str, float] = {}
    for part in (p.strip() for p in text.split(",")):
        if not part:
            continue
        mood, eq, value = (s.strip() for s in part.partition("="))
        if not eq:
            raise argparse.ArgumentTypeError(f"{expected}, got {part!r}")
        if mood not in MOODS:
            raise argparse.ArgumentTypeError(f"{expected}, got the unknown mood {mood!r}")
        if mood in out:
            raise argparse.ArgumentTypeError(f"{expected}, each mood once; got {mood} twice")
        try:
            m = float(value)
        except ValueError:
            m = math.nan
        if not (math.isfinite(m) and m >= 0):
            raise argparse.ArgumentTypeError(f"{expected}, minutes a finite number >= 0; got {mood}={value}")
        out[mood] = m
    if not any(m > 0 for m in out.values()):
        raise argparse.ArgumentTypeError(f"{expected}, at least one above 0; got {text!r}")
    return out


def counts(text: str) -> list[int]:
    """A comma-separated list of integers >= 1 (``study power --participants 5,10,20``)."""
    try:
        out = [COUNT(x.strip()) for x in text.split(",") if x.strip()]
    except argparse.ArgumentTypeError:
        out = []
    if not out or len(out) != len([x for x in text.split(",") if x.strip()]):
        raise argparse.ArgumentTypeError(f"expected comma-separated integers in [1, {COUNT_MAX}], got {text!r}")
    return out


def embodiment(extra: tuple[str, ...] = ()) -> Name:
    """A registered robot name (robots registered by plug-ins or at run time included), or one of ``extra``."""

    def names() -> list[str]:
        import embodiments

        return embodiments.names()

    return Name(names, extra, "embodiment")


def mood(extra: tuple[str, ...] = ()) -> Name:
    from interface import MOODS

    return Name(tuple(MOODS), extra, "mood")


def operators() -> Name:
    """Who operates: ``scripted`` (one scripted operator per mood) or a named operator population."""

    def kinds() -> list[str]:
        from autoop.hri.population import operator_kinds

        return list(operator_kinds())

    return Name(kinds, (), "operator kind")


def _variants() -> tuple[str, ...]:
    from autoop.model.config import VARIANTS

    return VARIANTS


VARIANT = Name(_variants, kind="variant")
VARIANTS = NameList(_variants, kind="variant")


def variant_results(text: str) -> tuple[str, list[str]]:
    """``--variant NAME=RESULT[,RESULT...]`` (``experiments fidelity-table``): a known model variant and its
    result folders, one per training seed, none twice (the folders are read, and checked, by the command)."""
    expected = ("expected NAME=RESULT[,RESULT...] (a model variant, or VARIANT+TAG for another recipe of it, and "
                "its fidelity result folders)")
    name, eq, rest = (x.strip() for x in text.partition("="))
    if not eq:
        raise argparse.ArgumentTypeError(f"{expected}, got {text!r}")
    _table_name(name, expected)
    dirs = [d.strip() for d in rest.split(",") if d.strip()]
    if not dirs or len(dirs) != len(rest.split(",")):
        raise argparse.ArgumentTypeError(f"{expected}; got {text!r}: an empty folder name")
    if len(set(dirs)) != len(dirs):
        raise argparse.ArgumentTypeError(f"{expected}; got {text!r}: a folder twice")
    return name, dirs


def _table_name(name: str, expected: str) -> str:
    """A fidelity-table row name, ``VARIANT`` or ``VARIANT+TAG``, checked (ArgumentTypeError otherwise)."""
    from autoop.eval.fidelity_table import split_name

    try:
        base, _ = split_name(name)
    except ValueError as e:
        raise argparse.ArgumentTypeError(f"{expected}; {e}") from None
    known = _variants()
    if base not in known:
        raise argparse.ArgumentTypeError(f"{expected}; unknown variant {base!r} (known: {', '.join(known)})")
    return name


def compare_pair(text: str) -> tuple[str, str]:
    """``--compare A,B`` (``experiments fidelity-table``): two different row names (``VARIANT[+TAG]``), each
    given by a ``--variant`` (checked by the command)."""
    expected = "expected A,B: two different --variant names (VARIANT or VARIANT+TAG), a - b is reported"
    parts = [x.strip() for x in text.split(",")]
    if len(parts) != 2:
        raise argparse.ArgumentTypeError(f"{expected}, got {text!r}")
    a, b = (_table_name(x, expected) for x in parts)
    if a == b:
        raise argparse.ArgumentTypeError(f"{expected}; got {text!r}: a name against itself")
    return a, b


def leaf_parser(parser: argparse.ArgumentParser, args: argparse.Namespace) -> argparse.ArgumentParser:
    """The (sub)parser of the command that ``args`` are for (``autoop data collect``'s)."""
    while True:
        subs = [x for x in parser._actions if isinstance(x, argparse._SubParsersAction)]
        if not subs or getattr(args, subs[0].dest, None) not in subs[0].choices:
            return parser
        parser = subs[0].choices[getattr(args, subs[0].dest)]


def check_args(parser: argparse.ArgumentParser, args: argparse.Namespace) -> None:
    """After parsing, before any work: the paths against the file system (:class:`InPath`,
    :class:`OutPath`) and the rules between options (``error`` of the command's parser on the first
    broken one)."""
    leaf = leaf_parser(parser, args)
    for act in leaf._actions:
        if isinstance(act.type, (InPath, OutPath)):
            value = getattr(args, act.dest, None)
            for path in value if isinstance(value, list) else [value]:
                if path is not None and (why := act.type.check(Path(path))):
                    leaf.error(f"{act.option_strings[-1] if act.option_strings else act.dest}: {why}")
    parser = leaf
    if getattr(args, "ray_address", None) is not None and getattr(args, "backend", None) != "ray":
        parser.error("--ray-address needs --backend ray")
    if getattr(args, "no_scripted", False) and getattr(args, "command", None) == "eval" and args.checkpoint is None:
        parser.error("--no-scripted: nothing to evaluate: give --checkpoint or drop --no-scripted")


def add_runtime_options(p: argparse.ArgumentParser) -> None:
    """How the runtime reads a checkpoint (``eval``, ``fidelity``): ``--replan-every``, ``--guidance``,
    ``--discrete``, ``--mode-hold``, ``--blend-frames``, ``--sampler-variance``, ``--sampler-temperature``,
    ``--smoothing-sigma``, ``--as-operator``; :func:`runtime_overrides` collects them and
    :func:`check_runtime_options` checks them against the loaded model."""
    p.add_argument("--replan-every", type=FRAMES, default=None, help="K: frames executed per plan (default: N)")
    p.add_argument("--smoothing-sigma", type=SIGMA_FRAMES, default=None, metavar="FRAMES",
                   help="SD of the runtime's Gaussian filter over the commands sent and the plan (default: "
                        "autoop.runtime.RuntimeConfig's, 2 frames; 0: off)")
    add_inference_default_options(p)
    p.add_argument("--as-operator", default=None, metavar="ID",
                   help="the operator a model trained with --condition-operator imitates (default: any operator)")


def add_inference_default_options(p: argparse.ArgumentParser) -> None:
    """The runtime settings a checkpoint stores defaults for (``autoop.model.checkpoint.INFERENCE_DEFAULTS``):
    ``--guidance``, ``--discrete``, ``--mode-hold``, ``--blend-frames``, ``--sampler-variance``,
    ``--sampler-temperature``; not given,
    the checkpoint's own (``eval``, ``fidelity``...), or left as stored (``defaults``)."""
    p.add_argument("--guidance", type=GUIDANCE, default=None, help="guidance weight (not given: the checkpoint's)")
    p.add_argument("--discrete", choices=["argmax", "sample", "calibrated"], default=None,
                   help="how the runtime reads the mode and behavior heads (not given: the checkpoint's; calibrated "
                        "needs its calibration.json; docs/model.md)")
    p.add_argument("--mode-hold", type=HOLD_SECONDS, default=None,
                   help="seconds a mode is kept before a plan may switch it (not given: the checkpoint's; the "
                        "scripted operator holds 1)")
    p.add_argument("--blend-frames", type=NON_NEGATIVE_COUNT, default=None,
                   help="L: frames over which a new plan is shifted onto the last command sent (not given: the "
                        "checkpoint's; 0: off; docs/model.md)")
    p.add_argument("--sampler-variance", choices=["posterior", "beta"], default=None,
                   help="the variance of each denoising step (not given: the checkpoint's; docs/model.md "
                        "\"Sampler variance\")")
    p.add_argument("--sampler-temperature", type=SAMPLER_TEMPERATURE, default=None, metavar="TAU",
                   help="the factor on every noise draw of the sampler, the first included (not given: the "
                        "checkpoint's; 1: DDPM's sampler; 0: deterministic; docs/model.md \"Sampler temperature\")")


def runtime_overrides(args: argparse.Namespace) -> dict[str, Any]:
    """The :class:`~autoop.runtime.RuntimeConfig` fields :func:`add_runtime_options` set (None: not given)."""
    return {"replan_every": args.replan_every, "guidance": args.guidance, "discrete": args.discrete,
            "mode_hold": args.mode_hold, "operator": args.as_operator, "blend_frames": args.blend_frames,
            "sampler_variance": args.sampler_variance, "sampler_temperature": args.sampler_temperature,
            "smoothing_sigma": args.smoothing_sigma}


def check_runtime_options(args: argparse.Namespace, model_config: Any, checkpoint: str | Path) -> None:
    """The runtime options against the loaded model, before any rollout: ``--replan-every`` K within its
    window N (1 <= K <= N), ``--as-operator`` in its operator table."""
    from autoop.errors import AutoOpError

    n = model_config.future_frames
    if args.replan_every is not None and args.replan_every > n:
        raise AutoOpError(f"--replan-every: expected an integer in [1, {n}] (the window of {checkpoint}: {n} "
                          f"frames), got {args.replan_every}")
    try:
        model_config.operator_index(args.as_operator)
    except (LookupError, ValueError) as e:
        raise AutoOpError(f"--as-operator: {checkpoint}: {e}") from None
