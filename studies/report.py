"""``report.md`` of an analysed study: tables, sentences a paper could quote, and PNG figures
(confusion-matrix heatmaps of row percentages, Likert bars)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from studies.atomic import atomic_path, write_text


def _pct(x: float) -> str:
    return f"{100 * x:.1f}%"


def _ci(ci) -> str:
    return f"[{100 * ci[0]:.1f}, {100 * ci[1]:.1f}]"


def _p(p: float) -> str:
    if np.isnan(p):
        return "n/a"
    return "p < 0.001" if p < 0.001 else f"p = {p:.3f}"


def _level(alpha: float) -> str:
    """The confidence level of an interval at ``alpha``: ``95%`` at 0.05."""
    return f"{round(100 * (1 - alpha), 6):g}%"


def block_sentences(block_id: str, b: dict) -> list[str]:
    acc = b["accuracy"]
    if not acc:
        return [f"Block {block_id!r} has no responses yet."]
    level = _level(b.get("alpha", 0.05))  # the intervals' level follows the analysis's alpha
    out = [(f"In the {block_id} block, {b['participants']} participants answered {acc['n']} trials; "
           f"{acc['k']} were correct ({_pct(acc['p'])}, {level} Clopper-Pearson CI {_ci(acc['ci'])}; "
           f"participant-clustered bootstrap CI {_ci(b['bootstrap_ci'])}). An exact two-sided binomial test "
           f"against chance ({_pct(b['chance'])}) gives {_p(acc['p_value'])}.")]
    if "equivalence" in b:
        e = b["equivalence"]
        verdict = "equivalent to chance" if e["equivalent"] else "not shown equivalent to chance"
        out.append(f"With an equivalence margin of +-{100 * e['margin']:.0f} points around 50%, two one-sided "
                   f"exact binomial tests (TOST) give {_p(e['p_value'])} ({_level(2 * e['alpha'])} CI {_ci(e['ci'])}): recognition "
                   f"accuracy is {verdict} at alpha = {e['alpha']:g}.")
    else:
        parts = [f"{lab} {_pct(c['p'])} {_ci(c['ci'])}, Holm-adjusted {_p(c['p_holm'])}"
                 for lab, c in b["per_class"].items()]
        out.append(f"Per presented class (accuracy, {level} CI, exact binomial test against chance): "
                   + "; ".join(parts) + ".")
    k = b["kappa"]
    ind = b["independence"]
    out.append(f"Cohen's kappa is {k['kappa']:.2f} (95% CI [{k['ci'][0]:.2f}, {k['ci'][1]:.2f}]); "
               f"{ind['test']}: {_p(ind['p_value'])}.")
    out.append(b["note"])
    return out


def confusion_table(b: dict) -> str:
    labels = b["labels"]
    lines = ["| shown \\ answered | " + " | ".join(labels) + " | n |", "|---" * (len(labels) + 2) + "|"]
    for lab, counts, fr in zip(labels, b["counts"], b["row_fractions"]):
        if sum(counts) == 0:
            continue
        cells = [f"{c} ({_pct(f)})" for c, f in zip(counts, fr)]
        lines.append(f"| {lab} | " + " | ".join(cells) + f" | {sum(counts)} |")
    return "\n".join(lines)


def plot_confusion(b: dict, path: Path, title: str) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fr = np.array([[np.nan if x is None else x for x in row] for row in b["row_fractions"]], dtype=float)
    labels = b["labels"]
    fig, ax = plt.subplots(figsize=(1.2 * len(labels) + 2, 1.0 * len(labels) + 1.5))
    ax.imshow(fr, vmin=0, vmax=1, cmap="Blues")
    for i in range(len(labels)):
        for j in range(len(labels)):
            if not np.isnan(fr[i, j]):
                ax.text(j, i, f"{fr[i, j]:.2f}", ha="center", va="center",
                        color="white" if fr[i, j] > 0.6 else "black")
    ax.set_xticks(range(len(labels)), labels)
    ax.set_yticks(range(len(labels)), labels)
    ax.set_xlabel("answered")
    ax.set_ylabel("shown")
    ax.set_title(title)
    fig.tight_layout()
    with atomic_path(path) as tmp:
        fig.savefig(tmp, format="png", dpi=120)
    plt.close(fig)


def plot_likert(questions: dict, scores: dict[str, list[int]], path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    items = [q for q in questions if questions[q].get("n")]
    scale = max(questions[q]["scale"] for q in items)
    fig, ax = plt.subplots(figsize=(8, 0.7 * len(items) + 1.5))
    colors = plt.get_cmap("RdYlGn")(np.linspace(0.1, 0.9, scale))
    for row, q in enumerate(items):
        x = np.asarray(scores[q])
        left = 0.0
        for s in range(1, scale + 1):
            frac = float(np.mean(x == s))
            ax.barh(row, frac, left=left, color=colors[s - 1], label=str(s) if row == 0 else None)
            left += frac
    ax.set_yticks(range(len(items)), [questions[q]["text"] for q in items])
    ax.set_xlim(0, 1)
    ax.set_xlabel("fraction of participants")
    ax.legend(title="score", ncol=scale, loc="upper center", bbox_to_anchor=(0.5, -0.25))
    fig.tight_layout()
    with atomic_path(path) as tmp:
        fig.savefig(tmp, format="png", dpi=120)
    plt.close(fig)


def write_report(result: dict, scores: dict[str, list[int]], out: str | Path) -> Path:
    """Write ``out`` (markdown) and its PNGs beside it; returns the markdown path."""
    out = Path(out)
    lines = [f"# Study report: {result['study']}", "",
             f"{result['participants']} participants scheduled; {result['responses']} of "
             f"{result['scheduled_trials']} trials answered" + ("" if result["complete"] else " (incomplete)")
             + (f"; sources: {', '.join(result['sources'])}" if result["sources"] else "") + ".", ""]
    sim = result.get("simulation")
    if sim:
        lines += ["## Simulation", "",
                  (f"Simulated on {sim['embodiment']} with checkpoint `{sim['checkpoint']}`: {sim['rollouts']} "
                  f"rollouts, {sim['falls']} falls.")]
        mo = sim.get("mood_observer")
        if mo:
            lines.append(f"Mood observer: {mo['model']} on {mo['windows']} windows of the {mo['trained_on']}; "
                         f"grouped cross-validated accuracy there {_pct(mo['cv_accuracy'])}.")
        for bid, m in (sim.get("operator") or {}).items():
            a, e = m["accuracy"], m["equivalence"]
            lines.append(f"Discriminator ({bid}): {m['discriminator']}; {a['k']}/{a['n']} held-out windows "
                         f"correct ({_pct(a['p'])}, 95% CI {_ci(a['ci'])}, by-episode bootstrap "
                         f"{_ci(m['bootstrap_ci_by_episode'])}); TOST +-{100 * e['margin']:.0f} points: "
                         f"{_p(e['p_value'])} ({'equivalent' if e['equivalent'] else 'not shown equivalent'})."
                         + (" Strongest cues (standardized logistic coefficient, > 0 means model): "
                            + ", ".join(f"{n} {c:+.2f}" for n, c in m["top_cues"]) + "." if m.get("top_cues") else ""))
        lines.append("")
    for bid, b in result["blocks"].items():
        lines += [f"## Block `{bid}` ({b['kind'].replace('_', ' ')})", "", confusion_table(b), ""]
        lines += block_sentences(bid, b) + [""]
        if b["trials"]:
            png = out.with_name(f"{out.stem}_{bid}_confusion.png")
            plot_confusion(b, png, f"{bid}: row fractions")
            lines += [f"![{bid} confusion matrix]({png.name})", ""]
    qs = result["questionnaire"]
    if any(q.get("n") for q in qs.values()):
        lines += ["## Questionnaire", "", "| item | n | median | IQR | mean | SD | Wilcoxon vs neutral |",
                  "|---|---|---|---|---|---|---|"]
        for q in qs.values():
            if q.get("n"):
                lines.append(f"| {q['text']} | {q['n']} | {q['median']:g} | {q['iqr'][0]:g}-{q['iqr'][1]:g} | "
                             f"{q['mean']:.2f} | {q['sd']:.2f} | {_p(q['wilcoxon']['p_value'])} |")
        png = out.with_name(f"{out.stem}_likert.png")
        plot_likert(qs, scores, png)
        lines += ["", f"![Likert answers]({png.name})", ""]
    write_text(out, "\n".join(lines) + "\n")
    return out
