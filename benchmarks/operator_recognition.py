"""Operator recognition (issue 18, item 5): can an observer tell a population's operators apart from their
robot's motion, and is a model conditioned on one operator recognised as that operator?

On the episodes of a fidelity set's part (the same replayed people for every policy), the population's
operators drive bdx (`ScriptedPolicy("multimodal")`: one operator drawn per episode and seed, as a
collection draws them). Their rollouts, cut in windows, train an observer of the operator id (the study
tools' mood observer with operator ids for labels: :func:`studies.observers.crossfit_mood_predictions`,
cross-fitted by episode, so a window is answered by an observer that never saw its replayed person). It
prints the observer's accuracy on the operators' own windows (chance: 1 / the number of operators) and its
confusion matrix.

With ``--checkpoint`` (a model trained with ``autoop train --condition-operator`` on the population's data),
the model drives the same episodes once per operator id it was conditioned on (`--as-operator ID`), and the
observer answers which operator each of its windows is: the share recognised as the operator it imitates,
against the chance share.

    python benchmarks/operator_recognition.py --set FIDELITY_SET [--checkpoint RUN] [--episodes 4] \\
        [--seeds 1] [--window 20] [--workers 2] [--json operator_recognition.json]

Minutes of MuJoCo: (1 + operators) x 5 moods x --episodes x --seeds rollouts of 60 s.
"""

from __future__ import annotations

import argparse
import json
import time

import numpy as np
import torch


def confusion(pred: np.ndarray, labels: list[str], names: list[str]) -> list[list[float]]:
    """Row-normalized confusion matrix, rows the true labels, columns the predictions, in ``names`` order."""
    out = []
    for true in names:
        mine = [p for p, lab in zip(pred, labels) if lab == true]
        out.append([float(np.mean([p == c for p in mine])) if mine else float("nan") for c in names])
    return out


_W: dict = {}  # one per worker process: the set's part, the robot and the model (set by _init)


def _init(set_path: str, part: str, checkpoint: str | None, embodiment: str) -> None:
    import embodiments
    from autoop.eval.fidelity_set import open_set
    from autoop.eval.simulated_study import visible_channels
    from autoop.model import load_checkpoint

    torch.set_num_threads(1)
    _W.update(ds=open_set(set_path).parts[part], robot=embodiments.make(embodiment),
              model=load_checkpoint(checkpoint)[0] if checkpoint else None,
              visible=visible_channels(embodiment))


def _habits(r) -> dict[str, float]:
    """What the operators differ in, read off a rollout: the time walking and the mean turn command
    (walk.yaw_rate, normalized; > 0 turns left)."""
    from interface import channel_index

    return {"walk_fraction": float(np.mean([m == "walk" for m in r.modes])),
            "mean_yaw_rate": float(np.mean(r.axes[:, channel_index("walk.yaw_rate")]))}


def _episode(job: tuple[int, int, str, float]) -> tuple[tuple[int, int], list, str, dict[str, list], dict]:
    """Episode ``i`` at seed ``s``: the operators' windows and their operator id, the model's windows as
    each operator it is conditioned on, and the habits of each rollout (``"operator"``, then the ids)."""
    from autoop.eval.evaluate import runtime_config
    from autoop.eval.rollout import ModelPolicy, ScriptedPolicy, rollout
    from autoop.hri.population import operator_name
    from studies.features import from_rollout, windows

    i, s, operators, window = job
    episode, robot, model, visible = _W["ds"].episode(i), _W["robot"], _W["model"], _W["visible"]
    policy = ScriptedPolicy(operators)
    r = rollout(robot, episode, policy, s)
    ref = windows(from_rollout(r, visible), window, window / 2)
    habits = {"operator": _habits(r)}
    imitated = {}
    for op in (model.config.operators if model is not None else ()):
        r = rollout(robot, episode, ModelPolicy(model, runtime_config(operator=op)), s)
        imitated[op] = windows(from_rollout(r, visible), window, window / 2)
        habits[op] = _habits(r)
    return (i, s), ref, operator_name(policy.operator), imitated, habits


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--set", required=True, help="a built fidelity set (autoop fidelity --set)")
    ap.add_argument("--checkpoint", default=None, help="an operator-conditioned run (train --condition-operator)")
    ap.add_argument("--part", default="training")
    ap.add_argument("--episodes", type=int, default=4, help="episodes per mood (the part's first of each)")
    ap.add_argument("--seeds", type=int, default=1, help="evaluation seeds per episode")
    ap.add_argument("--operators", default="multimodal")
    ap.add_argument("--embodiment", default="bdx")
    ap.add_argument("--window", type=float, default=20.0, help="observer window, s (half-overlapping)")
    ap.add_argument("--workers", type=int, default=1, help="processes (the rollouts of an episode run in one)")
    ap.add_argument("--json", default=None)
    args = ap.parse_args()

    from autoop.eval.fidelity_set import open_set
    from autoop.model import load_checkpoint
    from autoop.scale import imap_unordered, in_order
    from studies.observers import ObserverConfig, crossfit_mood_predictions

    fset = open_set(args.set)
    chosen = [i for per_mood in fset.first_of_each_mood(args.part, args.episodes).values() for i in per_mood]
    if args.checkpoint and not load_checkpoint(args.checkpoint)[0].config.operators:
        raise SystemExit(f"{args.checkpoint}: not conditioned on operators (train with --condition-operator)")
    jobs = [(i, s, args.operators, args.window) for i in chosen for s in range(args.seeds)]
    initargs = (args.set, args.part, args.checkpoint, args.embodiment)
    if args.workers == 1:
        _init(*initargs)
        results = map(_episode, jobs)
    else:
        results = imap_unordered(_episode, jobs, args.workers, initializer=_init, initargs=initargs)
    ref, ref_labels, ref_groups = [], [], []
    imitated: dict[str, tuple[list, list]] = {}
    t0 = time.time()
    # in the plan's order, whichever worker finished first: the observer's folds see the same windows
    habits: dict[str, list] = {}  # per operator: its own rollouts' habits; "model as X": the model's as X
    for (i, _s), w, name, mine, hab in in_order(results, [(i, s) for i, s, *_ in jobs], key=lambda r: r[0]):
        habits.setdefault(name, []).append(hab["operator"])
        for op in mine:
            habits.setdefault(f"model as {op}", []).append(hab[op])
        ref += w
        ref_labels += [name] * len(w)
        ref_groups += [i] * len(w)
        for op, wo in mine.items():
            imitated.setdefault(op, ([], []))
            imitated[op][0].extend(wo)
            imitated[op][1].extend([i] * len(wo))
        print(f"episode {i} done ({time.time() - t0:.0f} s)", flush=True)
    if args.workers == 1:
        _W["robot"].close()  # the workers' robots close with their processes
    names = sorted(set(ref_labels))
    cfg = ObserverConfig(seed=0, folds=5)
    ref_pred, other_pred = crossfit_mood_predictions(ref, ref_labels, ref_groups, imitated, cfg)
    acc = float(np.mean(ref_pred == np.asarray(ref_labels)))
    share = {n: ref_labels.count(n) / len(ref_labels) for n in names}
    print(f"\n{len(chosen)} episodes x {args.seeds} seeds; operators' windows: "
          + ", ".join(f"{n} {ref_labels.count(n)}" for n in names))
    print(f"operator recognition on the operators' own rollouts: {100 * acc:.1f} % "
          f"(chance {100 / len(names):.1f} %, the largest class {100 * max(share.values()):.1f} %)")
    print("confusion (rows: true operator, columns: predicted): " + " ".join(names))
    for n, row in zip(names, confusion(ref_pred, ref_labels, names)):
        print(f"  {n}: " + " ".join(f"{x:.2f}" for x in row))
    out = {"set_hash": fset.set_hash, "part": args.part, "episodes": chosen, "seeds": args.seeds,
           "window_s": args.window, "operators": names, "operator_accuracy": acc, "class_share": share,
           "confusion": confusion(ref_pred, ref_labels, names), "checkpoint": args.checkpoint, "imitated": {}}
    for op, pred in other_pred.items():
        hit = float(np.mean(pred == op))
        counts = {n: float(np.mean(pred == n)) for n in names}
        out["imitated"][op] = {"recognised_as_itself": hit, "predicted_shares": counts, "windows": len(pred)}
        print(f"model as {op}: recognised as {op} in {100 * hit:.1f} % of {len(pred)} windows ("
              + ", ".join(f"{n} {100 * c:.0f} %" for n, c in counts.items()) + ")")
    out["habits"] = {who: {k: float(np.mean([h[k] for h in hs])) for k in hs[0]} | {"rollouts": len(hs)}
                     for who, hs in sorted(habits.items())}
    print("habits (mean over rollouts): " + "; ".join(
        f"{who} walk {h['walk_fraction']:.2f}, yaw {h['mean_yaw_rate']:+.3f} ({h['rollouts']})"
        for who, h in out["habits"].items()))
    if args.json:
        with open(args.json, "w") as f:
            json.dump(out, f, indent=1)
        print(f"wrote {args.json}")


if __name__ == "__main__":
    main()
