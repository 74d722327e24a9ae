"""The demo's report: ``report.md`` and ``report.html`` rendered from one document (``demo.json``).

Both come from the same list of blocks (headings, paragraphs, tables, images, videos), so the HTML shows
exactly what the markdown says, with the images embedded (relative links beside the report) and the
videos as ``<video>`` tags. Numbers are formatted here only; nothing is computed.
"""

from __future__ import annotations

import html
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from autoop.atomic import write_text


@dataclass(frozen=True)
class Heading:
    level: int
    text: str


@dataclass(frozen=True)
class Para:
    text: str


@dataclass(frozen=True)
class Table:
    headers: tuple[str, ...]
    rows: tuple[tuple[str, ...], ...]


@dataclass(frozen=True)
class Image:
    src: str
    alt: str


@dataclass(frozen=True)
class Video:
    src: str
    caption: str


Block = Heading | Para | Table | Image | Video


def ms(v: list[float], digits: int = 2) -> str:
    """``[mean, std]`` as ``mean +- std``."""
    return f"{v[0]:.{digits}f} +- {v[1]:.{digits}f}"


def pct(x: float) -> str:
    return f"{100 * x:.1f}%"


def ci(c: list[float]) -> str:
    return f"[{100 * c[0]:.1f}, {100 * c[1]:.1f}]"


def _timing(doc: dict) -> list[Block]:
    rows = [("setup (checkpoint, robots)", f"{doc['setup_seconds']:.1f}")]
    rows += [(k, f"{v:.1f}") for k, v in doc["stage_seconds"].items()]
    rows.append(("total (before writing the report)", f"{doc['total_seconds']:.1f}"))
    return [Heading(2, "Timing"), Table(("stage", "wall seconds"), tuple(rows))]


def _collection(doc: dict) -> list[Block]:
    c = doc["collection"]
    splits = ", ".join(f"{k} {v}" for k, v in sorted(c["splits"].items()))
    return [Heading(2, "1. Fresh held-out human motions"),
            Para(f"Collected in this run with seed {c['seed']} (the training data used seed {c['training_seed']}): "
                 f"{c['episodes']} episodes of up to {c['episode_seconds']:g} s, the scripted operator driving bdx "
                 f"in MuJoCo; {c['falls']} ended in a fall. Splits written by the collection: {splits}; the "
                 "evaluation replays all of them (none was seen in training)."),
            Table(("mood", "seconds"), tuple((m, f"{s:.1f}") for m, s in c["seconds_per_mood"].items()))]


def _evaluation(doc: dict) -> list[Block]:
    e = doc["evaluation"]
    out: list[Block] = [
        Heading(2, "2. Zero-shot closed-loop evaluation"),
        Para(f"The model and the scripted operator on every episode (split {e['split']}) of moods "
             f"{', '.join(e['moods'])}, seeds 0..{e['seeds'] - 1}, rollouts cut to {e['seconds']:g} s: "
             f"{e['rollouts']} rollouts, {e['falls']} falls. Mean +- std over seeds (docs/evaluation.md). The "
             "model was trained on bdx only: every other robot is zero-shot."),
    ]
    rows = []
    for policy, per_emb in e["summary"].items():
        for emb, per_mood in per_emb.items():
            for mood, s in per_mood.items():
                rows.append((policy, emb, mood, ms(s["fae_deg"], 1), ms(s["te_m"]), ms(s["msd"]), ms(s["fell"]),
                             ms(s["behaviors_per_min"], 1), ms(s["mode_switches_per_min"], 1),
                             f"{s['policy_ms_per_tick'][0]:.2f}", f"{s['real_time_factor'][0]:.1f}x"))
    out.append(Table(("policy", "embodiment", "mood", "FAE [deg]", "TE [m]", "MSD [1/s^2]", "falls",
                      "behaviors/min", "mode switches/min", "policy ms/tick", "real-time factor"), tuple(rows)))
    out.append(Heading(3, "What does not transfer"))
    for emb, lines in e["not_transferred"].items():
        out.append(Para(f"{emb}: " + ("; ".join(lines) if lines else "nothing (every channel and behavior)") + "."))
    for name, why in doc["skipped_embodiments"].items():
        out.append(Para(f"{name}: SKIPPED, not evaluated ({why})."))
    out.append(Heading(3, "Trajectories"))
    out += [Image(src, f"trajectories {key}") for key, src in e["trajectory_plots"].items()]
    d = e["diversity"]
    out.append(Heading(3, "Diversity"))
    out.append(Para(f"{d['runs']} rollouts of {d['seconds']:g} s each (seeds 0..{d['runs'] - 1}) from the same "
                    "start with a person standing still: the paths differ only by the diffusion noise."))
    out += [Image(src, f"diversity {emb}") for emb, src in e["diversity_plots"].items()]
    return out


def _confusion(b: dict) -> Table:
    labels = b["labels"]
    rows = []
    for lab, counts, fr in zip(labels, b["counts"], b["row_fractions"]):
        if sum(counts):
            rows.append((lab, *(f"{c} ({pct(f)})" for c, f in zip(counts, fr)), str(sum(counts))))
    return Table(("shown \\ answered", *labels, "n"), tuple(rows))


def _study(doc: dict) -> list[Block]:
    s = doc["study"]
    out: list[Block] = [
        Heading(2, "3. Simulated user studies (scripted observers)"),
        Para(f"The paper's protocol with {s['participants']} virtual participants, {s['trial_seconds']:g} s "
             f"trials, discriminator windows of {s['window_seconds']:g} s (docs/studies.md). The observers are "
             "linear classifiers, not people."),
    ]
    for emb, r in s["per_embodiment"].items():
        a = r["analysis"]
        sim = a["simulation"]
        out.append(Heading(3, emb))
        mo = sim["mood_observer"]
        text = f"{sim['rollouts']} rollouts, {sim['falls']} falls."
        if mo:
            text += (f" Mood observer: {mo['windows']} windows of the scripted operator's train-split recordings, "
                     f"grouped cross-validated accuracy {pct(mo['cv_accuracy'])}.")
        for bid, m in sim["operator"].items():
            acc, eq = m["accuracy"], m["equivalence"]
            text += (f" Operator discriminator ({bid}): {acc['k']}/{acc['n']} held-out windows correct "
                     f"({pct(acc['p'])}, 95% CI {ci(acc['ci'])}); TOST +-{100 * eq['margin']:.0f} points "
                     f"p = {eq['p_value']:.3f} ({'equivalent to chance' if eq['equivalent'] else 'not shown equivalent'})"
                     + ("; strongest cues " + ", ".join(f"{n} {c:+.2f}" for n, c in m["top_cues"]) if m["top_cues"]
                        else "") + ".")
        out.append(Para(text))
        for bid, b in a["blocks"].items():
            acc = b["accuracy"]
            out.append(Heading(4, f"{emb}: block {bid} ({b['kind'].replace('_', ' ')})"))
            if not acc:
                out.append(Para("no responses"))
                continue
            k = b["kappa"]
            out.append(Para(f"{acc['k']}/{acc['n']} correct ({pct(acc['p'])}, 95% CI {ci(acc['ci'])}), chance "
                            f"{pct(b['chance'])}, exact binomial p = {acc['p_value']:.3f}; Cohen's kappa "
                            f"{k['kappa']:.2f}."))
            out.append(_confusion(b))
            if bid in r["confusion_plots"]:
                out.append(Image(r["confusion_plots"][bid], f"{emb} {bid} confusion matrix"))
        out.append(Para(f"Full study report: {r['report']}"))
    return out


def _videos(doc: dict) -> list[Block]:
    v = doc["videos"]
    if not v["files"] and not v["errors"]:
        return []
    out: list[Block] = [Heading(2, "4. Videos")]
    out += [Video(src, f"{emb}: the model replaying episode {v['episode']} (default mood), seed 0, {v['seconds']:g} s")
            for emb, src in v["files"].items()]
    out += [Para(f"{emb}: no video ({why}).") for emb, why in v["errors"].items()]
    return out


def blocks(doc: dict) -> list[Block]:
    """The whole report, in order."""
    skipped = "; ".join(f"{k} skipped: {v}" for k, v in doc["skipped_embodiments"].items())
    head: list[Block] = [
        Heading(1, "AutoOp demo report"),
        Para(f"Checkpoint: {doc['checkpoint']}. Embodiments: {', '.join(doc['embodiments'])}"
             + (f" ({skipped})" if skipped else "") + ". Every number below was computed in this run; the raw "
             "values are in demo.json."),
    ]
    return head + _timing(doc) + _collection(doc) + _evaluation(doc) + _study(doc) + _videos(doc)


def _md_cell(text: str) -> str:
    return text.replace("|", "\\|")


def to_markdown(bs: list[Block]) -> str:
    lines: list[str] = []
    for b in bs:
        if isinstance(b, Heading):
            lines += ["#" * b.level + " " + b.text, ""]
        elif isinstance(b, Para):
            lines += [b.text, ""]
        elif isinstance(b, Table):
            lines.append("| " + " | ".join(map(_md_cell, b.headers)) + " |")
            lines.append("|" + "---|" * len(b.headers))
            lines += ["| " + " | ".join(map(_md_cell, r)) + " |" for r in b.rows]
            lines.append("")
        elif isinstance(b, Image):
            lines += [f"![{b.alt}]({b.src})", ""]
        elif isinstance(b, Video):
            lines += [f"[{b.caption}]({b.src})", ""]
    return "\n".join(lines)


_STYLE = ("body{font-family:sans-serif;max-width:1200px;margin:2em auto;padding:0 1em}"
          "table{border-collapse:collapse;margin:1em 0}td,th{border:1px solid #ccc;padding:3px 8px;font-size:90%}"
          "th{background:#f0f0f0}img{max-width:100%;margin:0.5em 0}video{max-width:640px;display:block}")


def to_html(bs: list[Block]) -> str:
    e = html.escape
    parts = ["<!DOCTYPE html>", "<html><head><meta charset='utf-8'><title>AutoOp demo report</title>",
             f"<style>{_STYLE}</style></head><body>"]
    for b in bs:
        if isinstance(b, Heading):
            parts.append(f"<h{b.level}>{e(b.text)}</h{b.level}>")
        elif isinstance(b, Para):
            parts.append(f"<p>{e(b.text)}</p>")
        elif isinstance(b, Table):
            parts.append("<table><tr>" + "".join(f"<th>{e(h)}</th>" for h in b.headers) + "</tr>")
            parts += ["<tr>" + "".join(f"<td>{e(c)}</td>" for c in r) + "</tr>" for r in b.rows]
            parts.append("</table>")
        elif isinstance(b, Image):
            parts.append(f"<img src='{e(b.src)}' alt='{e(b.alt)}'>")
        elif isinstance(b, Video):
            parts.append(f"<figure><video src='{e(b.src)}' controls muted loop></video>"
                         f"<figcaption>{e(b.caption)}</figcaption></figure>")
    parts.append("</body></html>")
    return "\n".join(parts) + "\n"


def write_reports(doc: dict[str, Any], out: str | Path) -> Path:
    """``out/report.md`` and ``out/report.html`` from ``doc``; returns the HTML path."""
    out = Path(out)
    bs = blocks(doc)
    write_text(out / "report.md", to_markdown(bs))
    write_text(out / "report.html", to_html(bs))
    return out / "report.html"
