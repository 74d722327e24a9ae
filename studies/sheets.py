"""A study directory and its CSV sheets (formats in docs/studies.md).

``protocol.toml`` (the protocol, copied), ``schedule.json`` (the protocol's hash and values, seed, order
counts; a study whose ``protocol.toml`` no longer matches them is refused), ``participants.csv``,
``schedule.csv``, ``responses.csv`` and ``questionnaire.csv``. The schedule is written once; response
sheets only ever grow: rows are validated first (unknown label, participant not in the schedule, trial not
scheduled, duplicated trial), then appended with one write and an fsync, so an interrupted session loses at
most the answer being typed and recorded answers are never rewritten.
"""

from __future__ import annotations

import csv
import io
import json
import os
import tomllib
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, replace
from datetime import UTC, datetime
from pathlib import Path
from typing import Any

from studies.atomic import write_json, write_text
from studies.errors import StudyError, decode_utf8
from studies.protocol import Protocol, parse_protocol
from studies.schedule import Schedule, Trial

PROTOCOL = "protocol.toml"
SCHEDULE_META = "schedule.json"
PARTICIPANTS = "participants.csv"
SCHEDULE = "schedule.csv"
RESPONSES = "responses.csv"
QUESTIONNAIRE = "questionnaire.csv"

PARTICIPANT_COLUMNS: tuple[str, ...] = ("participant", "notes")
SCHEDULE_COLUMNS: tuple[str, ...] = ("participant", "block", "trial", "condition", "seconds", "order")
RESPONSE_COLUMNS: tuple[str, ...] = ("participant", "block", "trial", "condition", "response", "recorded_at",
                                     "source")
QUESTIONNAIRE_COLUMNS: tuple[str, ...] = ("participant", "item", "score", "recorded_at", "source")


@dataclass(frozen=True)
class Response:
    """A forced-choice answer to one scheduled trial."""

    participant: str
    block: str
    trial: int
    condition: str
    response: str
    recorded_at: str = ""
    source: str = ""


@dataclass(frozen=True)
class Answer:
    """One questionnaire rating."""

    participant: str
    item: str
    score: int
    recorded_at: str = ""
    source: str = ""


@dataclass(frozen=True)
class Study:
    root: Path
    protocol: Protocol
    schedule: Schedule
    responses: tuple[Response, ...]
    answers: tuple[Answer, ...]
    meta: dict

    def pending(self, participant: str) -> list[Trial]:
        """Scheduled trials of ``participant`` without a response, in session order."""
        done = {(r.block, r.trial) for r in self.responses if r.participant == participant}
        return [t for t in self.schedule.of(participant) if (t.block, t.trial) not in done]

    def pending_questions(self, participant: str) -> list[str]:
        done = {a.item for a in self.answers if a.participant == participant}
        return [q.id for q in self.protocol.questions if q.id not in done]


def now() -> str:
    return datetime.now(UTC).isoformat(timespec="seconds")


# --- writing -----------------------------------------------------------------------------------------------

def _csv_text(columns: Sequence[str], rows: Iterable[Sequence[object]], header: bool = True) -> str:
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    if header:
        w.writerow(columns)
    for r in rows:
        w.writerow(r)
    return buf.getvalue()


def write_study(root: str | Path, protocol: Protocol, schedule: Schedule, extra: dict | None = None) -> Path:
    """Create a study directory with its protocol and schedule; refuses to touch an existing one."""
    root = Path(root)
    for name in (PROTOCOL, SCHEDULE_META, PARTICIPANTS, SCHEDULE, RESPONSES, QUESTIONNAIRE):
        if (root / name).exists():
            raise StudyError(root / name, "already exists; a schedule is written once (use a new --out)")
    root.mkdir(parents=True, exist_ok=True)
    write_text(root / PROTOCOL, protocol.text)
    write_text(root / PARTICIPANTS, _csv_text(PARTICIPANT_COLUMNS, ([p, ""] for p in schedule.participants)))
    write_text(root / SCHEDULE, _csv_text(SCHEDULE_COLUMNS, (
        [t.participant, t.block, t.trial, t.condition, f"{t.seconds:g}", t.order] for t in schedule.trials)))
    meta = {"protocol": protocol.name, "protocol_sha256": protocol.sha256,
            "protocol_values": tomllib.loads(protocol.text), "seed": schedule.seed,
            "participants": len(schedule.participants),
            "order_counts": {k: list(v) for k, v in schedule.order_counts.items()},
            "balanced": {k: schedule.balanced(k) for k in schedule.order_counts}, "created_at": now(),
            **(extra or {})}
    write_json(root / SCHEDULE_META, meta)
    return root


def append_rows(path: Path, columns: Sequence[str], rows: Sequence[Sequence[object]]) -> None:
    """Append ``rows`` to a CSV sheet with one write and an fsync (the header is written atomically first)."""
    if not rows:
        return
    if not path.exists():
        write_text(path, _csv_text(columns, rows))
        return
    data = path.read_bytes()
    first = data.split(b"\n", 1)[0].decode("utf-8", "replace").strip("\r")
    if first != ",".join(columns):
        raise StudyError(path, f"header is {first!r}, expected {','.join(columns)!r}; not appending", line=1)
    prefix = "" if data.endswith(b"\n") else "\n"  # a row cut off by a crash stays its own (reported) line
    with open(path, "a", encoding="utf-8", newline="") as f:
        f.write(prefix + _csv_text(columns, rows, header=False))
        f.flush()
        os.fsync(f.fileno())


# --- reading -----------------------------------------------------------------------------------------------

def read_csv(path: Path, required: Sequence[str], optional: Sequence[str] = ()) -> list[tuple[int, dict]]:
    """``(line, row)`` pairs of a CSV sheet whose header holds ``required`` (and maybe ``optional``)."""
    try:
        data = path.read_bytes()
    except OSError as e:
        raise StudyError(path, f"cannot read: {e}") from None
    text = decode_utf8(path, data)
    reader = csv.reader(io.StringIO(text, newline=""))
    try:
        header = next(reader)
    except StopIteration:
        raise StudyError(path, "empty file: no header", line=1) from None
    except csv.Error as e:
        raise StudyError(path, f"corrupt CSV: {e}", line=1) from None
    header = [h.strip() for h in header]
    missing = [c for c in required if c not in header]
    if missing:
        raise StudyError(path, f"header lacks column(s) {', '.join(missing)}; has {', '.join(header)}", line=1)
    unknown = [c for c in header if c not in required and c not in optional]
    if unknown:
        raise StudyError(path, f"unknown column(s) {', '.join(unknown)}", line=1)
    out = []
    try:
        for row in reader:
            line = reader.line_num
            if not row or all(not c.strip() for c in row):
                continue
            if len(row) != len(header):
                raise StudyError(path, f"expected {len(header)} fields, got {len(row)} (truncated or corrupt row)",
                                 line=line)
            out.append((line, {h: c.strip() for h, c in zip(header, row)}))
    except csv.Error as e:
        raise StudyError(path, f"corrupt CSV: {e}", line=reader.line_num) from None
    return out


def _int(path: Path, line: int, field: str, value: str) -> int:
    try:
        return int(value)
    except ValueError:
        raise StudyError(path, f"expected an integer, got {value!r}", line=line, field=field) from None


def load_study(root: str | Path) -> Study:
    """Read and cross-check every sheet of a study directory."""
    root = Path(root)
    if not (root / SCHEDULE).exists():
        raise StudyError(root, f"not a study directory: no {SCHEDULE} (run `autoop study schedule` first)")
    try:
        data = (root / PROTOCOL).read_bytes()
    except OSError as e:
        raise StudyError(root / PROTOCOL, f"cannot read the protocol: {e}") from None
    text = decode_utf8(root / PROTOCOL, data)
    protocol = parse_protocol(text, root / PROTOCOL)
    try:
        meta = json.loads((root / SCHEDULE_META).read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as e:
        raise StudyError(root / SCHEDULE_META, f"corrupt or unreadable: {e}") from None
    if not isinstance(meta, dict):
        raise StudyError(root / SCHEDULE_META, "corrupt: expected a JSON object")
    check_protocol(root, protocol, meta)
    people = []
    for line, row in read_csv(root / PARTICIPANTS, ["participant"], ["notes"]):
        if row["participant"] in people:
            raise StudyError(root / PARTICIPANTS, f"duplicated participant {row['participant']!r}", line=line,
                             field="participant")
        people.append(row["participant"])
    blocks = {b.id: b for b in protocol.blocks}
    trials, seen = [], set()
    path = root / SCHEDULE
    for line, row in read_csv(path, SCHEDULE_COLUMNS):
        if row["participant"] not in people:
            raise StudyError(path, f"participant {row['participant']!r} is not in {PARTICIPANTS}", line=line,
                             field="participant")
        b = blocks.get(row["block"])
        if b is None:
            raise StudyError(path, f"unknown block {row['block']!r}; protocol has {', '.join(blocks)}", line=line,
                             field="block")
        if row["condition"] not in b.conditions:
            raise StudyError(path, f"unknown condition {row['condition']!r} of block {b.id!r}", line=line,
                             field="condition")
        t = Trial(row["participant"], b.id, _int(path, line, "trial", row["trial"]), row["condition"],
                  float(row["seconds"]), _int(path, line, "order", row["order"]))
        if (t.participant, t.block, t.trial) in seen:
            raise StudyError(path, f"duplicated trial {t.trial} of {t.participant} in block {t.block}", line=line)
        seen.add((t.participant, t.block, t.trial))
        trials.append(t)
    schedule = Schedule(protocol.name, int(meta.get("seed", 0)), tuple(people), tuple(trials),
                        {k: tuple(v) for k, v in meta.get("order_counts", {}).items()})
    study = Study(root, protocol, schedule, (), (), meta)
    responses: tuple[Response, ...] = ()
    answers: tuple[Answer, ...] = ()
    if (root / RESPONSES).exists():
        responses = tuple(validate_responses(study, root / RESPONSES, existing=()))
    study = Study(root, protocol, schedule, responses, (), meta)
    if (root / QUESTIONNAIRE).exists():
        answers = tuple(validate_answers(study, root / QUESTIONNAIRE, existing=()))
    return Study(root, protocol, schedule, responses, answers, meta)


def _flatten(value: Any, prefix: str = "") -> dict[str, Any]:
    """Key paths of a protocol's TOML values, as its errors name them (``block[2].equivalence_margin``)."""
    if isinstance(value, dict):
        out: dict[str, Any] = {}
        for k, v in value.items():
            out.update(_flatten(v, f"{prefix}.{k}" if prefix else str(k)))
        return out
    if isinstance(value, list) and value and all(isinstance(x, dict) for x in value):
        out = {}
        for i, v in enumerate(value):
            out.update(_flatten(v, f"{prefix}[{i + 1}]"))
        return out
    return {prefix: value}


def protocol_changes(recorded: dict, current: dict, limit: int = 8) -> list[str]:
    """What differs between two protocols' TOML values, one phrase per key path (at most ``limit``, then how
    many more)."""
    a, b = _flatten(recorded), _flatten(current)
    out = []
    for key in sorted(a.keys() | b.keys()):
        if key not in b:
            out.append(f"{key} removed (was {json.dumps(a[key])})")
        elif key not in a:
            out.append(f"{key} added (= {json.dumps(b[key])})")
        elif a[key] != b[key] or type(a[key]) is not type(b[key]):
            out.append(f"{key} {json.dumps(a[key])} -> {json.dumps(b[key])}")
    if len(out) > limit:
        out = [*out[:limit], f"and {len(out) - limit} more"]
    return out


def check_protocol(root: Path, protocol: Protocol, meta: dict) -> None:
    """Refuse a study whose ``protocol.toml`` is not the one its schedule was written with: the schedule's
    ``protocol_sha256`` must match the file. The refusal names the changed keys and values when the schedule
    records the protocol's values (``protocol_values``, in every schedule written since issue 20); an older
    schedule records only the hash, and the refusal says so."""
    recorded = meta.get("protocol_sha256")
    if recorded is None or recorded == protocol.sha256:
        return
    head = (f"changed since the schedule was written ({SCHEDULE_META} records protocol_sha256 {recorded[:12]}..., "
            f"the file's is {protocol.sha256[:12]}...)")
    values = meta.get("protocol_values")
    if isinstance(values, dict):
        changes = protocol_changes(values, tomllib.loads(protocol.text))
        what = ": " + "; ".join(changes) if changes else ": only comments or layout differ, no value"
        original = f"the protocol the schedule was written with (its values are {SCHEDULE_META}'s protocol_values)"
    else:
        what = (f": {SCHEDULE_META} records only the hash (it predates protocol_values), so which key changed "
                "cannot be named")
        original = "the protocol the schedule was written with"
    raise StudyError(root / PROTOCOL, f"{head}{what}. Analysing it would silently change the result: restore "
                                      f"{original}, or schedule a new study with the new protocol")


def validate_responses(study: Study, path: Path, existing: Iterable[Response] | None = None) -> list[Response]:
    """Rows of a response sheet checked against the schedule and against ``existing`` (default: the
    study's recorded responses) and each other."""
    existing = study.responses if existing is None else existing
    index = {(t.participant, t.block, t.trial): t for t in study.schedule.trials}
    seen = {(r.participant, r.block, r.trial) for r in existing}
    out = []
    for line, row in read_csv(path, ("participant", "block", "trial", "response"),
                              ("condition", "recorded_at", "source")):
        pid, bid = row["participant"], row["block"]
        if pid not in study.schedule.participants:
            raise StudyError(path, f"participant {pid!r} is not in the schedule", line=line, field="participant")
        try:
            block = study.protocol.block(bid)
        except KeyError:
            raise StudyError(path, f"unknown block {bid!r}; protocol has "
                             f"{', '.join(b.id for b in study.protocol.blocks)}", line=line, field="block") from None
        trial = _int(path, line, "trial", row["trial"])
        t = index.get((pid, bid, trial))
        if t is None:
            raise StudyError(path, f"{pid} has no trial {trial} in block {bid!r} "
                             f"(scheduled: 1..{block.trials})", line=line, field="trial")
        if row.get("condition") and row["condition"] != t.condition:
            raise StudyError(path, f"condition {row['condition']!r} does not match the schedule's "
                             f"{t.condition!r}", line=line, field="condition")
        if row["response"] not in block.labels:
            raise StudyError(path, f"unknown label {row['response']!r}; block {bid!r} asks "
                             f"{', '.join(block.labels)}", line=line, field="response")
        if (pid, bid, trial) in seen:
            raise StudyError(path, f"duplicated trial: {pid} already answered trial {trial} of block {bid!r}",
                             line=line, field="trial")
        seen.add((pid, bid, trial))
        out.append(Response(pid, bid, trial, t.condition, row["response"], row.get("recorded_at", ""),
                            row.get("source", "")))
    return out


def validate_answers(study: Study, path: Path, existing: Iterable[Answer] | None = None) -> list[Answer]:
    existing = study.answers if existing is None else existing
    seen = {(a.participant, a.item) for a in existing}
    out = []
    for line, row in read_csv(path, ("participant", "item", "score"), ("recorded_at", "source")):
        pid = row["participant"]
        if pid not in study.schedule.participants:
            raise StudyError(path, f"participant {pid!r} is not in the schedule", line=line, field="participant")
        try:
            q = study.protocol.question(row["item"])
        except KeyError:
            raise StudyError(path, f"unknown item {row['item']!r}; protocol has "
                             f"{', '.join(q.id for q in study.protocol.questions)}", line=line, field="item") from None
        score = _int(path, line, "score", row["score"])
        if not 1 <= score <= q.scale:
            raise StudyError(path, f"score {score} outside 1..{q.scale}", line=line, field="score")
        if (pid, q.id) in seen:
            raise StudyError(path, f"duplicated answer: {pid} already rated {q.id!r}", line=line, field="item")
        seen.add((pid, q.id))
        out.append(Answer(pid, q.id, score, row.get("recorded_at", ""), row.get("source", "")))
    return out


def append_responses(root: Path, responses: Sequence[Response]) -> None:
    append_rows(root / RESPONSES, RESPONSE_COLUMNS, [
        [r.participant, r.block, r.trial, r.condition, r.response, r.recorded_at, r.source] for r in responses])


def append_answers(root: Path, answers: Sequence[Answer]) -> None:
    append_rows(root / QUESTIONNAIRE, QUESTIONNAIRE_COLUMNS, [
        [a.participant, a.item, a.score, a.recorded_at, a.source] for a in answers])


def import_sheet(root: str | Path, sheet: str | Path, kind: str) -> int:
    """Validate a sheet filled elsewhere (``kind``: responses or questionnaire) and append all its rows, or
    none of them. Returns the number appended."""
    study = load_study(root)
    sheet = Path(sheet)
    stamp, source = now(), f"import:{sheet.name}"
    if kind == "responses":
        rows: list = [replace(r, recorded_at=r.recorded_at or stamp, source=r.source or source)
                      for r in validate_responses(study, sheet)]
        append_responses(study.root, rows)
    elif kind == "questionnaire":
        rows = [replace(a, recorded_at=a.recorded_at or stamp, source=a.source or source)
                for a in validate_answers(study, sheet)]
        append_answers(study.root, rows)
    else:
        raise StudyError(sheet, f"unknown sheet kind {kind!r}; known: responses, questionnaire")
    return len(rows)
