"""Fit a checkpoint's head calibration (:mod:`autoop.model.calibration`) on windows it did not train on.

Windows come from DAgger round files (``autoop data dagger``: best, the states the model itself visits,
labelled by the scripted operator) and from recorded datasets. Windows the checkpoint trained on are
refused or left out, since a head's probabilities on its own training windows are exactly what over-fits:

- a window file whose fingerprint is part of the checkpoint's ``data_fingerprint`` is refused;
- of a dataset the checkpoint trained on, only the episodes outside its training split (validation and
  test) are used; of any other dataset, every episode.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from autoop.data.human_only import human_only_episodes
from autoop.data.store import Dataset
from autoop.errors import AutoOpError
from autoop.model.calibration import HEADS, HeadCalibration, fit_calibration, head_logits, save_calibration
from autoop.model.checkpoint import load_checkpoint
from autoop.train.windows import WindowSet, concat_windows, data_fingerprint, dataset_windows
from interface import NUM_CHANNELS

#: Frames between the windows cut from a dataset (50 Hz): every 0.1 s, as a DAgger round's label windows.
DATASET_STRIDE: int = 5


@dataclass(frozen=True)
class CalibrationResult:
    """What :func:`calibrate_checkpoint` did.

    Attributes:
        path: the ``calibration.json`` written.
        calibration: the fitted calibration (its ``report`` holds the rates and log-likelihoods).
        windows_per_source: source description -> window count.
    """

    path: str
    calibration: HeadCalibration
    windows_per_source: dict[str, int]


def _dataset_windows(ds: Dataset, doc: dict[str, Any], trained: set[str], m: int, n: int
                     ) -> tuple[WindowSet, str]:
    human_only = set(human_only_episodes(ds))  # no operator commands to calibrate against
    episodes = [i for i in ds.usable if i not in human_only]  # episodes in quarantine are left out
    label = str(ds.root)
    if data_fingerprint(ds) in trained:
        split = (doc.get("extra") or {}).get("split") or {}
        if "train" not in split:
            raise AutoOpError(f"{ds.root}: the checkpoint trained on this dataset and does not record its split; "
                              "calibrate on other data")
        trained = {int(i) for i in split["train"]}
        episodes = [i for i in episodes if i not in trained]
        label += " (episodes outside the checkpoint's training split)"
    w = dataset_windows(ds, episodes, m, n, stride=DATASET_STRIDE)
    return w, label


def calibrate_checkpoint(checkpoint: str | Path, *, windows: Sequence[str | Path] = (),
                         datasets: Sequence[str | Path] = (), seed: int = 0,
                         heads: Sequence[str] = HEADS, mode_temperature: float | None = None) -> CalibrationResult:
    """Fit and write ``checkpoint/calibration.json`` (replacing one already there).

    Args:
        checkpoint: the run directory.
        windows: DAgger round files (``.npz``) the checkpoint did not train on.
        datasets: dataset directories (episodes the checkpoint trained on are left out).
        seed: seeds the diffusion noise of the heads' forward passes.
        heads: the heads to calibrate (:data:`autoop.model.calibration.HEADS`; the behavior head always).
        mode_temperature: hold the mode head's temperature (1: keep its ranking of states) and fit only its
            offsets; None fits both (:func:`~autoop.model.calibration.fit_calibration`).

    Raises:
        AutoOpError (or a subclass): no source, a source the checkpoint trained on, no window at all, a
            broken model (non-finite logits), an unreadable file.
    """
    from autoop.hri.dagger import file_fingerprint, load_windows

    if not windows and not datasets:
        raise AutoOpError("calibrate: give at least one --windows file or --data dataset")
    run_dir = Path(checkpoint)
    if run_dir.is_file():
        run_dir = run_dir.parent
    model, doc = load_checkpoint(run_dir, calibration=False)  # one there already is replaced
    if model.config.prior_heads:  # its heads are the prior's: a fit here would be read by nothing
        raise AutoOpError(f"{run_dir}: it reads its prior's heads (prior_heads): calibrate the prior's run and "
                          "copy it in again (`autoop defaults --checkpoint RUN --prior PRIOR_RUN`)")
    m, n = model.config.past_frames, model.config.future_frames
    trained = set(str(doc.get("data_fingerprint", "")).split("+"))
    sets: list[WindowSet] = []
    counts: dict[str, int] = {}
    sources: list[str] = []
    for f in windows:
        fp = file_fingerprint(f)
        if fp in trained:
            raise AutoOpError(f"{f}: the checkpoint trained on these windows (their fingerprint is in its "
                              "data_fingerprint); calibrate on a round it did not see")
        w = load_windows(f, m, n)
        sets.append(w)
        counts[str(f)] = len(w)
        sources.append(f"{f} {fp}")
    for d in datasets:
        w, label = _dataset_windows(Dataset.open(d), doc, trained, m, n)
        sets.append(w)
        counts[label] = len(w)
        sources.append(label)
    data = concat_windows(sets)
    if len(data) == 0:
        raise AutoOpError(f"calibrate: no window in {', '.join(counts) or 'the sources'} (episodes shorter than "
                          f"M + N = {m + n} frames?)")
    bl, ml = head_logits(model, data.human, data.past, data.mood, seed=seed)
    weighted = (model.behavior_weights.numpy(), model.mode_weights.numpy(), float(model.config.mode_switch_weight))
    try:
        cal = fit_calibration(bl, data.behavior, ml, data.mode, data.past[:, -1, NUM_CHANNELS] > 0.5, data.mood,
                              weights_sha256=str(doc["weights_sha256"]), weighted=weighted, sources=sources,
                              heads=tuple(heads), mode_temperature=mode_temperature)
    except ValueError as e:
        raise AutoOpError(f"{run_dir}: {e}") from None
    path = save_calibration(run_dir, cal)
    return CalibrationResult(str(path), cal, counts)


def calibration_lines(result: CalibrationResult) -> list[str]:
    """Human-readable summary: the fit and, per mood, the rates each read-out expects on the calibration
    windows (press: a behavior starts in the window; switch: its mode differs from the last frame sent)."""
    cal, rep = result.calibration, result.calibration.report or {}
    sources = ", ".join(f"{k}: {v}" for k, v in result.windows_per_source.items())
    lines = [f"{result.path}: fitted on {cal.windows} windows ({sources})",
             f"temperatures: behavior {cal.behavior_temperature:.3f}, mode "
             + (f"{cal.mode_temperature:.3f}" if cal.mode_temperature is not None else "not calibrated (as sample)"),
             (f"{'mood':<8} {'read-out':<22} {'press rate':>10} {'walk rate':>10} {'switch rate':>11} "
              f"{'behavior NLL':>12} {'mode NLL':>9}")]
    for mood, entry in [("all", rep), *(rep.get("per_mood") or {}).items()]:
        if "label" not in entry:
            continue
        lab = entry["label"]
        lines.append(f"{mood:<8} {'labels':<22} {lab['press_rate']:>10.4f} {lab['walk_rate']:>10.4f} "
                     f"{lab['switch_rate']:>11.4f}")
        for key, name in (("argmax_probabilities", "raw head"), ("sample_weights_divided", "sample (weights out)"),
                          ("calibrated", "calibrated")):
            if key in entry:
                r = entry[key]
                lines.append(f"{'':<8} {name:<22} {r['press_rate']:>10.4f} {r['walk_rate']:>10.4f} "
                             f"{r['switch_rate']:>11.4f} {r['behavior_nll']:>12.4f} {r['mode_nll']:>9.4f}")
    return lines
