"""Is the operator population multi-modal where the scripted operator is not, and are its moods still
recognisable? (issue 18, docs/hri-data.md "Operator populations")

Collects a small set of bdx episodes twice from the same seed: with the scripted operators and with the
``multimodal`` population (``CollectConfig.operators``), nothing written to disk. Then:

1. **The same situation, many operators** (a probe, no physics): ``--probe-episodes`` operators of each
   kind (seeds 0..N-1; a population operator drawn per seed) see the same person standing still, 3 m straight
   ahead (default mood) or 0.9 m ahead, 0.1 m to the left (sad); one sample per operator: the stick averaged
   over 2-3 s. Samples are independent, so the mixture BIC compares like with like.

2. **Matched situations in closed loop.** Frames where the person is tracked and the robot walks, grouped by what the
   operator sees in the robot-heading frame (x ahead, y left):

   * ``ahead-far``: default, happy, shy; the person within 0.1 rad of straight ahead, 0.5-2.0 m beyond the
     mood's preferred distance (the operator closes in): ``walk.yaw_rate`` and ``walk.vy`` sticks;
   * ``close-turn-away``: every mood that flees; the person nearer than its flee distance, 0.05-0.95 rad off
     the front (where the population's ``turn_away`` is drawn):
     ``walk.yaw_rate`` times the sign of the person's bearing (< 0: turns the short way, away from the
     person's side; > 0: the long way).

   Per situation and channel: frames, episodes, the share of the minority sign among the frames with
   |stick| > 0.3 (0: one direction only; 0.5: both equally), Sarle's bimodality coefficient (> 0.555
   suggests more than one mode) and the BIC gain of the best 2- or 3-component Gaussian mixture over one
   component per frame (scikit-learn, ``reg_covar`` 0.01: components narrower than 0.1 stick units are not
   counted as modes, so the dead zone's spike at 0 and the noise are not). Frames of one episode are
   correlated; the BIC gain is a description, not a test. The figure overlays the histograms.
   Also printed: the stand share in ``ahead-far`` (a waiting operator stands) and the decisions the
   population drew, per kind and operator.

3. **Mood recognition** by the study tools' mood observer (:mod:`studies.observers`, linear on
   :mod:`studies.features`), on 10 s windows every 5 s: each operator kind's own recognition, cross-fitted by
   episode (:func:`studies.observers.crossfit_mood_predictions`), and the population's windows answered by
   the observer trained on every scripted window.

    python benchmarks/operator_population.py [--minutes 1.0] [--episode-seconds 20] [--seed 100] [--workers 2]
        [--figure docs/images/operator_population.png]
"""

from __future__ import annotations

import argparse
import math
import time
from collections import Counter

import numpy as np

from autoop.eval.modality import SITUATIONS, channel_value, matched_situation, modality
from autoop.hri.collect import CollectConfig, _run_jobs, plan_jobs
from interface import MODES, MOODS, channel_index, to_heading_frame

YAW, VY = channel_index("walk.yaw_rate"), channel_index("walk.vy")
KINDS = ("scripted", "multimodal")


def collect(kind: str, minutes: float, episode_seconds: float, seed: int, workers: int) -> list:
    cfg = CollectConfig(dict.fromkeys(MOODS, minutes), seed=seed, episode_seconds=episode_seconds,
                        top_up_rounds=0, operators=kind)
    return [r.episode for r in _run_jobs(plan_jobs(cfg), cfg, workers, None)]  # in the plan's order


#: The probe's situations: mood, the person's (x, y) in the robot-heading frame (m, standing still), the
#: channels read, and the sign each is multiplied by (the person's side for the turn away).
PROBES = {
    "ahead-far": ("default", (3.0, 0.0), ("walk.yaw_rate", "walk.vy"), 1.0),
    "close-turn-away": ("sad", (0.9, 0.1), ("walk.yaw_rate x sign(bearing)",), 1.0),
}


def probe(kind: str, situation: str, episodes: int, caps) -> dict[str, np.ndarray]:
    """The same situation shown to ``episodes`` operators (seeds 0..episodes-1), no physics: the person
    standing at a fixed place in the robot-heading frame from t = 0, the robot standing still. Per episode
    one sample per channel: the stick averaged over 2.0-3.0 s (the operator holds stand for its first
    second, then walks)."""
    from autoop.hri.operator import ScriptedOperator, sample_style
    from autoop.hri.population import make_operator
    from interface.timing import DT

    mood, xy, chans, sign = PROBES[situation]
    head = np.array([xy[0], xy[1], 1.7, 1.0, 0.0, 0.0, 0.0])
    out = {c: [] for c in chans}
    for seed in range(episodes):
        rng = np.random.default_rng(seed)
        op = (ScriptedOperator(mood, caps, rng, sample_style(rng)) if kind == "scripted"
              else make_operator(kind, mood, caps, rng, seed))
        axes = np.array([op.act(k * DT, head, np.zeros(3), op.mode).axes for k in range(round(3.0 / DT))])
        late = axes[round(2.0 / DT):]
        for c in chans:
            out[c].append(sign * late[:, YAW if c.startswith("walk.yaw_rate") else VY].mean())
    return {c: np.asarray(v) for c, v in out.items()}


def situations(episodes: list) -> dict[str, dict]:
    """Per matched situation (:func:`autoop.eval.modality.matched_situation`): the channel samples of the
    walking frames, their episode ids, and (ahead-far) the stand share."""
    out = {sit: {**{ch: [] for ch in chans}, "episodes": set(), "stand": []} for sit, chans in SITUATIONS.items()}
    walk = MODES.index("walk")
    for i, ep in enumerate(episodes):
        axes, mode = np.asarray(ep.commands.axes), np.asarray(ep.commands.mode)
        for k in np.nonzero(ep.human_tracked)[0]:
            x, y = to_heading_frame(ep.human_pose[k], ep.robot_pose[k])[:2]
            sit = matched_situation(ep.meta.mood, x, y)
            if sit is None:
                continue
            s = out[sit]
            s["stand"].append(mode[k] != walk)
            if mode[k] == walk:
                for ch in SITUATIONS[sit]:
                    s[ch].append(float(channel_value(ch, axes[k], math.atan2(y, x))))
                s["episodes"].add(i)
    return out


def recognition(by_kind: dict[str, list], seed: int) -> dict[str, dict[str, float]]:
    from studies.features import from_episode, windows
    from studies.observers import ObserverConfig, crossfit_mood_predictions

    def wins(kind):
        ms, labels, groups = [], [], []
        for i, ep in enumerate(by_kind[kind]):
            w = windows(from_episode(ep), 10.0, 5.0)
            ms += w
            labels += [ep.meta.mood] * len(w)
            groups += [f"{kind}-{i}"] * len(w)
        return ms, labels, groups

    cfg = ObserverConfig(seed=seed, folds=4)
    s_m, s_l, s_g = wins("scripted")
    p_m, p_l, p_g = wins("multimodal")
    s_pred, other = crossfit_mood_predictions(s_m, s_l, s_g, {"multimodal": (p_m, p_g)}, cfg)
    p_pred, _ = crossfit_mood_predictions(p_m, p_l, p_g, {}, cfg)

    def acc(pred, labels):
        labels = np.asarray(labels)
        return {**{m: float(np.mean(pred[labels == m] == m)) for m in MOODS if (labels == m).any()},
                "all": float(np.mean(pred == labels)), "windows": len(labels)}

    return {"scripted (own observer)": acc(s_pred, s_l), "multimodal (own observer)": acc(p_pred, p_l),
            "multimodal (scripted's observer)": acc(other["multimodal"], p_l)}


def figure(sits: dict[str, dict], probes: dict[str, dict], path: str) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    panels = [("ahead-far", "walk.yaw_rate"), ("ahead-far", "walk.vy"),
              ("close-turn-away", "walk.yaw_rate x sign(bearing)")]
    fig, axs = plt.subplots(2, 3, figsize=(13, 6.8))
    bins = np.linspace(-1, 1, 41)
    for row, (data, unit, what) in enumerate(((probes, "episodes", "the same situation, one sample per episode"),
                                              (sits, "frames", "closed-loop frames in the matched situation"))):
        for ax, (sit, ch) in zip(axs[row], panels):
            for kind, color in zip(KINDS, ("#4c72b0", "#dd8452")):
                x = np.asarray(data[kind][sit][ch])
                if not len(x):
                    continue
                ax.hist(x, bins=bins, density=True, histtype="stepfilled", alpha=0.45, color=color,
                        label=f"{kind} ({len(x)} {unit})")
            ax.set_title(f"{sit}: {ch}\n{what}", fontsize=9)
            ax.set_xlabel("stick (normalized)")
            ax.legend(fontsize=8)
        axs[row][0].set_ylabel("density")
    fig.suptitle("The scripted operator vs the multimodal population (bdx)", fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=110)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--minutes", type=float, default=1.0, help="minutes per mood and operator kind")
    ap.add_argument("--episode-seconds", type=float, default=20.0)
    ap.add_argument("--seed", type=int, default=100)
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--probe-episodes", type=int, default=200, help="operators shown each probe situation")
    ap.add_argument("--figure", default="docs/images/operator_population.png")
    args = ap.parse_args()

    import embodiments

    t0 = time.perf_counter()
    robot = embodiments.make("bdx")
    caps = robot.capabilities()
    robot.close()
    probes = {k: {sit: probe(k, sit, args.probe_episodes, caps) for sit in PROBES} for k in KINDS}
    print(f"probe: {args.probe_episodes} operators per kind shown each situation (no physics), "
          f"{time.perf_counter() - t0:.0f} s")
    table_head = ("| situation | channel | operators | {unit} | minority sign | bimodality coef. | "
                  "BIC gain / {one} (components) |")
    print("\n" + table_head.format(unit="episodes", one="sample"))
    print("|---|---|---|---|---|---|---|")
    for sit, (_, _, chans, _) in PROBES.items():
        for ch in chans:
            for kind in KINDS:
                m = modality(probes[kind][sit][ch], args.seed)
                print(f"| {sit} | {ch} | {kind} | {m.n} | {m.minority_sign:.2f} | {m.bimodality:.2f} | "
                      f"{m.dbic:.3f} ({m.components}) |")
    by_kind = {k: collect(k, args.minutes, args.episode_seconds, args.seed, args.workers) for k in KINDS}
    print(f"collected {sum(len(v) for v in by_kind.values())} episodes in {time.perf_counter() - t0:.0f} s "
          f"({args.minutes:g} min per mood and kind, bdx, seed {args.seed}); falls: "
          + ", ".join(f"{k} {sum(e.meta.extra['fell'] for e in v)}" for k, v in by_kind.items()))
    sits = {k: situations(v) for k, v in by_kind.items()}

    print("\n| situation | channel | operators | frames | episodes | minority sign | bimodality coef. | "
          "BIC gain / frame (components) |")
    print("|---|---|---|---|---|---|---|---|")
    for sit, chans in SITUATIONS.items():
        for ch in chans:
            for kind in KINDS:
                s = sits[kind][sit]
                m = modality(np.asarray(s[ch], float), args.seed)
                print(f"| {sit} | {ch} | {kind} | {m.n} | {len(s['episodes'])} | {m.minority_sign:.2f} | "
                      f"{m.bimodality:.2f} | {m.dbic:.3f} ({m.components}) |")
    print("\nahead-far, share of frames standing (waiting): "
          + ", ".join(f"{k} {np.mean(sits[k]['ahead-far']['stand']):.2f}" for k in KINDS))

    counts: Counter = Counter()
    for ep in by_kind["multimodal"]:
        for d in ep.meta.extra["decisions"]:
            counts[(d["kind"], ep.meta.operator, d["choice"])] += 1
    print("\nDecisions drawn by the population (kind: operator choice count):")
    for kind in ("follow", "approach_side", "turn_away", "circle", "greet"):
        row = [f"{op} {c} {n}" for (k, op, c), n in sorted(counts.items()) if k == kind]
        print(f"  {kind}: " + (", ".join(row) if row else "none"))
    print("  episodes per operator: " + ", ".join(f"{o} {n}" for o, n in
                                                  sorted(Counter(e.meta.operator for e in by_kind['multimodal']).items())))

    rec = recognition(by_kind, args.seed)
    print("\nMood recognition (10 s windows every 5 s; share of windows recognised):\n")
    print("| operators (observer) | windows | " + " | ".join(MOODS) + " | all |")
    print("|---|---|" + "---|" * (len(MOODS) + 1))
    for name, r in rec.items():
        print(f"| {name} | {r['windows']} | " + " | ".join(f"{r.get(m, float('nan')):.2f}" for m in MOODS)
              + f" | {r['all']:.2f} |")
    figure(sits, probes, args.figure)
    print(f"\nfigure: {args.figure}; {time.perf_counter() - t0:.0f} s in all")


if __name__ == "__main__":
    main()
