"""The fidelity benchmark's markdown table and figure, from its result document
(:func:`autoop.eval.fidelity_stats.summarize`)."""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

TARGET_TEXT = {"fae_deg": "+-5 deg", "te_m": "+-0.1 m", "walk_fraction": "+-0.1", "mode_switches_per_min": "+-30 %",
               "behaviors_per_min": "+-30 %"}


def _f(x: float, d: int = 1) -> str:
    return "nan" if math.isnan(x) else f"{x:.{d}f}"


def _ci(e: dict, d: int = 1) -> str:
    lo, hi = e["diff_ci"]
    return f"{e['diff']:+.{d}f} [{_f(lo, d)}, {_f(hi, d)}]"


def _per(metrics: dict, key: str, digits: int) -> str:
    return ", ".join(f"{p['mean']:.{digits}f}" for p in metrics[key]["per_checkpoint"])


def _row(name: str, g: dict) -> str:
    m = g["metrics"]
    fae, te = m["fae_deg"], m["te_m"]
    w = g["worst_seed"].get("model", {}).get("fae_deg", float("nan"))
    ws = g["worse_than_stand_still"]
    falls = g["falls"]
    return (f"| {name} | {g['episodes']} | {_f(fae['model'])} | {_f(fae['operator'])} | {_f(fae['stand_still'])} | "
            f"{_ci(fae)} | {_f(w)} | {_ci(te, 2)} | {_f(m['walk_fraction']['model'], 2)} / "
            f"{_f(m['walk_fraction']['operator'], 2)} | {_f(m['mode_switches_per_min']['model'])} / "
            f"{_f(m['mode_switches_per_min']['operator'])} | {_f(m['behaviors_per_min']['model'])} / "
            f"{_f(m['behaviors_per_min']['operator'])} | {_f(m['msd']['model'], 2)} / {_f(m['msd']['operator'], 2)} | "
            f"{falls['model']['rollouts']}/{falls['model']['of']} / {falls['operator']['rollouts']}/"
            f"{falls['operator']['of']} | {ws['model']['rollouts']}/{ws['model']['of']} / "
            f"{ws['operator']['rollouts']}/{ws['operator']['of']} |")


HEAD = ("| mood or people | episodes | FAE model | FAE operator | FAE stand-still | FAE model - operator [95% CI] | "
        "FAE of the model seed farthest from the operator | TE model - operator, m [95% CI] | walk fraction model / operator | "
        "mode switches/min model / operator | behaviors/min model / operator | MSD model / operator | "
        "falls model / operator | FAE worse than stand-still model / operator |")


#: The discriminator's runs on a subset of the features: result key prefix, and what the subset is.
SUBSETS: tuple[tuple[str, str], ...] = (
    ("motion_", ("the motion alone (root path, distance, facing, stand/walk, behaviors; without the commanded "
                 "head, torso and gait channels)")),
    ("body_", ("the motion and the executed posture (the head body and the trunk as the robot moved them, in "
               "place of the commanded channels: what a person sees)")),
)


def _subset_text(dc: dict[str, Any], prefix: str, what: str) -> str:
    """``; on WHAT: ACC %`` and each checkpoint's TOST against chance, or ``""`` where the run is absent."""
    if f"{prefix}accuracy" not in dc:
        return ""
    key = f"{prefix}equivalent_to_chance"
    return (f"; on {what}: {100 * dc[f'{prefix}accuracy']:.1f} %"
            + "".join(f", `{Path(p['checkpoint']).name}` equivalent to chance at +-15 points: "
                      f"{'yes' if p[key]['equivalent'] else 'no'} (TOST p {p[key]['p_value']:.3f})"
                      for p in dc["per_checkpoint"] if key in p))


def markdown(doc: dict[str, Any]) -> str:
    """The result as markdown: per embodiment a table per mood and per held-out scenario, the observers,
    the targets."""
    ck = doc["checkpoints"]
    lines = [f"# Fidelity benchmark ({doc['set']['version']}, set {doc['set']['set_hash']})", "",
             f"Checkpoints ({len(ck)} training seed(s) of one recipe): " + ", ".join(f"`{c}`" for c in ck) + ".",
             (f"Evaluation seeds per episode: {doc['seeds']}. Degrees, metres, per minute; model - operator is "
             "paired on the same human motion and seeds, its interval a bootstrap over episodes."), ""]
    if doc.get("operators", "scripted") != "scripted":
        lines[-1:-1] = [(f"The operator: the `{doc['operators']}` population, one of its operators drawn per "
                         "episode and seed (`--operators`).")]
    for emb, e in doc["embodiment"].items():
        lines += [f"## {emb}", "", HEAD, "|" + "---|" * 15]
        lines += [_row(mood, g) for mood, g in e["moods"].items()]
        lines.append(_row("**all moods**", e["all_moods"]))
        lines += [_row(f"held out: {s}", g) for s, g in e["scenarios"].items()]
        obs = e.get("observers")
        if obs:
            mr, dc = obs["mood_recognition"], obs["discriminator"]
            lines += ["", (f"Mood recognition ({mr['window_s']:g} s windows, observers trained on the operator's "
                          f"rollouts of other episodes): operator {100 * mr['operator']:.1f} %, model "
                          f"{100 * mr['model']:.1f} % (gap {100 * mr['gap']:+.1f} points). Operator-vs-model "
                          f"discriminator ({dc['window_s']:g} s windows, held out by episode): "
                          f"{100 * dc['accuracy']:.1f} % (50 % is indistinguishable)"
                          + "".join(_subset_text(dc, prefix, what) for prefix, what in SUBSETS) + ".")]
            for p in dc["per_checkpoint"]:
                cues = [("all", p.get("top_cues"))] + [(k[:-1], p.get(f"{k}top_cues")) for k, _ in SUBSETS]
                lines.append(f"Strongest cues of `{Path(p['checkpoint']).name}` (standardized logistic coefficient, "
                             "> 0: more in the model's): " + "; ".join(
                                 f"{k}: " + ", ".join(f"{n} {v:+.2f}" for n, v in c) for k, c in cues if c) + ".")
            if len(dc["per_checkpoint"]) > 1:
                lines.append("Per checkpoint: " + "; ".join(
                    f"`{Path(p['checkpoint']).name}` discriminator {100 * p['accuracy']:.1f} %, mood {100 * q['model']:.1f} %"
                    for p, q in zip(dc["per_checkpoint"], mr["per_checkpoint"])) + ".")
        if len(ck) > 1:
            lines += ["", ("Training seeds (each checkpoint's mean over episodes and evaluation seeds; SD over "
                          "checkpoints):"), "",
                      ("| mood | FAE per checkpoint | FAE SD | walk fraction per checkpoint | mode switches/min per "
                      "checkpoint |"), "|---|---|---|---|---|"]
            for mood, g in e["moods"].items():
                m = g["metrics"]
                lines.append(f"| {mood} | {_per(m, 'fae_deg', 1)} | {m['fae_deg']['model_sd_over_checkpoints']:.1f} | "
                             f"{_per(m, 'walk_fraction', 2)} | {_per(m, 'mode_switches_per_min', 1)} |")
        t = e["targets"]
        crit = [("fae_deg", "FAE", "{:+.1f}"), ("te_m", "TE", "{:+.2f}"), ("walk_fraction", "walk", "{:+.2f}"),
                ("mode_switches_per_min", "switches", "{:+.0%}"), ("behaviors_per_min", "behaviors", "{:+.0%}")]
        lines += ["", "Targets, model - operator (switches and behaviors: model / operator - 1); **bold** misses:", "",
                  "| mood | " + " | ".join(f"{c[1]} (limit {TARGET_TEXT[c[0]]})" for c in crit) + " | falls |",
                  "|---|" + "---|" * (len(crit) + 1)]
        for mood in e["moods"]:
            cells = []
            for key, _, fmt in crit:
                v = t[mood][key]
                text = fmt.format(v["value"])
                cells.append(text if v["pass"] else f"**{text}**")
            f = t[mood]["falls"]
            cells.append(f"{f['value']:.2f} vs {f['limit']:.2f}" + ("" if f["pass"] else " **more**"))
            lines.append(f"| {mood} | " + " | ".join(cells) + " |")
        if "observers" in t:
            o = t["observers"]
            lines += ["", (f"Observers: mood recognition gap {100 * o['mood_recognition_gap']['value']:+.1f} points "
                          f"(limit +-5: {'pass' if o['mood_recognition_gap']['pass'] else 'miss'}), discriminator "
                          f"{100 * o['discriminator']['value']:.1f} % (limit 65 %: "
                          f"{'pass' if o['discriminator']['pass'] else 'miss'}).")]
        lines.append("")
    lines.append("Wall time per set part, s: " + ", ".join(f"{k} {v:g}" for k, v in doc["wall_s"].items()))
    return "\n".join(lines) + "\n"


def figure(doc: dict[str, Any], path: str | Path) -> None:
    """FAE and walk fraction per mood and held-out scenario, per embodiment: stand-still, operator, model
    (the model's bar with the paired interval, operator + model - operator CI)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np

    embs = list(doc["embodiment"])
    fig, axes = plt.subplots(len(embs), 2, figsize=(13, 3.6 * len(embs)), squeeze=False)
    for row, emb in zip(axes, embs):
        e = doc["embodiment"][emb]
        groups = {**e["moods"], **{f"*{k}": v for k, v in e["scenarios"].items()}}
        names = list(groups)
        x = np.arange(len(names))
        for ax, metric, label in ((row[0], "fae_deg", "FAE, deg"), (row[1], "walk_fraction", "walk fraction")):
            ms = [groups[n]["metrics"][metric] for n in names]
            ax.bar(x - 0.27, [m["stand_still"] for m in ms], 0.27, label="stand-still", color="#bbbbbb")
            ax.bar(x, [m["operator"] for m in ms], 0.27, label="scripted operator", color="#4c72b0")
            lo = [m["model"] - (m["operator"] + m["diff_ci"][0]) for m in ms]
            hi = [(m["operator"] + m["diff_ci"][1]) - m["model"] for m in ms]
            ax.bar(x + 0.27, [m["model"] for m in ms], 0.27, label="model", color="#dd8452",
                   yerr=np.clip([lo, hi], 0, None), capsize=2)
            ax.set_xticks(x, names, rotation=30, ha="right", fontsize=8)
            ax.set_ylabel(label)
            ax.set_title(f"{emb}: {label} (* held-out people)", fontsize=9)
        row[0].legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
