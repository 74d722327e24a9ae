"""Study protocols: a small TOML file of blocks, conditions, trial durations and questionnaire items.

The format is documented in docs/studies.md; ``studies/protocols/paper.toml`` is the paper's study.
Every error names the file and the key path (``block[2].conditions``).
"""

from __future__ import annotations

import hashlib
import tomllib
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from interface import MOODS
from studies.errors import StudyError, decode_utf8

#: Block kinds: who is shown what, and what the participant answers.
OPERATOR_RECOGNITION = "operator_recognition"
MOOD_RECOGNITION = "mood_recognition"
KINDS: tuple[str, ...] = (OPERATOR_RECOGNITION, MOOD_RECOGNITION)
#: The two settings of operator recognition (also its answer labels).
OPERATOR_CONDITIONS: tuple[str, ...] = ("operator", "model")
#: Protocols shipped with the package, usable by name.
BUILTIN_DIR = Path(__file__).parent / "protocols"


@dataclass(frozen=True)
class Block:
    """One stage of a session: every condition shown ``repeats`` times in a counterbalanced order."""

    id: str
    kind: str
    conditions: tuple[str, ...]
    labels: tuple[str, ...]
    repeats: int
    trial_seconds: float
    mood: str | None = None
    equivalence_margin: float = 0.15

    @property
    def trials(self) -> int:
        return len(self.conditions) * self.repeats


@dataclass(frozen=True)
class Question:
    """A Likert statement rated 1 (strongly disagree) .. ``scale`` (strongly agree)."""

    id: str
    text: str
    scale: int = 5

    @property
    def neutral(self) -> float:
        return (self.scale + 1) / 2


@dataclass(frozen=True)
class Protocol:
    name: str
    blocks: tuple[Block, ...]
    questions: tuple[Question, ...]
    participants: int
    sha256: str
    text: str

    def block(self, block_id: str) -> Block:
        for b in self.blocks:
            if b.id == block_id:
                return b
        raise KeyError(block_id)

    def question(self, item: str) -> Question:
        for q in self.questions:
            if q.id == item:
                return q
        raise KeyError(item)


def resolve(study: str | Path) -> Path:
    """A protocol path, or the name of a shipped protocol (``paper``)."""
    p = Path(study)
    if p.exists():
        return p
    builtin = BUILTIN_DIR / f"{study}.toml"
    if builtin.exists():
        return builtin
    names = ", ".join(sorted(x.stem for x in BUILTIN_DIR.glob("*.toml")))
    raise StudyError(study, f"no such protocol file (shipped protocols: {names})")


def load_protocol(study: str | Path) -> Protocol:
    path = resolve(study)
    try:
        data = path.read_bytes()
    except OSError as e:
        raise StudyError(path, f"cannot read protocol: {e}") from None
    text = decode_utf8(path, data)
    return parse_protocol(text, path)


def parse_protocol(text: str, path: str | Path = "<protocol>") -> Protocol:
    try:
        raw = tomllib.loads(text)
    except tomllib.TOMLDecodeError as e:
        raise StudyError(path, f"invalid TOML: {e}") from None
    r = _Reader(path)
    r.keys(raw, "", {"study", "block", "question"})
    study = r.table(raw, "study")
    r.keys(study, "study", {"name", "participants"})
    name = r.get(study, "study", "name", str)
    participants = r.get(study, "study", "participants", int, 20)
    if participants < 1:
        raise StudyError(path, "must be at least 1", field="study.participants")
    blocks_raw = raw.get("block", [])
    if not isinstance(blocks_raw, list) or not blocks_raw:
        raise StudyError(path, "a protocol needs at least one [[block]]", field="block")
    blocks = tuple(_block(r, b, f"block[{i + 1}]") for i, b in enumerate(blocks_raw))
    _unique(path, [b.id for b in blocks], "block", "id")
    questions = tuple(_question(r, q, f"question[{i + 1}]") for i, q in enumerate(raw.get("question", [])))
    _unique(path, [q.id for q in questions], "question", "id")
    return Protocol(name, blocks, questions, participants, hashlib.sha256(text.encode()).hexdigest(), text)


def _block(r: _Reader, b: Any, where: str) -> Block:
    if not isinstance(b, dict):
        raise StudyError(r.path, "must be a table", field=where)
    r.keys(b, where, {"id", "kind", "mood", "conditions", "labels", "repeats", "trial_seconds",
                      "equivalence_margin"})
    bid = r.get(b, where, "id", str)
    kind = r.get(b, where, "kind", str)
    if kind not in KINDS:
        raise StudyError(r.path, f"unknown kind {kind!r}; known: {', '.join(KINDS)}", field=f"{where}.kind")
    conditions = tuple(r.get(b, where, "conditions", list))
    labels = tuple(r.get(b, where, "labels", list, list(conditions)))
    for key, vals in (("conditions", conditions), ("labels", labels)):
        if len(vals) < 2 or not all(isinstance(v, str) and v for v in vals) or len(set(vals)) != len(vals):
            raise StudyError(r.path, "must be at least two distinct non-empty strings", field=f"{where}.{key}")
    if kind == OPERATOR_RECOGNITION:
        if set(conditions) != set(OPERATOR_CONDITIONS) or set(labels) != set(OPERATOR_CONDITIONS):
            raise StudyError(r.path, f"operator recognition shows and asks {list(OPERATOR_CONDITIONS)}",
                             field=f"{where}.conditions")
    else:
        for c in conditions:
            if c not in MOODS:
                raise StudyError(r.path, f"unknown mood {c!r}; known: {', '.join(MOODS)}",
                                 field=f"{where}.conditions")
    missing = [c for c in conditions if c not in labels]
    if missing:
        raise StudyError(r.path, f"conditions {missing} are not among the answer labels", field=f"{where}.labels")
    mood = r.get(b, where, "mood", str, "default" if kind == OPERATOR_RECOGNITION else None)
    if mood is not None and mood not in MOODS:
        raise StudyError(r.path, f"unknown mood {mood!r}; known: {', '.join(MOODS)}", field=f"{where}.mood")
    repeats = r.get(b, where, "repeats", int, 1)
    seconds = float(r.get(b, where, "trial_seconds", (int, float)))
    margin = float(r.get(b, where, "equivalence_margin", (int, float), 0.15))
    if repeats < 1:
        raise StudyError(r.path, "must be at least 1", field=f"{where}.repeats")
    if not seconds > 0:
        raise StudyError(r.path, "must be positive", field=f"{where}.trial_seconds")
    if not 0 < margin < 0.5:
        raise StudyError(r.path, "must lie in (0, 0.5)", field=f"{where}.equivalence_margin")
    return Block(bid, kind, conditions, labels, repeats, seconds, mood, margin)


def _question(r: _Reader, q: Any, where: str) -> Question:
    if not isinstance(q, dict):
        raise StudyError(r.path, "must be a table", field=where)
    r.keys(q, where, {"id", "text", "scale"})
    scale = r.get(q, where, "scale", int, 5)
    if scale < 2:
        raise StudyError(r.path, "must be at least 2", field=f"{where}.scale")
    return Question(r.get(q, where, "id", str), r.get(q, where, "text", str), scale)


def _unique(path: str | Path, ids: list[str], what: str, key: str) -> None:
    seen = set()
    for i, x in enumerate(ids):
        if x in seen:
            raise StudyError(path, f"duplicated {what} id {x!r}", field=f"{what}[{i + 1}].{key}")
        seen.add(x)


class _Reader:
    """Typed access to TOML tables with errors naming the key path."""

    _MISSING = object()

    def __init__(self, path: str | Path) -> None:
        self.path = path

    def keys(self, table: dict, where: str, allowed: set[str]) -> None:
        for k in table:
            if k not in allowed:
                name = f"{where}.{k}" if where else k
                raise StudyError(self.path, f"unknown key; allowed: {', '.join(sorted(allowed))}", field=name)

    def table(self, raw: dict, key: str) -> dict:
        t = raw.get(key)
        if not isinstance(t, dict):
            raise StudyError(self.path, "missing table", field=key)
        return t

    def get(self, table: dict, where: str, key: str, typ: Any, default: Any = _MISSING) -> Any:
        if key not in table:
            if default is self._MISSING:
                raise StudyError(self.path, "missing", field=f"{where}.{key}")
            return default
        v = table[key]
        if isinstance(v, bool) or not isinstance(v, typ):
            names = typ.__name__ if isinstance(typ, type) else "/".join(t.__name__ for t in typ)
            raise StudyError(self.path, f"expected {names}, got {v!r}", field=f"{where}.{key}")
        return v
