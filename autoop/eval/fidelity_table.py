"""The paper's Table II on the fidelity benchmark: variants over training seeds, and its orderings decided.

Input: for each variant (a name of :data:`autoop.eval.experiments.TABLE_ROWS`) the ``autoop fidelity``
results of its training seeds, one checkpoint each or several run together (a result of several variants'
checkpoints gives each variant those trained as it), all against one cached operator reference
(:func:`autoop.eval.fidelity_results.merge_results`). On one mood of the set's training part (the paper's
table is the default mood, where the robot follows the person and a lower FAE is better) or all moods:

- per variant and metric: each training seed's mean over the episodes, the mean over seeds, their SD, a 95 %
  t-interval over seeds and the worst seed (farthest from the operator), and the model - operator difference
  with a 95 % bootstrap interval over episodes (each episode: the mean over the variant's seeds);
- the study tools' observers of each seed's result (all moods: mood recognition, the discriminator on all features and on the motion alone);
- imitation across moods: per seed, the mean over the moods of |model FAE - operator FAE|;
- each of the paper's orderings (:data:`autoop.eval.experiments.CLAIMS`), ``a - b`` paired on the episodes
  (bootstrap interval) and per training-seed pair (seed i of a against seed i of b, t-interval). A claim
  *holds* where both intervals lie on its side of zero, is *reversed* where both lie on the other side, and
  is *undecided* otherwise; with one seed a variant the episode interval decides alone.

A name ``VARIANT+TAG`` (``ours+hc``) is another recipe of that variant, a row of its own beside the paper's
rows (its checkpoints must be of the variant); the paper's orderings read the untagged names only.
Comparisons asked for by name (``compare``) give ``a - b`` the same way for FAE, MSD, the walk fraction and,
per seed pair, the mean |FAE gap| over moods; their verdict says which is lower where both intervals agree.
"""

from __future__ import annotations

import json
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np
from scipy import stats as sps

from autoop.eval.evaluate import SCRIPTED
from autoop.eval.experiments import CLAIMS, TABLE_ROWS
from autoop.eval.fidelity import STAND_STILL
from autoop.eval.fidelity_results import FidelityResultError, load_results, merge_results, observer_scores
from autoop.eval.fidelity_stats import mean_abs_gap_over_moods, per_episode
from autoop.hri.population import SCRIPTED as SCRIPTED_OPERATORS

#: Columns of the table, in order, with their digits.
COLUMNS: dict[str, int] = {"fae_deg": 1, "te_m": 2, "msd": 2, "walk_fraction": 2, "mode_switches_per_min": 1,
                           "behaviors_per_min": 1}
ALL = "all"
#: The metrics of a named comparison (``compare``), beside the mean |FAE gap| over moods.
COMPARED: tuple[str, ...] = ("fae_deg", "msd", "walk_fraction")
#: A tag of another recipe of a variant: ``VARIANT+TAG``.
TAG_CHARS = frozenset("abcdefghijklmnopqrstuvwxyzABCDEFGHIJKLMNOPQRSTUVWXYZ0123456789_-")


def split_name(name: str) -> tuple[str, str | None]:
    """``VARIANT+TAG`` -> ``(VARIANT, TAG)``; a plain variant name -> ``(name, None)``. ValueError for an empty
    or odd tag (letters, digits, ``_`` and ``-``)."""
    base, plus, tag = name.partition("+")
    if not plus:
        return name, None
    if not tag or not set(tag) <= TAG_CHARS:
        raise ValueError(f"{name!r}: a recipe tag after '+' is letters, digits, '_' or '-' (e.g. ours+hc)")
    return base, tag


def seed_t_interval(values: Sequence[float]) -> tuple[float, float]:
    """95 % t-interval of the mean over training seeds (nan for fewer than two)."""
    x = np.asarray(values, dtype=float)
    if x.size < 2:
        return (float("nan"), float("nan"))
    half = sps.t.ppf(0.975, x.size - 1) * x.std(ddof=1) / np.sqrt(x.size)
    return (float(x.mean() - half), float(x.mean() + half))


def t_interval_text(interval: Sequence[float], digits: int) -> str:
    """`` t[lo, hi]`` of :func:`seed_t_interval`, or ``""`` where it is not defined (fewer than two seeds)."""
    lo, hi = interval
    return f" t[{lo:+.{digits}f}, {hi:+.{digits}f}]" if np.isfinite([lo, hi]).all() else ""


def lower_verdict(episode_ci: Sequence[float] | None, seed_interval: Sequence[float]) -> str:
    """``a lower``, ``a higher`` or ``undecided`` for ``a - b`` from its intervals (as :func:`verdict`)."""
    v = verdict("<", episode_ci, seed_interval)
    return {"holds": "a lower", "reversed": "a higher"}.get(v, v)


def verdict(direction: str, episode_ci: Sequence[float] | None, seed_interval: Sequence[float]) -> str:
    """``holds``, ``reversed`` or ``undecided`` for a claim ``a - b < 0`` (direction ``"<"``) or ``> 0``; an
    interval that is None (no episode pairing) or not finite (fewer than two seed pairs) is left out, and
    with none left the claim is undecided."""
    sign = -1.0 if direction == "<" else 1.0
    intervals = ([tuple(episode_ci)] if episode_ci is not None else []) + (
        [tuple(seed_interval)] if np.all(np.isfinite(seed_interval)) else [])
    if not intervals:
        return "undecided"
    if all(min(sign * lo, sign * hi) > 0 for lo, hi in intervals):
        return "holds"
    if all(max(sign * lo, sign * hi) < 0 for lo, hi in intervals):
        return "reversed"
    return "undecided"


def _mean_over(values: Mapping[int, float], episodes: Sequence[int]) -> float:
    return float(np.mean([values[e] for e in episodes]))


def _run_variant(checkpoint: str) -> str | None:
    """The variant a checkpoint's run was trained as, or None where the run cannot be read (elsewhere)."""
    try:
        return json.loads((Path(checkpoint) / "config.json").read_text()).get("variant")
    except (OSError, ValueError):
        return None


def _pieces(name: str, folder: str | Path) -> list[tuple[dict[str, Any], list[dict[str, Any]]]]:
    """The one-checkpoint pieces of ``folder`` for variant ``name``: all of a one-checkpoint result; of a
    result of several checkpoints (variants run together), those whose run was trained as the variant (or
    cannot be read); none of them is refused, naming what the result holds."""
    pieces = load_results(folder)
    if len(pieces) == 1:
        return pieces
    base = split_name(name)[0]
    variants = [(p, p[0]["checkpoints"][0], _run_variant(p[0]["checkpoints"][0])) for p in pieces]
    mine = [p for p, _, v in variants if v in (None, base)]
    if not mine:
        held = ", ".join(f"{c} ({v})" for _, c, v in variants)
        raise FidelityResultError(f"variant {name!r}: the result {folder} holds no checkpoint of it ({held})")
    return mine


def _check_variant(name: str, checkpoint: str) -> None:
    """Refuse a result whose checkpoint's run says it is another variant (where the run can be read)."""
    variant = _run_variant(checkpoint)
    cfg = Path(checkpoint) / "config.json"
    if variant is not None and variant != name:
        raise FidelityResultError(f"a result given as variant {name!r} is of checkpoint {checkpoint}, whose run "
                                  f"was trained as {variant!r} ({cfg})")


def fidelity_table(results: Mapping[str, Sequence[str | Path]], embodiment: str = "bdx", mood: str = "default",
                   seed: int = 0, compare: Sequence[tuple[str, str]] = ()) -> dict[str, Any]:
    """Table II from ``results[variant] = [result folder of each training seed]``; see the module docstring.
    ``compare``: pairs ``(a, b)`` of names in ``results`` to give ``a - b`` for (``comparisons``)."""
    from studies.stats import mean_ci

    known = [v for v, _ in TABLE_ROWS]
    label = dict(TABLE_ROWS)
    for name, folders in results.items():
        try:
            base, tag = split_name(name)
        except ValueError as e:
            raise FidelityResultError(str(e)) from None
        if base not in known:
            raise FidelityResultError(f"unknown variant {base!r}; known: {', '.join(known)}")
        if tag is not None:
            label[name] = f"{label[base]} ({tag})"
        if not folders:
            raise FidelityResultError(f"variant {name!r}: no fidelity result given")
    for a, b in compare:
        for x in (a, b):
            if x not in results:
                raise FidelityResultError(f"comparison {a} - {b}: {x!r} is not given by a --variant: it is not "
                                          f"among the results' names ({', '.join(results)})")
        if a == b:
            raise FidelityResultError(f"comparison {a} - {b}: a name against itself")
    loaded = {name: [piece for f in folders for piece in _pieces(name, f)] for name, folders in results.items()}
    rows, cks = merge_results([x for v in loaded.values() for x in v], embodiment)
    ck_of: dict[str, list[str]] = {}
    i = 0
    for name, docs in loaded.items():
        ck_of[name] = cks[i:i + len(docs)]
        i += len(docs)
        for doc, _ in docs:  # the run as the result names it (a row's name may add runtime settings)
            _check_variant(split_name(name)[0], doc["checkpoints"][0])
    moods = list(dict.fromkeys(r["mood"] for r in rows if r["policy"] == SCRIPTED))
    if mood != ALL and mood not in moods:
        raise FidelityResultError(f"mood {mood!r} is not in the results' training part (it has {', '.join(moods)})")
    sub = [r for r in rows if mood == ALL or r["mood"] == mood]
    op = {m: per_episode(sub, SCRIPTED, m) for m in [*COLUMNS, "fell"]}
    episodes = sorted(op["fae_deg"])

    table: dict[str, Any] = {"scripted operator": {m: {"mean": _mean_over(op[m], episodes)} for m in COLUMNS},
                             "stand still": {m: {"mean": _mean_over(per_episode(sub, STAND_STILL, m), episodes)}
                                             for m in COLUMNS}}
    for name, cs in ck_of.items():
        entry: dict[str, Any] = {"variant": name, "checkpoints": cs, "results": [str(f) for f in results[name]]}
        for m in COLUMNS:
            per_ck = [per_episode(sub, c, m) for c in cs]
            missing = [c for c, v in zip(cs, per_ck, strict=True) if set(episodes) - set(v)]
            if missing:
                raise FidelityResultError(f"{missing[0]}: has no rollouts of some of the operator's episodes")
            seeds = [_mean_over(v, episodes) for v in per_ck]
            pooled = per_episode(sub, cs, m)
            d = [pooled[e] - op[m][e] for e in episodes]
            entry[m] = {"mean": float(np.mean(seeds)), "sd": float(np.std(seeds, ddof=1)) if len(seeds) > 1 else 0.0,
                        "per_seed": seeds, "seed_t_interval": list(seed_t_interval(seeds)),
                        "worst_seed": max(seeds, key=lambda v: abs(v - table["scripted operator"][m]["mean"])),
                        "minus_operator": float(np.mean(d)), "minus_operator_ci": list(mean_ci(d, seed))}
        entry["falls"] = {"rollouts": sum(1 for r in sub if r["policy"] in cs and r["fell"]),
                          "of": sum(1 for r in sub if r["policy"] in cs)}
        entry["observers"] = [observer_scores(doc, embodiment) for doc, _ in loaded[name]]
        gaps = [mean_abs_gap_over_moods(rows, c) for c in cs]
        entry["mean_abs_fae_gap_over_moods"] = {"per_seed": gaps, "mean": float(np.mean(gaps))}
        table[label[name]] = entry
    table["scripted operator"]["falls"] = {"rollouts": sum(1 for r in sub if r["policy"] == SCRIPTED and r["fell"]),
                                           "of": sum(1 for r in sub if r["policy"] == SCRIPTED)}

    def paired(a: str, b: str, metric: str) -> dict[str, Any]:
        """``a - b`` on ``metric``: over the episodes (each the mean of a name's seeds; bootstrap interval,
        not for the mean |FAE gap|, which is per seed only) and per seed pair, seed i of a against seed i of
        b (t-interval), from the table's per-seed numbers."""
        pairs = [x - y for x, y in zip(table[label[a]][metric]["per_seed"], table[label[b]][metric]["per_seed"],
                                       strict=False)]
        st = list(seed_t_interval(pairs))
        if metric == "mean_abs_fae_gap_over_moods":
            return {"diff": float(np.mean(pairs)), "diff_ci": None, "per_seed_pair": pairs, "seed_t_interval": st}
        va, vb = per_episode(sub, ck_of[a], metric), per_episode(sub, ck_of[b], metric)
        d = [va[e] - vb[e] for e in episodes]
        return {"diff": float(np.mean(d)), "diff_ci": list(mean_ci(d, seed)), "per_seed_pair": pairs,
                "seed_t_interval": st}

    checks = []
    for text, a, b, metric, direction in CLAIMS:
        c = {"claim": text, "a": label[a], "b": label[b], "metric": metric, "direction": direction}
        if a not in ck_of or b not in ck_of:
            checks.append({**c, "verdict": "not run"})
            continue
        p = paired(a, b, metric)
        checks.append({**c, **p, "verdict": verdict(direction, p["diff_ci"], p["seed_t_interval"])})

    comparisons = []
    for a, b in compare:
        for metric in (*COMPARED, "mean_abs_fae_gap_over_moods"):
            p = paired(a, b, metric)
            comparisons.append({"a": label[a], "b": label[b], "metric": metric, **p,
                                "verdict": lower_verdict(p["diff_ci"], p["seed_t_interval"])})
    return {"embodiment": embodiment, "mood": mood, "episodes": len(episodes), "moods": moods,
            "set_hash": loaded[next(iter(loaded))][0][0]["set"]["set_hash"],
            "operators": loaded[next(iter(loaded))][0][0].get("operators"), "table": table, "orderings": checks,
            "comparisons": comparisons}


def _pct(v: float | None) -> str:
    return "-" if v is None else f"{100 * v:.1f} %"


def reference_label(operators: str | None) -> str:
    """The markdown name of the reference row: the scripted operator, or a population's operators (one drawn
    per episode). The JSON keeps the key ``"scripted operator"`` either way."""
    if operators in (None, "", SCRIPTED_OPERATORS):
        return "scripted operator"
    return f"{operators} operators (one per episode)"


def markdown(doc: dict[str, Any]) -> str:
    """The table and the orderings as markdown."""
    t = doc["table"]
    where = "all moods" if doc["mood"] == ALL else f"mood {doc['mood']}"
    lines = [(f"{doc['embodiment']}, {where}, {doc['episodes']} episodes of the fidelity set's training part "
             f"(set {doc['set_hash']}, operators {doc['operators'] or SCRIPTED_OPERATORS}). Each cell: the mean over training "
             "seeds +- their SD (seeds); a single row: one seed. Observers over all moods: mean (worst seed)."), "",
             ("| Variant | seeds | FAE [deg] | TE [m] | MSD | walk fraction | switches / min | behaviors / min | "
             "mean over moods of abs(FAE - operator's) | mood recognition | discriminator | "
             "discriminator, motion alone | discriminator, motion and executed posture | falls |"),
             "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|"]
    for name, e in t.items():
        if name in ("scripted operator", "stand still"):
            continue
        cells = []
        for m, dg in COLUMNS.items():
            c = e[m]
            cells.append(f"{c['mean']:.{dg}f} +- {c['sd']:.{dg}f}" if len(c["per_seed"]) > 1 else f"{c['mean']:.{dg}f}")
        obs = e["observers"]
        mr = [o["mood_recognition"] for o in obs if o["mood_recognition"] is not None]
        dc = [o["discriminator"] for o in obs if o["discriminator"] is not None]
        mo = [o["motion_discriminator"] for o in obs if o.get("motion_discriminator") is not None]
        bo = [o["body_discriminator"] for o in obs if o.get("body_discriminator") is not None]
        gap = e["mean_abs_fae_gap_over_moods"]
        lines.append(f"| {name} | {len(e['checkpoints'])} | " + " | ".join(cells)
                     + f" | {gap['mean']:.1f} ({'/'.join(f'{v:.1f}' for v in gap['per_seed'])})"
                     + f" | {_pct(float(np.mean(mr)) if mr else None)} ({_pct(min(mr) if mr else None)})"
                     + f" | {_pct(float(np.mean(dc)) if dc else None)} ({_pct(max(dc) if dc else None)})"
                     + f" | {_pct(float(np.mean(mo)) if mo else None)} ({_pct(max(mo) if mo else None)})"
                     + f" | {_pct(float(np.mean(bo)) if bo else None)} ({_pct(max(bo) if bo else None)})"
                     + f" | {e['falls']['rollouts']} of {e['falls']['of']} |")
    for name in ("scripted operator", "stand still"):
        e = t[name]
        falls = f"{e['falls']['rollouts']} of {e['falls']['of']}" if "falls" in e else "-"
        row = reference_label(doc["operators"]) if name == "scripted operator" else name
        lines.append(f"| {row} | | " + " | ".join(f"{e[m]['mean']:.{dg}f}" for m, dg in COLUMNS.items())
                     + f" | | | | | | {falls} |")
    lines += ["", "Model - operator, the mean over seeds [95 % CI over episodes]:", "",
              "| Variant | " + " | ".join(COLUMNS) + " |", "|---|" + "---|" * len(COLUMNS)]
    for name, e in t.items():
        if "variant" in e:
            lines.append(f"| {name} | " + " | ".join(
                f"{e[m]['minus_operator']:+.{dg}f} [{e[m]['minus_operator_ci'][0]:+.{dg}f}, "
                f"{e[m]['minus_operator_ci'][1]:+.{dg}f}]" for m, dg in COLUMNS.items()) + " |")
    lines += ["", "| the paper's ordering | a - b [95 % CI over episodes] | per seed pair (t-interval) | verdict |",
              "|---|---|---|---|"]
    for c in doc["orderings"]:
        if c["verdict"] == "not run":
            lines.append(f"| {c['claim']} | | | not run |")
            continue
        dg = COLUMNS[c["metric"]]
        seeds = "/".join(f"{v:+.{dg}f}" for v in c["per_seed_pair"])
        st = t_interval_text(c["seed_t_interval"], dg)
        lines.append(f"| {c['claim']} | {c['diff']:+.{dg}f} [{c['diff_ci'][0]:+.{dg}f}, {c['diff_ci'][1]:+.{dg}f}] | "
                     f"{seeds}{st} | {c['verdict']} |")
    if doc.get("comparisons"):
        lines += ["", ("Comparisons asked for (the mean |FAE gap| over moods: per seed pair only; a verdict needs "
                       "every interval on one side of zero):"), "",
                  "| a - b | metric | a - b [95 % CI over episodes] | per seed pair (t-interval) | verdict |",
                  "|---|---|---|---|---|"]
        for c in doc["comparisons"]:
            dg = COLUMNS.get(c["metric"], 1)
            seeds = "/".join(f"{v:+.{dg}f}" for v in c["per_seed_pair"])
            st = t_interval_text(c["seed_t_interval"], dg)
            ci = "" if c["diff_ci"] is None else f" [{c['diff_ci'][0]:+.{dg}f}, {c['diff_ci'][1]:+.{dg}f}]"
            lines.append(f"| {c['a']} - {c['b']} | {c['metric']} | {c['diff']:+.{dg}f}{ci} | {seeds}{st} | "
                         f"{c['verdict']} |")
    return "\n".join(lines) + "\n"
