"""The paper's experiments: the simulation table (baseline and ablations), and the diversity figure.

:func:`paper_table` trains each variant (or reuses its finished run), evaluates it in closed loop on the
default mood's test split next to the scripted operator, and checks the paper's orderings on our data.
"""

from __future__ import annotations

import dataclasses
import json
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

from autoop.eval.evaluate import SCRIPTED, evaluate
from autoop.runtime import RuntimeConfig
from autoop.scale import Backend, check

#: Rows of the paper's Table (Simulation-based Evaluations), in its order, with our variant names.
TABLE_ROWS: tuple[tuple[str, str], ...] = (
    ("transformer", "transformer"),
    ("ours", "Ours 25 frames"),
    ("w_dropout", "w/ dropout"),
    ("wo_human", "w/o human"),
    ("wo_commands", "w/o commands"),
    ("ours75", "Ours 75 frames"),
    ("ours50", "Ours 50 frames"),
)


def _ms(v: list[float]) -> str:
    return f"{v[0]:.2f} +- {v[1]:.2f}"


#: The paper's qualitative claims (Table II and its text): (claim, variant a, variant b, metric, "<" or ">"),
#: read "a's metric is lower (higher) than b's".
CLAIMS: tuple[tuple[str, str, str, str, str], ...] = (
    ("diffusion beats the transformer baseline on FAE", "ours", "transformer", "fae_deg", "<"),
    ("diffusion beats the transformer baseline on MSD", "ours", "transformer", "msd", "<"),
    ("w/o human loses tracking (higher TE than ours)", "wo_human", "ours", "te_m", ">"),
    ("w/o human faces the human worse (higher FAE)", "wo_human", "ours", "fae_deg", ">"),
    ("w/o commands is jerky (higher MSD than ours)", "wo_commands", "ours", "msd", ">"),
    ("w/ dropout is rougher (higher MSD than ours; the paper's reason to leave it out)", "w_dropout", "ours",
     "msd", ">"),
    ("25 frames track better than 75 (lower FAE)", "ours", "ours75", "fae_deg", "<"),
    ("25 frames track better than 50 (lower FAE)", "ours", "ours50", "fae_deg", "<"),
)


def orderings(summary: dict[str, dict[str, float | list[float]]]) -> list[dict[str, Any]]:
    """The paper's qualitative claims checked on ``summary[label] = {"fae_deg": [m, s], ...}``."""
    label = dict(TABLE_ROWS)

    def get(name: str, metric: str) -> float | None:
        row = summary.get(label[name])
        return None if row is None else float(row[metric][0])

    out = []
    for text, a, b, metric, op in CLAIMS:
        va, vb = get(a, metric), get(b, metric)
        holds = None if va is None or vb is None else (va < vb if op == "<" else va > vb)
        out.append({"claim": text, "a": label[a], "b": label[b], "metric": metric, "a_value": va, "b_value": vb,
                    "holds": holds})
    return out


def paper_table(data: str | Path, out: str | Path, *, config: str = "default", seeds: int = 3,
                steps: int | None = None, embodiment: str = "bdx", seconds: float | None = None,
                variants: Sequence[str] | None = None, workers: int | None = None, train_seed: int = 0,
                log: Callable[[str], None] = print, backend: Backend | None = None) -> dict[str, Any]:
    """Train (or reuse) every variant into ``out/runs/<variant>``, evaluate them and the scripted operator
    on the default mood's test split (the rollouts on ``backend``, default the process pool), write
    ``out/table.md`` and ``out/table.json``; returns the JSON dict."""
    from autoop.train.config import load_train_config
    from autoop.train.trainer import train

    backend = check(backend)  # before training: a missing Ray fails now, not after the variants are trained
    out = Path(out)
    cfg = load_train_config(config)
    if steps is not None:
        cfg = dataclasses.replace(cfg, steps=steps)
    chosen = [(v, label) for v, label in TABLE_ROWS if variants is None or v in variants]
    runs = {}
    for variant, label in chosen:
        run = out / "runs" / variant
        result = train(data, run, cfg, variant=variant, seed=train_seed, progress=False)
        log(f"{label}: {run} at step {result.step} ({result.seconds:.0f} s of training in this call)")
        runs[label] = str(run)
    report = evaluate(data, [*runs.values(), SCRIPTED], [embodiment], split="test", moods=["default"],
                      seeds=seeds, seconds=seconds, runtime=RuntimeConfig(), workers=workers, backend=backend)
    by_policy = {p: report.summary[p][embodiment]["default"] for p in report.summary}
    summary = {label: by_policy[run] for label, run in runs.items()}
    summary["scripted operator"] = by_policy[SCRIPTED]
    checks = orderings(summary)
    lines = [f"Simulation-based evaluation on {embodiment}, default mood, test split, {seeds} seeds "
             f"(mean +- std over seeds); training config `{config}`" + (f", {steps} steps" if steps else "")
             + (f", training seed {train_seed}" if train_seed else "") + ".",
             "", "| Variant | FAE [deg] | TE [m] | MSD | falls |", "|---|---|---|---|---|"]
    for label, s in summary.items():
        lines.append(f"| {label} | {_ms(s['fae_deg'])} | {_ms(s['te_m'])} | {_ms(s['msd'])} | {s['fell'][0]:.2f} |")
    lines += ["", "| the paper's ordering | holds on our data |", "|---|---|"]
    for c in checks:
        verdict = "n/a" if c["holds"] is None else ("yes" if c["holds"] else "no")
        lines.append(f"| {c['claim']} | {verdict} |")
    doc = {"embodiment": embodiment, "seeds": seeds, "config": config, "steps": steps, "train_seed": train_seed,
           "table": summary,
           "orderings": checks, "runs": runs, "rollouts": report.to_dict()["rollouts"]}
    out.mkdir(parents=True, exist_ok=True)
    (out / "table.md").write_text("\n".join(lines) + "\n")
    (out / "table.json").write_text(json.dumps(doc, indent=2))
    return doc


#: A rollout "leaves the start" when its final position is farther than this from where it began, m.
LEFT_START_M: float = 0.3


def diversity_numbers(rollouts: Sequence[Any], human_xy: tuple[float, float]) -> dict[str, Any]:
    """What the diversity figure shows, as numbers: the walk fraction (mean over rollouts), how many rollouts
    leave the start (final position > :data:`LEFT_START_M` from the first), the final distance to the person
    (m; mean, min, max) and the SD of the final positions (m, world x and y)."""
    import numpy as np

    ends = np.array([r.robot_poses[-1, :2] for r in rollouts])
    starts = np.array([r.robot_poses[0, :2] for r in rollouts])
    dist = np.hypot(*(ends - np.asarray(human_xy)).T)
    return {"runs": len(rollouts),
            "walk_fraction": float(np.mean([np.mean([m == "walk" for m in r.modes]) for r in rollouts])),
            "left_start": int(np.sum(np.hypot(*(ends - starts).T) > LEFT_START_M)),
            "final_distance_m": {"mean": float(dist.mean()), "min": float(dist.min()), "max": float(dist.max())},
            "final_position_sd_m": [float(ends[:, 0].std()), float(ends[:, 1].std())]}


def diversity(checkpoint: str | Path | None, out: str | Path, *, embodiment: str = "bdx", runs: int = 8,
              seconds: float = 8.0, mood: str = "default", human_xy: tuple[float, float] = (2.0, 1.0),
              runtime: RuntimeConfig | None = None, operators: str = "scripted") -> Path:
    """The paper's diversity figure: ``runs`` rollouts of the model from the same start with a person standing
    at ``human_xy`` (m, world frame; the robot starts at the origin facing +x), one seed each, through
    ``runtime`` (default :class:`RuntimeConfig`); with ``checkpoint=None``, of the reference operators instead
    (``operators``: the scripted operator, or a population drawing one of its operators per seed). Writes the
    PNG and, beside it, a JSON of :func:`diversity_numbers`; returns the PNG's path."""
    import embodiments
    from autoop.eval.plots import plot_diversity, static_human_episode
    from autoop.eval.rollout import ModelPolicy, ScriptedPolicy, rollout
    from autoop.model import load_checkpoint

    if checkpoint is None:
        make, name = (lambda: ScriptedPolicy(operators)), operators
    else:
        model = load_checkpoint(checkpoint)[0]
        make, name = (lambda: ModelPolicy(model, runtime)), Path(checkpoint).name
    episode = static_human_episode(mood, seconds, human_xy)
    robot = embodiments.make(embodiment)
    try:
        rs = [rollout(robot, episode, make(), seed) for seed in range(runs)]
    finally:
        robot.close()
    stem = f"diversity_{embodiment}_{mood}" + ("" if checkpoint is not None else f"_{operators}")
    png = plot_diversity(rs, Path(out) / f"{stem}.png", f"{name} on {embodiment} ({mood}): {runs} seeds, fixed human")
    doc = {"checkpoint": None if checkpoint is None else str(checkpoint),
           "operators": operators if checkpoint is None else None, "embodiment": embodiment, "mood": mood,
           "seconds": seconds, "human_xy": list(human_xy),
           "runtime": dataclasses.asdict(runtime or RuntimeConfig()) if checkpoint is not None else None,
           **diversity_numbers(rs, human_xy)}
    png.with_suffix(".json").write_text(json.dumps(doc, indent=1))
    return png
