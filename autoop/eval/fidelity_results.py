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
    (``autoop fidelity --checkpoint A --checkpoint B``, a recipe's seeds run together) gives each its
    own piece, with the operator and stand-still rows, its own rows and its own observers (the observers of
    a multi-checkpoint result are fitted per checkpoint, against the same operator windows)."""
    folder = Path(folder)
    doc, rows = _read(folder)
    if len(doc["checkpoints"]) == 1:
        return [(doc, rows)]
    pieces = []
    for ck in doc["checkpoints"]:
        piece = {**doc, "checkpoints": [ck], "embodiment": {}}
        for emb, e in (doc.get("embodiment") or {}).items():
            o = e.get("observers") or {}
            mine: dict[str, Any] = {}
            for key, value in (("mood_recognition", "model"), ("discriminator", "accuracy")):
                obs = o.get(key)
                if not obs:
                    continue
                own = [p for p in obs.get("per_checkpoint", []) if p.get("checkpoint") == ck]
                if not own:
                    raise FidelityResultError(f"{folder}: its {key} on {emb} has no entry for checkpoint {ck}")
                mine[key] = {**{k: v for k, v in obs.items() if k != "per_checkpoint"}, "per_checkpoint": own,
                             value: own[0][value]}
                if key == "discriminator":
                    mine[key]["motion_accuracy"] = own[0].get("motion_accuracy")
                else:
                    mine[key]["gap"] = own[0].get("gap")
            piece["embodiment"][emb] = {"observers": mine} if mine else {}
        pieces.append((piece, [r for r in rows if r["policy"] in REFERENCE or r["policy"] == ck]))
    return pieces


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
    """The study tools' observers of a one-checkpoint result on ``emb``: mood recognition of the model's and
    the operator's rollouts, and the operator-vs-model discriminator's accuracy on all features and on the
    motion alone (None where not run, or for a result written before the motion-only test)."""
    o = doc.get("embodiment", {}).get(emb, {}).get("observers") or {}
    mr, dc = o.get("mood_recognition", {}), o.get("discriminator", {})
    return {"mood_recognition": mr.get("model"), "operator_mood_recognition": mr.get("operator"),
            "discriminator": dc.get("accuracy"), "motion_discriminator": dc.get("motion_accuracy")}
