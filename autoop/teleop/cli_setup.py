"""From ``autoop teleop``'s parsed options to a runnable session: the device, the person, the model.

Kept apart from :mod:`autoop.cli.teleop_cmd` (which only declares the options) so the parser stays cheap
to build and the set-up is testable without a command line.
"""

from __future__ import annotations

import argparse
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from autoop.errors import AutoOpError
from autoop.teleop.devices import InputDevice, RecordingDevice, open_device, save_script
from autoop.teleop.persons import DrivenPerson, PersonSource, ReplayedPerson, SimulatedPerson
from autoop.teleop.session import Observer, SessionConfig, SessionReport, run_session


@dataclass
class Setup:
    """A session ready to run (:meth:`run`)."""

    out: Path
    config: SessionConfig
    device: InputDevice
    person: PersonSource
    model: Any = None
    labels: dict[str, Any] = field(default_factory=dict)
    robot_start: np.ndarray | None = None
    record_input: Path | None = None

    def run(self, observers: Sequence[Observer] = ()) -> SessionReport:
        """Run the session; ``observers`` see every tick (a viewer, :mod:`autoop.teleop.viewers`)."""
        try:
            return run_session(self.out, self.config, self.device, self.person, model=self.model,
                               observers=observers, labels=self.labels, robot_start=self.robot_start)
        finally:
            if self.record_input is not None and isinstance(self.device, RecordingDevice):
                save_script(self.record_input, self.device.events())


def _device(kind: str, script: Path | None, args: argparse.Namespace, what: str) -> InputDevice:
    if kind == "scripted" and script is None:
        raise AutoOpError(f"{what} scripted needs a script ({'--script' if what == '--device' else '--human-script'} "
                          "FILE)")
    return open_device(kind, script=script, index=getattr(args, "pad_index", 0),
                       layout=getattr(args, "pad_layout", "xbox"))


def _volume(embodiment: str) -> Any:
    import embodiments

    robot = embodiments.make(embodiment)
    try:
        return robot.scene_config.capture_volume
    finally:
        robot.close()


def build_session(args: argparse.Namespace) -> Setup:
    """The :class:`Setup` of parsed ``autoop teleop`` options (errors as :class:`AutoOpError`)."""
    from autoop.hri.human import sample_participants
    from autoop.hri.scenarios import scenario

    if args.human == "replay" and args.replay is None:
        raise AutoOpError("--human replay needs --replay DATASET (and --replay-episode N)")
    if args.checkpoint is None and args.start_driver != "model":
        raise AutoOpError("--start-driver: only with --checkpoint (without a model the operator drives throughout)")
    labels: dict[str, Any] = {"device": args.device, "human": args.human}
    robot_start = None
    participant = args.participant
    volume = _volume(args.embodiment)
    if args.human == "sim":
        sc = scenario(args.scenario)
        who = sample_participants(1, args.seed, sc.ranges)[0]
        person: PersonSource = SimulatedPerson(who, volume, args.seed, sc.habits)
        labels["human"] = f"sim:{args.scenario}"
        participant = participant or f"sim-{who.id}-seed{args.seed}"
    elif args.human == "replay":
        from autoop.data.store import Dataset

        ds = Dataset.open(args.replay)
        if args.replay_episode >= len(ds.episodes):
            raise AutoOpError(f"--replay-episode: {args.replay} has {len(ds.episodes)} episode(s) "
                              f"(0..{len(ds.episodes) - 1}), got {args.replay_episode}")
        episode = ds.episode(args.replay_episode)
        person = ReplayedPerson(episode)
        robot_start = person.start_robot_pose
        labels["human"] = f"replay:{Path(args.replay).name}:{args.replay_episode}"
        participant = participant or episode.meta.participant
    else:
        person = DrivenPerson(_device(args.human_device, args.human_script, args, "--human-device"), volume)
        labels["human"] = f"device:{args.human_device}"
        participant = participant or "live"
    model = None
    if args.checkpoint is not None:
        import torch

        from autoop.model import load_checkpoint

        torch.set_num_threads(args.threads)
        model = load_checkpoint(args.checkpoint)[0]
        labels["checkpoint"] = str(args.checkpoint)
    realtime = args.realtime if args.realtime is not None else args.device != "scripted"
    config = SessionConfig(embodiment=args.embodiment, mood=args.mood, operator=args.operator,
                           participant=participant, seconds=args.seconds, episode_seconds=args.episode_seconds,
                           seed=args.seed, realtime=realtime, split=args.split, start_driver=args.start_driver)
    device = _device(args.device, args.script, args, "--device")
    if args.record_input is not None:
        device = RecordingDevice(device)
    return Setup(Path(args.out), config, device, person, model, labels, robot_start, args.record_input)
