"""The fidelity benchmark's held-out set: fresh simulated interactions no training run has seen.

A set is a folder of AutoOp datasets, one per *part*: ``training`` (people like those of the training
recordings, :data:`autoop.hri.scenarios.TRAINING`) and one per held-out scenario (people the training data
does not contain: :mod:`autoop.hri.scenarios`). Each part is collected like any dataset (the scripted
operator of each mood drives bdx while the simulated person reacts to it) from the set's own seeds, which
``autoop data collect`` refuses (:func:`reserved_seed`), so no training collection can hold these people
and motions. In the benchmark the recorded human motion is replayed on every embodiment
(:mod:`autoop.eval.fidelity`).

The set is defined by its :class:`SetSpec` (versioned: :data:`FIDELITY_V1`) and built on first use
(about 2 minutes on 2 cores); ``set.json`` holds the spec and a content hash of the human motion, which
every benchmark result carries. Two results compare only when their ``set_hash`` agrees: a change to the
simulated person or to bdx's controller changes the recorded motion and so the hash.
"""

from __future__ import annotations

import hashlib
import json
from collections.abc import Callable, Iterable, Sequence
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np

from autoop.atomic import write_text
from autoop.data.store import Dataset
from autoop.errors import AutoOpError
from autoop.hri.collect import CollectConfig, collect
from autoop.hri.scenarios import SCENARIOS, TRAINING
from interface import MOODS

SET_FILE = "set.json"


@dataclass(frozen=True)
class SetPart:
    """One scenario of the set: ``minutes`` of each mood, collected from ``seed``."""

    scenario: str
    minutes: float
    seed: int

    def __post_init__(self) -> None:
        if self.scenario not in SCENARIOS:
            raise AutoOpError(f"set part: unknown scenario {self.scenario!r}; known: {', '.join(SCENARIOS)}")
        if not self.minutes > 0:
            raise AutoOpError(f"set part {self.scenario}: minutes must be positive, got {self.minutes!r}")


@dataclass(frozen=True)
class SetSpec:
    """A versioned held-out set: its parts, episode length (s), recording robot and participants per part."""

    version: str
    parts: tuple[SetPart, ...]
    episode_seconds: float = 60.0
    embodiment: str = "bdx"
    participants: int = 6
    moods: tuple[str, ...] = MOODS

    def collect_config(self, part: SetPart) -> CollectConfig:
        return CollectConfig(dict.fromkeys(self.moods, part.minutes), seed=part.seed,
                             episode_seconds=self.episode_seconds, embodiment=self.embodiment,
                             participants=self.participants, test_fraction=0.0, scenario=part.scenario)

    def to_dict(self) -> dict:
        return asdict(self)


#: Version 1: 10 episodes of 60 s per mood of training-like people, and one 60 s episode per mood of each
#: held-out scenario (4 x 5 more): 70 minutes of human motion.
FIDELITY_V1 = SetSpec("fidelity-v1", (
    SetPart(TRAINING, 10.0, 916_001),
    SetPart("outside-ranges", 1.0, 916_002),
    SetPart("ignores-robot", 1.0, 916_003),
    SetPart("stands-long", 1.0, 916_004),
    SetPart("passes-close", 1.0, 916_005),
))

SPECS: dict[str, SetSpec] = {FIDELITY_V1.version: FIDELITY_V1}


def reserved_seed(seed: int) -> str | None:
    """The set and part that own collection seed ``seed`` (None: free for training data)."""
    for spec in SPECS.values():
        for part in spec.parts:
            if part.seed == seed:
                return f"{spec.version}/{part.scenario}"
    return None


@dataclass(frozen=True)
class FidelitySet:
    """A built set: its folder, spec, the dataset of each part, the content hash of its human motion and
    each part's own (:func:`content_hashes`)."""

    root: Path
    spec: SetSpec
    parts: dict[str, Dataset]
    set_hash: str
    part_hashes: dict[str, str]

    def episodes(self, part: str) -> list[int]:
        return list(range(len(self.parts[part])))

    def first_of_each_mood(self, part: str, per_mood: int, moods: Sequence[str] | None = None) -> dict[str, list[int]]:
        """The first ``per_mood`` episode indices of ``part`` of each mood (``moods``, default the spec's),
        in index order: a fixed subset for diagnostics that run fewer episodes than the benchmark."""
        episodes = self.parts[part].episodes
        return {m: [i for i, e in enumerate(episodes) if e.meta.mood == m][:per_mood]
                for m in (self.spec.moods if moods is None else moods)}


def content_hashes(parts: dict[str, Dataset]) -> tuple[str, dict[str, str]]:
    """sha256 (16 hex) over every part's episodes (mood, human head poses, tracked flags, robot start pose),
    and the same over each part alone; every episode is read once."""
    whole = hashlib.sha256()
    each = {}
    for name in sorted(parts):
        ds, h = parts[name], hashlib.sha256()
        for i in range(len(ds)):
            e = ds.episode(i)
            for chunk in (f"{name}/{i}/{e.meta.mood}/{len(e)}".encode(),
                          np.ascontiguousarray(e.human_pose, dtype=np.float32).tobytes(),
                          np.ascontiguousarray(e.human_tracked, dtype=np.uint8).tobytes(),
                          np.ascontiguousarray(e.robot_pose[0], dtype=np.float32).tobytes()):
                whole.update(chunk)
                h.update(chunk)
        each[name] = h.hexdigest()[:16]
    return whole.hexdigest()[:16], each


def build_set(root: str | Path, spec: SetSpec = FIDELITY_V1, workers: int | None = None,
              progress: Callable[[Iterable, int], Iterable] | None = None) -> FidelitySet:
    """Collect every part of ``spec`` not yet in ``root`` (resumable, as ``autoop data collect``) and write
    ``set.json``; an existing set of another spec is refused, never overwritten."""
    root = Path(root)
    meta = root / SET_FILE
    if meta.exists():
        have = _read_meta(meta)
        if have.get("spec") != json.loads(json.dumps(spec.to_dict())):
            raise AutoOpError(f"{root} holds the set {have.get('spec', {}).get('version')!r} of another "
                              f"definition than {spec.version!r}; build into a new directory")
        return open_set(root, spec)
    root.mkdir(parents=True, exist_ok=True)
    for part in spec.parts:
        report = collect(root / part.scenario, spec.collect_config(part), workers=workers, progress=progress)
        if report.short_seconds:
            raise AutoOpError(f"{root / part.scenario}: falls left {report.short_seconds} s unrecorded after the "
                              "top-up rounds; the set is incomplete")
    parts = {p.scenario: Dataset.open(root / p.scenario) for p in spec.parts}
    set_hash, part_hashes = content_hashes(parts)
    write_text(meta, json.dumps({"spec": spec.to_dict(), "set_hash": set_hash, "part_hashes": part_hashes,
                                 "episodes": {k: len(v) for k, v in parts.items()}}, indent=2))
    return FidelitySet(root, spec, parts, set_hash, part_hashes)


def _read_meta(path: Path) -> dict:
    try:
        doc = json.loads(path.read_text())
    except (OSError, ValueError) as e:
        raise AutoOpError(f"{path}: unreadable set description ({e}); delete the folder to rebuild the set") from None
    if not isinstance(doc, dict) or "spec" not in doc or "set_hash" not in doc:
        raise AutoOpError(f"{path}: not a fidelity set description (no spec or set_hash)")
    return doc


def open_set(root: str | Path, spec: SetSpec | None = None) -> FidelitySet:
    """A built set; with ``spec``, refused unless it was built from that spec."""
    root = Path(root)
    doc = _read_meta(root / SET_FILE)
    if spec is not None and doc["spec"] != json.loads(json.dumps(spec.to_dict())):
        raise AutoOpError(f"{root}: built from {doc['spec'].get('version')!r}, not from {spec.version!r}")
    s = doc["spec"]
    loaded = SetSpec(s["version"], tuple(SetPart(**p) for p in s["parts"]), s["episode_seconds"], s["embodiment"],
                     s["participants"], tuple(s["moods"]))
    parts = {p.scenario: Dataset.open(root / p.scenario) for p in loaded.parts}
    for name, n in doc.get("episodes", {}).items():
        if name in parts and len(parts[name]) != n:
            raise AutoOpError(f"{root / name}: {len(parts[name])} episodes, the set was built with {n}")
    part_hashes = doc.get("part_hashes")
    if part_hashes is None or set(part_hashes) != set(parts):  # a set built before part hashes were kept
        part_hashes = content_hashes(parts)[1]
    return FidelitySet(root, loaded, parts, str(doc["set_hash"]), dict(part_hashes))
