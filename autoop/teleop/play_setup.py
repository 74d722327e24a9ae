"""From ``autoop play``'s parsed options to a runnable :class:`~autoop.teleop.play.PlaySetup`: the person's
device, the policies (the model loaded once, kept for live switching), the controls.

Kept apart from :mod:`autoop.cli.play_cmd` (which only declares the options) so the parser stays cheap to
build; everything here fails with an :class:`~autoop.errors.AutoOpError` before any viewer or server starts.
"""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any

from autoop.errors import AutoOpError
from autoop.teleop.devices import open_device
from autoop.teleop.play import POLICIES, PlayConfig, PlayControls, PlaySetup, PlayState


def model_policy(checkpoint: str | Path, realtime: bool, seed: int, threads: int = 1) -> Any:
    """The model of ``checkpoint`` as a :class:`~autoop.eval.rollout.ModelPolicy`; planning runs in its own
    thread when the loop keeps real time (so a plan never stalls a tick)."""
    import torch

    from autoop.eval.rollout import ModelPolicy
    from autoop.model import load_checkpoint
    from autoop.runtime import RuntimeConfig

    torch.set_num_threads(threads)
    model = load_checkpoint(checkpoint)[0]
    return ModelPolicy(model, RuntimeConfig(seed=seed, asynchronous=realtime))


def build_play(args: argparse.Namespace) -> PlaySetup:
    """The :class:`PlaySetup` of parsed ``autoop play`` options (errors as :class:`AutoOpError`)."""
    import embodiments
    from autoop.cli.study_cmd import DEFAULT_CHECKPOINT
    from autoop.eval.rollout import ScriptedPolicy

    if args.person_device == "scripted" and args.script is None:
        raise AutoOpError("--person-device scripted needs a script (--script FILE)")
    if args.script is not None and args.person_device != "scripted":
        raise AutoOpError("--script: only with --person-device scripted")
    checkpoint = args.checkpoint if args.checkpoint is not None else DEFAULT_CHECKPOINT
    if args.checkpoint is None and not (Path(checkpoint) / "config.json").is_file():
        raise AutoOpError(f"no shipped checkpoint at {checkpoint}; pass --checkpoint RUN or use --policy scripted")
    config = PlayConfig(embodiment=args.embodiment, mood=args.mood, policy=args.policy,
                        participant=args.participant, seconds=args.seconds, episode_seconds=args.episode_seconds,
                        seed=args.seed, realtime=args.realtime, deadman=args.deadman, split=args.split)
    policies: dict[str, Any] = {"scripted": ScriptedPolicy(),
                                "model": model_policy(checkpoint, args.realtime, args.seed, args.threads)}
    controls = PlayControls(PlayState(config.mood, config.policy, config.embodiment), POLICIES,
                            tuple(embodiments.names()))
    device = open_device(args.person_device, script=args.script, index=args.pad_index, layout=args.pad_layout)
    labels = {"person": f"device:{args.person_device}", "checkpoint": str(checkpoint)}
    return PlaySetup(config, device, policies, controls, Path(args.out) if args.out is not None else None, labels)
