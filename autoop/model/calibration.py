"""Calibration of the discrete heads: a temperature and per-class offsets fitted after training.

The behavior and mode heads are trained with class-weighted cross-entropy (and, for the mode, the switch
weight), and they over-fit: the behavior head's validation cross-entropy rises from about 0.8 at step 1000 to
1.1-1.2 at step 6000 (docs/model.md). Dividing the training weights out of its probabilities (the ``sample``
read-out) therefore gives a model that presses a tenth as often as its operator. A calibration is fitted
instead on windows the model did **not** train on, labelled by the operator: a held-out recording, or, best,
a DAgger round driven by the model itself (the states it really visits, ``autoop data dagger``).

Calibrated probabilities (``calibrated`` read-out, :class:`autoop.runtime.RuntimeConfig`):

- behavior: ``softmax(l / T_b + o_b + u[mood] e_none)`` over the classes the mood uses (the others stay at
  0): one offset per class, and one per mood on ``none`` (how often each mood presses at all);
- mode: ``softmax(l / T_m + o_m[mood, s])``, ``s`` the mode of the last frame sent (stand or walk), so the
  offsets of switching and of staying are fitted apart, per mood.

``T`` and ``o`` maximize the (unweighted) likelihood of the labels, with a small L2 pull of the offsets to 0
(a class that never occurs in the calibration windows keeps a finite offset). At the likelihood's optimum
in ``o`` each class's mean probability over the windows equals its frequency there: the calibrated heads
press and switch at the labels' rates on those windows by construction (up to the L2 term).

Stored as ``RUN/calibration.json`` next to the weights, bound to them by their SHA-256.
"""

from __future__ import annotations

import json
import math
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import torch

from autoop.atomic import write_json
from autoop.errors import CheckpointError
from interface import MODES, MOODS, NUM_BEHAVIOR_CLASSES

#: File of a checkpoint's calibration, in its run directory.
CALIBRATION_FILE: str = "calibration.json"
#: ``format`` key of :data:`CALIBRATION_FILE`.
CALIBRATION_FORMAT: str = "autoop-head-calibration"
CALIBRATION_VERSION: int = 1
#: L2 weight on the offsets in the fitted objective (mean negative log-likelihood per window + this x |o|^2).
OFFSET_L2: float = 1e-4
#: L2 weight on the per-mood offsets of ``none``: a mood's press rate rests on a few episodes of its own (a
#: 4-minute round held no press at all in one mood), so it is pulled toward the shared rate. With ~20 % of
#: the windows in a mood and presses in ~2 % of them, an offset the data put at 1.6 comes out at ~1.0, and
#: a mood without a single press gets ~0.85 (its rate cut to ~40 %, not to 0).
MOOD_OFFSET_L2: float = 1e-3
#: The heads a calibration can cover (``autoop calibrate --heads``).
HEADS: tuple[str, ...] = ("behavior", "mode")
_WALK: int = MODES.index("walk")
_STAND: int = MODES.index("stand")


@dataclass(frozen=True)
class HeadCalibration:
    """Temperatures and offsets of the two discrete heads (see the module docstring).

    Attributes:
        behavior_temperature: ``T_b > 0`` dividing the behavior logits.
        behavior_offsets: ``(16,)`` offsets added to the scaled behavior logits, class order of
            :data:`interface.BEHAVIOR_NAMES`.
        behavior_mood_offsets: ``(5,)`` offsets added to the ``none`` logit per mood (:data:`interface.MOODS`).
        mode_temperature: ``T_m > 0`` dividing the mode logits; None: the mode head is not calibrated (the
            ``calibrated`` read-out then draws the mode as ``sample`` does, class weights divided out).
        mode_offsets: ``(5, 2, 2)`` offsets ``[mood][sent mode][class]``, modes in :data:`interface.MODES`
            order; None with ``mode_temperature``.
        weights_sha256: the SHA-256 of the weights this was fitted for (a checkpoint's ``weights_sha256``).
        windows: how many windows it was fitted on.
        sources: what those windows were (file fingerprints, dataset paths).
        report: rates and log-likelihoods on the fitting windows, before and after (for the record).
    """

    behavior_temperature: float
    behavior_offsets: tuple[float, ...]
    behavior_mood_offsets: tuple[float, ...]
    mode_temperature: float | None
    mode_offsets: tuple[tuple[tuple[float, float], tuple[float, float]], ...] | None
    weights_sha256: str
    windows: int
    sources: tuple[str, ...] = ()
    report: dict[str, Any] | None = None

    def __post_init__(self) -> None:
        if (self.mode_temperature is None) != (self.mode_offsets is None):
            raise ValueError("calibration: mode_temperature and mode_offsets are given together or not at all")
        for name in ("behavior_temperature", "mode_temperature"):
            v = getattr(self, name)
            if v is None and name == "mode_temperature":
                continue
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not (math.isfinite(v) and v > 0):
                raise ValueError(f"calibration {name}: expected a positive finite number, got {v!r}")
        b = np.asarray(self.behavior_offsets, dtype=np.float64)
        if b.shape != (NUM_BEHAVIOR_CLASSES,) or not np.isfinite(b).all():
            raise ValueError(f"calibration behavior_offsets: expected {NUM_BEHAVIOR_CLASSES} finite numbers, "
                             f"got shape {b.shape}")
        u = np.asarray(self.behavior_mood_offsets, dtype=np.float64)
        if u.shape != (len(MOODS),) or not np.isfinite(u).all():
            raise ValueError(f"calibration behavior_mood_offsets: expected {len(MOODS)} finite numbers, got shape "
                             f"{u.shape}")
        m = np.zeros((len(MOODS), len(MODES), len(MODES))) if self.mode_offsets is None else \
            np.asarray(self.mode_offsets, dtype=np.float64)
        shape = (len(MOODS), len(MODES), len(MODES))
        if m.shape != shape or not np.isfinite(m).all():
            raise ValueError(f"calibration mode_offsets: expected a finite {'x'.join(map(str, shape))} table, "
                             f"got shape {m.shape}")
        if not isinstance(self.windows, int) or isinstance(self.windows, bool) or self.windows < 1:
            raise ValueError(f"calibration windows: expected a positive count, got {self.windows!r}")
        object.__setattr__(self, "behavior_offsets", tuple(float(x) for x in b))
        object.__setattr__(self, "behavior_mood_offsets", tuple(float(x) for x in u))
        if self.mode_offsets is not None:
            object.__setattr__(self, "mode_offsets", tuple(tuple(tuple(float(x) for x in r) for r in t) for t in m))
        object.__setattr__(self, "sources", tuple(str(s) for s in self.sources))

    # ------------------------------------------------------------------------------------ probabilities

    def behavior_probabilities(self, logits: np.ndarray, mood: str) -> np.ndarray | None:
        """Calibrated ``(16,)`` behavior probabilities of one window's logits in ``mood`` (non-finite logits,
        the classes the mood does not use, get 0); None when no logit is finite."""
        o = np.array(self.behavior_offsets)
        o[0] += self.behavior_mood_offsets[MOODS.index(mood)]
        return _softmax(np.asarray(logits, dtype=np.float64) / self.behavior_temperature, o)

    @property
    def calibrates_mode(self) -> bool:
        """Whether the mode head is calibrated too (else only the behavior head)."""
        return self.mode_temperature is not None

    def mode_probabilities(self, logits: np.ndarray, mood: str, sent_mode: str) -> np.ndarray | None:
        """Calibrated ``(2,)`` mode probabilities (:data:`interface.MODES` order) of one window's logits in
        ``mood``, the last frame sent being in ``sent_mode``; ValueError if the mode is not calibrated."""
        if self.mode_offsets is None or self.mode_temperature is None:
            raise ValueError("calibration: the mode head is not calibrated (fitted with --heads behavior)")
        row = np.asarray(self.mode_offsets[MOODS.index(mood)][MODES.index(sent_mode)])
        return _softmax(np.asarray(logits, dtype=np.float64) / self.mode_temperature, row)

    # ------------------------------------------------------------------------------------------- files

    def to_dict(self) -> dict[str, Any]:
        return {"format": CALIBRATION_FORMAT, "version": CALIBRATION_VERSION,
                "behavior_temperature": self.behavior_temperature,
                "behavior_offsets": list(self.behavior_offsets),
                "behavior_mood_offsets": list(self.behavior_mood_offsets), "mode_temperature": self.mode_temperature,
                "mode_offsets": None if self.mode_offsets is None else [[list(r) for r in t] for t in self.mode_offsets],
                "weights_sha256": self.weights_sha256,
                "windows": self.windows, "sources": list(self.sources), "report": self.report}

    @classmethod
    def from_dict(cls, doc: Any, where: str | Path) -> HeadCalibration:
        """Parse :meth:`to_dict`'s output; :class:`CheckpointError` naming ``where`` and the fault."""
        if not isinstance(doc, dict):
            raise CheckpointError(where, "a calibration must be a JSON object")
        if doc.get("format") != CALIBRATION_FORMAT or doc.get("version") != CALIBRATION_VERSION:
            raise CheckpointError(where, f"not a head calibration of version {CALIBRATION_VERSION} "
                                         f"(format {doc.get('format')!r}, version {doc.get('version')!r})")
        keys = ("behavior_temperature", "behavior_offsets", "behavior_mood_offsets", "mode_temperature",
                "mode_offsets", "weights_sha256", "windows")
        missing = [k for k in keys if k not in doc]
        if missing:
            raise CheckpointError(where, f"missing key(s) {', '.join(missing)}")
        try:
            return cls(doc["behavior_temperature"], tuple(doc["behavior_offsets"]),
                       tuple(doc["behavior_mood_offsets"]), doc["mode_temperature"],
                       None if doc["mode_offsets"] is None else tuple(tuple(tuple(r) for r in t)
                                                                      for t in doc["mode_offsets"]),
                       str(doc["weights_sha256"]),
                       doc["windows"], tuple(doc.get("sources") or ()), doc.get("report"))
        except (TypeError, ValueError) as e:
            raise CheckpointError(where, str(e)) from None


def mode_read_weights(class_weights: np.ndarray, sent_mode: str, switch_weight: float) -> np.ndarray:
    """The training weight of each mode class (:data:`interface.MODES` order) for a window whose last sent
    frame is in ``sent_mode``: its class weight, times ``switch_weight`` for the class that would switch
    (``ModelConfig.mode_switch_weight``). The ``sample`` read-out divides these out of the head's
    probabilities."""
    return np.where(np.array(MODES) == sent_mode, 1.0, switch_weight) * np.asarray(class_weights, dtype=np.float64)


def probabilities(logits: np.ndarray, weights: np.ndarray | None = None) -> np.ndarray | None:
    """Class probabilities of a head's logits (non-finite ones count as -inf), corrected for its training
    class weights when given (``p_c ~ q_c / w_c``: the ``sample`` read-out); None when no logit is finite."""
    offsets = np.zeros(np.shape(logits)) if weights is None else -np.log(np.asarray(weights, dtype=np.float64))
    return _softmax(np.asarray(logits, dtype=np.float64), offsets)


def _softmax(scaled: np.ndarray, offsets: np.ndarray) -> np.ndarray | None:
    z = np.where(np.isfinite(scaled), scaled + offsets, -np.inf)
    if not np.isfinite(z).any():
        return None
    p = np.exp(z - z.max())
    return p / p.sum()


# ----------------------------------------------------------------------------------------------- fitting


def _fit(logits: np.ndarray, labels: np.ndarray, offsets_shape: tuple[int, ...], pick, l2: torch.Tensor | float,
         steps: int = 300, temperature: float | None = None) -> tuple[float, np.ndarray]:
    """Maximum-likelihood temperature and offsets of one head: ``pick(offsets)`` gives each window's
    ``(S, C)`` offsets; logits may hold -inf for classes a window cannot take. A given ``temperature`` is held
    (only the offsets are fitted)."""
    logits_t = torch.as_tensor(logits, dtype=torch.float64)
    mask = torch.isfinite(logits_t)
    base = torch.where(mask, logits_t, torch.zeros((), dtype=torch.float64))
    y = torch.as_tensor(labels, dtype=torch.int64)
    log_t = torch.tensor(0.0 if temperature is None else math.log(temperature), dtype=torch.float64,
                         requires_grad=temperature is None)
    offsets = torch.zeros(offsets_shape, dtype=torch.float64, requires_grad=True)
    opt = torch.optim.LBFGS([log_t, offsets] if temperature is None else [offsets], lr=0.5, max_iter=steps, line_search_fn="strong_wolfe")
    neg = torch.tensor(-1e9, dtype=torch.float64)

    def objective() -> torch.Tensor:
        opt.zero_grad()
        z = torch.where(mask, base * torch.exp(-log_t) + pick(offsets), neg)
        loss = torch.nn.functional.cross_entropy(z, y) + (l2 * offsets ** 2).sum()
        loss.backward()
        return loss

    opt.step(objective)
    t = float(torch.exp(log_t.detach()))
    o = offsets.detach().numpy()
    if not (math.isfinite(t) and np.isfinite(o).all()):
        raise ValueError("calibration: the fit did not converge (non-finite temperature or offsets)")
    return t, o


def _mean_nll(p: np.ndarray, labels: np.ndarray) -> float:
    return float(-np.mean(np.log(np.clip(p[np.arange(len(labels)), labels], 1e-12, None))))


def _readout(rows: Sequence[np.ndarray | None], n: int) -> np.ndarray:
    return np.stack([np.full(n, 1.0 / n) if p is None else p for p in rows])


def fit_calibration(behavior_logits: np.ndarray, behavior: np.ndarray, mode_logits: np.ndarray,
                    mode: np.ndarray, sent_walk: np.ndarray, mood: np.ndarray, *, weights_sha256: str,
                    weighted: tuple[np.ndarray, np.ndarray, float] | None = None,
                    sources: Sequence[str] = (), heads: Sequence[str] = HEADS,
                    mode_temperature: float | None = None) -> HeadCalibration:
    """Fit a :class:`HeadCalibration` on labelled windows.

    Args:
        behavior_logits: ``(S, 16)`` the behavior head's (mood-masked: -inf) logits.
        behavior: ``(S,)`` int label (0 = none).
        mode_logits: ``(S, 2)`` the mode head's logits.
        mode: ``(S,)`` int mode label (:data:`interface.MODES` order).
        sent_walk: ``(S,)`` bool, the last past frame was in walk mode.
        mood: ``(S,)`` int mood index (:data:`interface.MOODS`). A mood without windows keeps offsets 0.
        weights_sha256: the checkpoint's weights hash.
        weighted: the model's ``(behavior_weights, mode_weights, switch_weight)``, to report the ``sample``
            read-out (training weights divided out) beside the calibrated one; None skips it.
        sources: what the windows are, for the record.
        heads: which heads to calibrate, of :data:`HEADS`; the behavior head always. Without ``"mode"`` the
            ``calibrated`` read-out draws the mode as ``sample`` does (the report's calibrated mode rates are
            then those of ``weighted``, or of the raw head without it).
        mode_temperature: hold the mode head's temperature at this value and fit its offsets alone (None:
            fit both). 1 keeps the head's ranking of states: the offsets move each (mood, mode sent) cell's
            switch rate to the labels' and the head still decides *where* to switch. A free temperature on
            windows where the head is often confidently wrong comes out near 9 and makes the mode a
            per-mood Markov chain (docs/model.md).

    Raises:
        ValueError: shapes that disagree, non-finite mode logits, labels out of range, a label the mood's
            mask excludes, or no window.
    """
    bl = np.asarray(behavior_logits, dtype=np.float64)
    ml = np.asarray(mode_logits, dtype=np.float64)
    yb = np.asarray(behavior, dtype=np.int64).reshape(-1)
    ym = np.asarray(mode, dtype=np.int64).reshape(-1)
    walk = np.asarray(sent_walk, dtype=bool).reshape(-1)
    md = np.asarray(mood, dtype=np.int64).reshape(-1)
    s = len(yb)
    if s == 0:
        raise ValueError("calibration: no windows to fit on")
    if (bl.shape != (s, NUM_BEHAVIOR_CLASSES) or ml.shape != (s, len(MODES)) or len(ym) != s or len(walk) != s
            or len(md) != s):
        raise ValueError(f"calibration: shapes disagree (behavior logits {bl.shape}, mode logits {ml.shape}, "
                         f"{s} behavior labels, {len(ym)} mode labels, {len(walk)} sent modes, {len(md)} moods)")
    if not np.isfinite(ml).all() or np.isnan(bl).any() or np.isposinf(bl).any():
        raise ValueError("calibration: the heads' logits hold NaN or +inf (a broken model)")
    if (yb.min() < 0 or yb.max() >= NUM_BEHAVIOR_CLASSES or ym.min() < 0 or ym.max() >= len(MODES)
            or md.min() < 0 or md.max() >= len(MOODS)):
        raise ValueError("calibration: a label or mood index is out of range")
    if "behavior" not in heads or any(h not in HEADS for h in heads):
        raise ValueError(f"calibration heads: expected the behavior head and optionally the mode head, got "
                         f"{', '.join(heads) or 'none'}")
    if mode_temperature is not None and not (math.isfinite(mode_temperature) and mode_temperature > 0):
        raise ValueError(f"calibration: mode_temperature must be a positive number, got {mode_temperature}")
    if mode_temperature is not None and "mode" not in heads:
        raise ValueError("calibration: mode_temperature is given but the mode head is not calibrated")
    if not np.isfinite(bl[np.arange(s), yb]).all():
        bad = int(np.flatnonzero(~np.isfinite(bl[np.arange(s), yb]))[0])
        raise ValueError(f"calibration: window {bad}'s behavior label {int(yb[bad])} is masked out for its mood")
    sent = np.where(walk, _WALK, _STAND)
    md_t, sent_t = torch.as_tensor(md), torch.as_tensor(sent)
    none = torch.zeros(NUM_BEHAVIOR_CLASSES, dtype=torch.float64)
    none[0] = 1.0
    n_b = NUM_BEHAVIOR_CLASSES
    # behavior: offsets[:16] per class, offsets[16:] per mood on 'none'
    l2 = torch.tensor([OFFSET_L2] * n_b + [MOOD_OFFSET_L2] * len(MOODS), dtype=torch.float64)
    tb, ob = _fit(bl, yb, (n_b + len(MOODS),), lambda o: o[:n_b][None, :] + o[n_b:][md_t][:, None] * none, l2)
    tm: float | None = None
    om_t: tuple | None = None
    if "mode" in heads:
        tm, om = _fit(ml, ym, (len(MOODS), len(MODES), len(MODES)), lambda o: o[md_t, sent_t], OFFSET_L2,
                      temperature=mode_temperature)
        om_t = tuple(_table(t) for t in om)
    cal = HeadCalibration(tb, tuple(ob[:n_b]), tuple(ob[n_b:]), tm, om_t, weights_sha256, s, tuple(sources))
    names = [MOODS[k] for k in md]
    pb = _readout([cal.behavior_probabilities(x, n) for x, n in zip(bl, names, strict=True)], n_b)
    read = {"argmax_probabilities": (_readout([probabilities(x) for x in bl], n_b),
                                     _readout([probabilities(x) for x in ml], len(MODES)))}
    if weighted is not None:  # the runtime's sample read-out, window by window
        wb, wm, sw = weighted
        read["sample_weights_divided"] = (
            _readout([probabilities(x, wb) for x in bl], n_b),
            _readout([probabilities(x, mode_read_weights(wm, MODES[k], sw)) for x, k in zip(ml, sent, strict=True)],
                     len(MODES)))
    if cal.calibrates_mode:
        pm = _readout([cal.mode_probabilities(x, n, MODES[k]) for x, n, k in zip(ml, names, sent, strict=True)],
                      len(MODES))
    else:
        pm = read.get("sample_weights_divided", read["argmax_probabilities"])[1]
    read["calibrated"] = (pb, pm)
    report: dict[str, Any] = {"per_mood": {}}
    for k, name in [(-1, "all"), *enumerate(MOODS)]:
        rows = np.ones(s, dtype=bool) if k < 0 else md == k
        if not rows.any():
            continue
        entry = {"windows": int(rows.sum()), "label": {"press_rate": float(np.mean(yb[rows] != 0)),
                                                        "walk_rate": float(np.mean(ym[rows] == _WALK)),
                                                        "switch_rate": float(np.mean(ym[rows] != sent[rows]))}}
        for key, (qb_, qm_) in read.items():
            entry[key] = _rates(qb_[rows], qm_[rows], sent[rows], yb[rows], ym[rows])
        if k < 0:
            report.update(entry)
        else:
            report["per_mood"][name] = entry
    return HeadCalibration(tb, cal.behavior_offsets, cal.behavior_mood_offsets, tm, cal.mode_offsets,
                           weights_sha256, s, tuple(sources), report)


def _table(table: np.ndarray) -> tuple[tuple[float, ...], ...]:
    """A 2-D array as a tuple of row tuples."""
    return tuple(tuple(float(x) for x in row) for row in table)


def _rates(pb: np.ndarray, pm: np.ndarray, sent: np.ndarray, yb: np.ndarray, ym: np.ndarray) -> dict[str, float]:
    """Expected press, walk and switch rates of a read-out's probabilities, and its mean log-likelihoods."""
    p_switch = pm[np.arange(len(sent)), 1 - sent] if len(MODES) == 2 else np.zeros(len(sent))
    return {"press_rate": float(np.mean(1.0 - pb[:, 0])), "walk_rate": float(np.mean(pm[:, _WALK])),
            "switch_rate": float(np.mean(p_switch)), "behavior_nll": _mean_nll(pb, yb),
            "mode_nll": _mean_nll(pm, ym)}


# ------------------------------------------------------------------------------------------ the model side


def head_logits(model: Any, human: np.ndarray, past: np.ndarray, mood: np.ndarray, *, seed: int = 0,
                batch_size: int = 512) -> tuple[np.ndarray, np.ndarray]:
    """The ``(S, 16)`` behavior and ``(S, 2)`` mode logits a :class:`~autoop.model.CommandModel` gives windows
    (raw ``human (S, M, 8)``, ``past (S, M, 11)``, ``mood (S,)``), as the runtime gets them: the last
    denoising step of one sample each, noise from a generator seeded by ``seed``."""
    model.eval()
    gen = torch.Generator().manual_seed(int(seed))
    outs_b, outs_m = [], []
    for lo in range(0, len(mood), batch_size):
        pred = model.predict(torch.as_tensor(human[lo:lo + batch_size], dtype=torch.float32),
                             torch.as_tensor(past[lo:lo + batch_size], dtype=torch.float32),
                             torch.as_tensor(mood[lo:lo + batch_size], dtype=torch.int64), generator=gen)
        outs_b.append(pred.behavior_logits.double().numpy())
        outs_m.append(pred.mode_logits.double().numpy())
    if not outs_b:
        return np.zeros((0, NUM_BEHAVIOR_CLASSES)), np.zeros((0, len(MODES)))
    return np.concatenate(outs_b), np.concatenate(outs_m)


def save_calibration(run_dir: str | Path, calibration: HeadCalibration) -> Path:
    """Write ``run_dir/calibration.json`` (atomically); returns its path."""
    path = Path(run_dir) / CALIBRATION_FILE
    write_json(path, calibration.to_dict())
    return path


def load_calibration(run_dir: str | Path, weights_sha256: str) -> HeadCalibration | None:
    """The calibration in ``run_dir`` (None if it has none); :class:`CheckpointError` if it is unreadable,
    malformed, or was fitted for other weights."""
    path = Path(run_dir) / CALIBRATION_FILE
    if not path.exists():
        return None
    try:
        doc = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as e:
        raise CheckpointError(path, f"not readable JSON ({e})") from None
    cal = HeadCalibration.from_dict(doc, path)
    if cal.weights_sha256 != weights_sha256:
        raise CheckpointError(path, "fitted for other weights (its weights_sha256 differs from config.json's); "
                                    "fit it again with `autoop calibrate`")
    return cal
