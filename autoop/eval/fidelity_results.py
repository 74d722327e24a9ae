"""Fidelity results read back from disk and put on one operator reference.

An ``autoop fidelity`` result folder holds ``fidelity.json`` (the summary) and ``rollouts.jsonl`` (one row a
rollout). Comparisons over training seeds and variants read one result per checkpoint and need every result
to have run on the same set, the same evaluation seeds and the same cached operator rollouts: then the
operator and stand-still rows are one reference that every checkpoint is paired against.
"""

from __future__ import annotations

import json
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from autoop.errors import AutoOpError
from autoop.eval.evaluate import SCRIPTED
from autoop.eval.fidelity import STAND_STILL

REFERENCE = (SCRIPTED, STAND_STILL)


class FidelityResultError(AutoOpError):
    """A fidelity result that cannot be read, or results that cannot be compared."""


def _read(folder: Path) -> tuple[dict[str, Any], list[dict[str, Any]]]:
    try:
        doc = json.loads((folder / "fidelity.json").read_text())
        rows = [json.loads(line) for line in (folder / "rollouts.jsonl").read_text().splitlines()]
    except (OSError, ValueError) as e:
        raise FidelityResultError(f"{folder}: not a readable fidelity result ({e})") from None
    if not doc.get("checkpoints"):
        raise FidelityResultError(f"{folder}: a fidelity result without checkpoints")
    return doc, [r for r in rows if r.get("part") == "training"]


def load_result(folder: str | Path) -> tuple[dict[str, Any], list[dict[str, Any]]]:
    """A one-checkpoint result's ``fidelity.json`` and its rows of the set's training part."""
    folder = Path(folder)
    doc, rows = _read(folder)
    if len(doc["checkpoints"]) != 1:
        raise FidelityResultError(f"{folder}: holds {len(doc['checkpoints'])} checkpoints; give one result "
                                  "per training seed (autoop fidelity --checkpoint RUN, one run each), or read "
                                  "it with load_results")
    return doc, rows


def load_results(folder: str | Path) -> list[tuple[dict[str, Any], list[dict[str, Any]]]]:
    """A result as one-checkpoint pieces, in its checkpoints' order: a result of several checkpoints
    (``autoop fidelity --checkpoint A --checkpoint B``, a recipe's seeds run together) gives each its own
    piece, naming that checkpoint alone, with the operator and stand-still rows and its own rows (its
    observers, fitted per checkpoint, are read by :func:`observer_scores`)."""
    doc, rows = _read(Path(folder))
    if len(doc["checkpoints"]) == 1:
        return [(doc, rows)]
    return [({**doc, "checkpoints": [ck]}, [r for r in rows if r["policy"] in REFERENCE or r["policy"] == ck])
            for ck in doc["checkpoints"]]


def merge_results(results: Sequence[tuple[dict[str, Any], list[dict[str, Any]]]], emb: str
                  ) -> tuple[list[dict[str, Any]], list[str]]:
    """The rows of every result on ``emb``: each checkpoint's own, and the operator and stand-still rows once
    (refused unless they are equal across the results); and the checkpoints in the results' order. A
    checkpoint given again with other runtime settings (``--blend-frames 3``...) is a checkpoint of its own,
    named with the settings that differ from its first result's: ``RUN (blend_frames=3)``."""
    if not results:
        raise FidelityResultError("no fidelity result given")
    first_doc, first_rows = results[0]

    def reference(rows: list[dict]) -> dict[tuple, float]:
        return {(r["policy"], r["mood"], r["episode"], r["seed"]): r["fae_deg"] for r in rows
                if r["embodiment"] == emb and r["policy"] in REFERENCE}

    ref = reference(first_rows)
    if not ref:
        raise FidelityResultError(f"the results have no operator rollouts on embodiment {emb!r} "
                                  f"(they ran on {sorted(first_doc.get('embodiment', {}))})")
    rows = [r for r in first_rows if r["embodiment"] == emb and r["policy"] in REFERENCE]
    checkpoints: list[str] = []
    runtimes: dict[str, dict[str, Any]] = {}  # each checkpoint's runtime settings, as its first result ran it
    for doc, rs in results:
        if doc["set"]["set_hash"] != first_doc["set"]["set_hash"]:
            raise FidelityResultError(f"results of different sets: {doc['set']['set_hash']} against "
                                      f"{first_doc['set']['set_hash']}")
        if doc.get("operators") != first_doc.get("operators") or doc["seeds"] != first_doc["seeds"]:
            raise FidelityResultError("results against different operators or evaluation seeds: "
                                      f"{doc.get('operators')}/{doc['seeds']} against "
                                      f"{first_doc.get('operators')}/{first_doc['seeds']}")
        other = reference(rs)
        if other.keys() != ref.keys() or any(abs(other[k] - ref[k]) > 1e-9 for k in ref):
            raise FidelityResultError(f"{doc['checkpoints'][0]}: its operator rollouts are not the others' "
                                      "(another code version's cache?); rerun the results against one cache")
        ck = doc["checkpoints"][0]
        name = ck
        if ck in runtimes:  # the same checkpoint again: a row of its own only if read another way
            mine, theirs = doc.get("runtime") or {}, runtimes[ck]  # a key missing in an older result: None
            changed = {k: mine.get(k) for k in {*mine, *theirs} if mine.get(k) != theirs.get(k)}
            if not changed:
                raise FidelityResultError(f"checkpoint {ck} is given twice (with the same runtime settings)")
            name = f"{ck} ({', '.join(f'{k}={v}' for k, v in sorted(changed.items()))})"
            if name in checkpoints:
                raise FidelityResultError(f"checkpoint {name} is given twice")
        else:
            runtimes[ck] = doc.get("runtime") or {}
        checkpoints.append(name)
        rows += [{**r, "policy": name} for r in rs if r["embodiment"] == emb and r["policy"] == ck]
    return rows, checkpoints


def observer_scores(doc: dict[str, Any], emb: str) -> dict[str, float | None]:
    """The study tools' observers of a one-checkpoint result (or piece, :func:`load_results`) on ``emb``: mood
    recognition of the model's and the operator's rollouts, and the operator-vs-model discriminator's
    accuracy on all features, on the motion alone and on the motion with the executed posture (None where not
    run, or for a result written before that test). Each observer is read from its entry for the result's checkpoint, where it has one
    (a result of several checkpoints fits them per checkpoint)."""
    o = doc.get("embodiment", {}).get(emb, {}).get("observers") or {}
    ck = doc["checkpoints"][0]

    def own(key: str) -> dict[str, Any]:
        obs = o.get(key) or {}
        mine = [p for p in obs.get("per_checkpoint", []) if p.get("checkpoint") == ck]
        return mine[0] if mine else obs

    mr, dc = own("mood_recognition"), own("discriminator")
    return {"mood_recognition": mr.get("model"),
            "operator_mood_recognition": (o.get("mood_recognition") or {}).get("operator"),
            "discriminator": dc.get("accuracy"), "motion_discriminator": dc.get("motion_accuracy"),
            "body_discriminator": dc.get("body_accuracy")}
