"""The discrete heads' calibration (autoop/model/calibration.py, autoop calibrate, --discrete calibrated)."""

from __future__ import annotations

import json

import numpy as np
import pytest
import torch

from autoop.cli.main import main
from autoop.errors import AutoOpError, CheckpointError
from autoop.hri.dagger import save_windows
from autoop.model import load_checkpoint, save_checkpoint
from autoop.model.calibration import CALIBRATION_FILE, HeadCalibration, fit_calibration, load_calibration
from autoop.runtime import RuntimeConfig, StreamingPredictor
from autoop.train.calibrate import calibrate_checkpoint
from interface import MODES, MOODS, NUM_BEHAVIOR_CLASSES, behavior_id, mood_behavior_mask, quat_from_yaw
from interface.timing import DT
from model_factories import make_arrays, make_model, one_thread  # noqa: F401  (fixture)

WALK, STAND = MODES.index("walk"), MODES.index("stand")
ZERO_MODE = tuple(((0.0, 0.0), (0.0, 0.0)) for _ in MOODS)


def _synthetic(seed: int, s: int = 6000):
    """Windows whose true head probabilities are known: true logits z, labels drawn from softmax(z); the
    "model" reports over-confident, shifted logits 3 z + shift (a head that over-fits and was trained with
    class weights)."""
    rng = np.random.default_rng(seed)
    mask = np.asarray(mood_behavior_mask("default"), dtype=bool)
    z = rng.normal(0.0, 1.0, size=(s, NUM_BEHAVIOR_CLASSES))
    z[:, 0] += 3.5  # 'none' dominates, as in the recordings
    z = np.where(mask, z, -np.inf)
    p = np.exp(z - z.max(axis=1, keepdims=True))
    p /= p.sum(axis=1, keepdims=True)
    yb = np.array([rng.choice(NUM_BEHAVIOR_CLASSES, p=row) for row in p])
    shift = np.where(np.arange(NUM_BEHAVIOR_CLASSES) == 0, 2.0, -1.0)
    bl = 3.0 * z + shift
    # mode: p(switch) 0.05 from stand, 0.02 from walk; the head's logits say 'keep' far too strongly
    walk = rng.random(s) < 0.5
    switch = rng.random(s) < np.where(walk, 0.02, 0.05)
    ym = np.where(walk != switch, WALK, STAND)
    ml = np.zeros((s, 2))
    ml[np.arange(s), np.where(walk, WALK, STAND)] = 6.0 + rng.normal(0, 0.3, s)
    return bl, yb, ml, ym, walk, np.zeros(s, dtype=np.int64)


def test_the_fit_matches_the_labels_rates_and_beats_the_raw_head():
    bl, yb, ml, ym, walk, mood = _synthetic(0)
    cal = fit_calibration(bl, yb, ml, ym, walk, mood, weights_sha256="x")
    rep = cal.report
    assert rep["label"]["press_rate"] == pytest.approx(np.mean(yb != 0))
    # ML offsets: each class's mean probability equals its frequency (press and switch rates by construction)
    assert rep["calibrated"]["press_rate"] == pytest.approx(rep["label"]["press_rate"], abs=0.004)
    assert rep["calibrated"]["switch_rate"] == pytest.approx(rep["label"]["switch_rate"], abs=0.004)
    assert rep["argmax_probabilities"]["press_rate"] < 0.5 * rep["label"]["press_rate"]  # the raw head under-presses
    assert rep["calibrated"]["behavior_nll"] < rep["argmax_probabilities"]["behavior_nll"]
    assert rep["calibrated"]["mode_nll"] < rep["argmax_probabilities"]["mode_nll"]
    assert cal.behavior_temperature == pytest.approx(3.0, rel=0.15)  # undoes the over-confidence
    # switching from stand and from walk are fitted apart
    for sent, rate in ((STAND, 0.05), (WALK, 0.02)):
        rows = np.where(walk, WALK, STAND) == sent
        p_switch = np.mean([cal.mode_probabilities(x, "default", MODES[sent])[1 - sent] for x in ml[rows]])
        assert p_switch == pytest.approx(np.mean(ym[rows] != sent), abs=0.006)
        assert abs(p_switch - rate) < 0.015
    # classes the mood does not use stay impossible
    p = cal.behavior_probabilities(bl[0], "default")
    assert p.sum() == pytest.approx(1.0) and (p[~np.asarray(mood_behavior_mask("default"), dtype=bool)] == 0).all()


def test_bad_fitting_input_is_refused_with_what_is_wrong():
    bl, yb, ml, ym, walk, mood = _synthetic(1, 200)
    with pytest.raises(ValueError, match="no windows"):
        fit_calibration(bl[:0], yb[:0], ml[:0], ym[:0], walk[:0], mood[:0], weights_sha256="x")
    with pytest.raises(ValueError, match="shapes disagree"):
        fit_calibration(bl, yb[:-1], ml, ym, walk, mood, weights_sha256="x")
    with pytest.raises(ValueError, match="mood index is out of range"):
        fit_calibration(bl, yb, ml, ym, walk, mood + 7, weights_sha256="x")
    nan = ml.copy()
    nan[3, 0] = np.nan
    with pytest.raises(ValueError, match="NaN"):
        fit_calibration(bl, yb, nan, ym, walk, mood, weights_sha256="x")
    masked = yb.copy()
    masked[5] = int(np.flatnonzero(~np.asarray(mood_behavior_mask("default"), dtype=bool))[0])
    with pytest.raises(ValueError, match=r"window 5.*masked"):
        fit_calibration(bl, masked, ml, ym, walk, mood, weights_sha256="x")
    for bad in (0.0, -1.0, float("nan"), True):
        with pytest.raises(ValueError, match="temperature"):
            HeadCalibration(bad, (0.0,) * NUM_BEHAVIOR_CLASSES, (0.0,) * 5, 1.0, ZERO_MODE, "x", 1)
    with pytest.raises(ValueError, match="behavior_offsets"):
        HeadCalibration(1.0, (0.0,) * 3, (0.0,) * 5, 1.0, ZERO_MODE, "x", 1)
    with pytest.raises(ValueError, match="mode_offsets"):
        HeadCalibration(1.0, (0.0,) * NUM_BEHAVIOR_CLASSES, (0.0,) * 5, 1.0, ((0, 0), (0, 0)), "x", 1)


def _tiny_run(tmp_path, name="run"):
    model = make_model(seed=2)
    run = tmp_path / name
    save_checkpoint(run, model, extra={"data_fingerprint": "sha256:abc", "seed": 0, "steps": 1})
    return run


def _window_file(path, seed: int, s: int = 400, press_every: int = 10):
    a = make_arrays(seed, s)
    nod = behavior_id("nod")
    behavior = np.where(np.arange(s) % press_every == 0, nod, 0).astype(np.int64)
    arrays = {**a, "behavior": behavior, "mode": np.full(s, STAND, dtype=np.int64),
              "mood": np.zeros(s, dtype=np.int64), "episode": np.zeros(s, dtype=np.int64),
              "start": np.arange(s, dtype=np.int64)}
    arrays["past"][:, -1, 10] = 0.0  # stand sent
    save_windows(path, arrays, {"test": True})
    return path


def test_calibrate_writes_a_file_bound_to_the_weights(tmp_path):
    run = _tiny_run(tmp_path)
    f = _window_file(tmp_path / "round.npz", 3)
    result = calibrate_checkpoint(run, windows=[f], seed=1)
    assert (run / CALIBRATION_FILE).is_file() and result.windows_per_source == {str(f): 400}
    assert result.calibration.report["calibrated"]["press_rate"] == pytest.approx(0.1, abs=0.01)
    model, doc = load_checkpoint(run)
    assert model.calibration == load_calibration(run, doc["weights_sha256"])
    assert model.calibration.weights_sha256 == doc["weights_sha256"]
    # a calibration of other weights, or a broken file, is refused by name
    text = (run / CALIBRATION_FILE).read_text()
    (run / CALIBRATION_FILE).write_text(text.replace(doc["weights_sha256"], "0" * 64))
    with pytest.raises(CheckpointError, match=r"calibration\.json: fitted for other weights"):
        load_checkpoint(run)
    (run / CALIBRATION_FILE).write_text(text[: len(text) // 2])
    with pytest.raises(CheckpointError, match=r"calibration\.json: not readable JSON"):
        load_checkpoint(run)
    d = json.loads(text)
    d["mode_offsets"][2] = [[0.0, float("nan")], [0.0, 0.0]]
    (run / CALIBRATION_FILE).write_text(json.dumps(d))
    with pytest.raises(CheckpointError, match="mode_offsets"):
        load_checkpoint(run)
    # new weights in the run remove the stale calibration
    save_checkpoint(run, make_model(seed=5), extra={"data_fingerprint": "sha256:abc", "seed": 0, "steps": 2})
    assert not (run / CALIBRATION_FILE).exists() and load_checkpoint(run)[0].calibration is None


def test_windows_the_checkpoint_trained_on_are_refused(tmp_path):
    from autoop.hri.dagger import file_fingerprint

    f = _window_file(tmp_path / "round.npz", 4)
    model = make_model(seed=2)
    run = tmp_path / "run"
    save_checkpoint(run, model, extra={"data_fingerprint": f"sha256:abc+{file_fingerprint(f)}", "seed": 0,
                                       "steps": 1})
    with pytest.raises(AutoOpError, match="trained on these windows"):
        calibrate_checkpoint(run, windows=[f])
    with pytest.raises(AutoOpError, match="at least one"):
        calibrate_checkpoint(run)


def _presses(model, discrete: str, seed: int = 0, ticks: int = 3000) -> int:
    human = np.concatenate([[1.5, 0.0, 1.7], quat_from_yaw(np.pi)])
    robot = np.concatenate([[0.0, 0.0, 0.3], quat_from_yaw(0.0)])
    p = StreamingPredictor(model, "default", RuntimeConfig(discrete=discrete, seed=seed))
    return sum(f.behavior is not None for f in (p.step(i * DT, robot, human) for i in range(ticks)))


def test_the_calibrated_read_out_draws_from_the_calibration(tmp_path):
    model = make_model(seed=2).eval()
    with pytest.raises(ValueError, match=r"no calibration\.json"):
        StreamingPredictor(model, "default", RuntimeConfig(discrete="calibrated"))
    mask = np.asarray(mood_behavior_mask("default"), dtype=bool)
    nod = behavior_id("nod")

    def offsets(p_nod: float) -> tuple[float, ...]:
        # a calibration that ignores the head (temperature huge) and presses nod with probability p_nod
        o = np.full(NUM_BEHAVIOR_CLASSES, -40.0)
        o[0], o[nod] = 0.0, float(np.log(p_nod / (1 - p_nod)))
        return tuple(np.where(mask, o, 0.0))

    for p_nod, lo, hi in ((1e-9, 0, 0), (0.3, 4, 60)):
        model.calibration = HeadCalibration(1e6, offsets(p_nod), (0.0,) * 5, 1e6, ZERO_MODE, "x", 1)
        n = _presses(model, "calibrated")
        assert lo <= n <= hi, (p_nod, n)
    # 120 plans of 0.5 s at p 0.3, each press debounced for its clip: presses repeat with the seed
    assert _presses(model, "calibrated", 0) == _presses(model, "calibrated", 0)


def test_cli_calibrate(tmp_path, capsys):
    run = _tiny_run(tmp_path)
    f = _window_file(tmp_path / "round.npz", 5)
    assert main(["calibrate", "--checkpoint", str(run), "--windows", str(f)]) == 0
    out = capsys.readouterr().out
    assert "fitted on 400 windows" in out and "calibrated" in out and "labels" in out
    assert main(["calibrate", "--checkpoint", str(run), "--windows", str(f), "--json"]) == 0
    doc = json.loads(capsys.readouterr().out)
    assert doc["windows"] == 400 and len(doc["behavior_offsets"]) == NUM_BEHAVIOR_CLASSES
    assert main(["calibrate", "--checkpoint", str(run), "--windows", str(f), "--mode-temperature", "1", "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["mode_temperature"] == 1.0
    for bad_t in ("0", "-1", "nan"):
        assert main(["calibrate", "--checkpoint", str(run), "--windows", str(f), "--mode-temperature", bad_t]) == 2
        assert "--mode-temperature" in capsys.readouterr().err
    assert main(["calibrate", "--checkpoint", str(run), "--windows", str(f), "--heads", "behavior",
                 "--mode-temperature", "1"]) == 2
    assert "mode head is not calibrated" in capsys.readouterr().err
    assert main(["calibrate", "--checkpoint", str(run)]) == 2
    assert "at least one --windows" in capsys.readouterr().err
    bad = tmp_path / "bad.npz"
    bad.write_bytes(b"not a zip")
    assert main(["calibrate", "--checkpoint", str(run), "--windows", str(bad)]) == 2
    assert "bad.npz" in capsys.readouterr().err


def test_moods_get_their_own_press_and_switch_rates():
    # the same head output in two moods whose operators press and switch at different rates
    rng = np.random.default_rng(7)
    s = 8000
    mood = rng.integers(0, 2, size=s)  # default (0) and happy (1)
    mask = np.asarray(mood_behavior_mask("default"), dtype=bool) & np.asarray(mood_behavior_mask("happy"), bool)
    bl = np.where(mask, rng.normal(0, 0.1, size=(s, NUM_BEHAVIOR_CLASSES)), -np.inf)
    bl[:, 0] += 3.0
    allowed = np.flatnonzero(mask[1:]) + 1
    press = rng.random(s) < np.where(mood == 0, 0.04, 0.01)
    yb = np.where(press, rng.choice(allowed, size=s), 0)
    walk = rng.random(s) < 0.5
    switch = rng.random(s) < np.where(mood == 0, 0.10, 0.02)
    ym = np.where(walk != switch, WALK, STAND)
    ml = np.zeros((s, 2))
    cal = fit_calibration(bl, yb, ml, ym, walk, mood, weights_sha256="x")
    for k, name in enumerate(("default", "happy")):
        entry = cal.report["per_mood"][name]
        # pulled toward the moods' shared rate (MOOD_OFFSET_L2), but most of the way to its own
        pooled, own = cal.report["label"]["press_rate"], entry["label"]["press_rate"]
        assert abs(entry["calibrated"]["press_rate"] - own) < 0.5 * abs(pooled - own)
        assert entry["calibrated"]["switch_rate"] == pytest.approx(entry["label"]["switch_rate"], abs=0.01)
        p = cal.behavior_probabilities(bl[0], name)
        assert 1 - p[0] == pytest.approx((0.04, 0.01)[k], rel=0.4)
    assert set(cal.report["per_mood"]) == {"default", "happy"}  # moods without windows are not reported


def test_a_held_mode_temperature_keeps_the_heads_ranking_and_still_matches_the_switch_rates():
    """Windows where the head knows *where* switches come (its switch margin tracks the true log-odds) but is
    also often confidently wrong: a free temperature flattens the head toward a per-cell constant rate; held
    at 1, the offsets alone bring each cell's switch rate to the labels' and the ranking of windows stays."""
    rng = np.random.default_rng(11)
    s = 8000
    walk = rng.random(s) < 0.5
    sent = np.where(walk, WALK, STAND)
    x = rng.normal(0.0, 1.5, s)  # the state's true switch log-odds, minus 3
    switch = rng.random(s) < 1.0 / (1.0 + np.exp(-(x - 3.0)))
    ym = np.where(switch, 1 - sent, sent)
    margin = np.where(rng.random(s) < 0.3, rng.normal(0.0, 8.0, s), x - 6.0)  # 30 % confidently wrong
    ml = np.zeros((s, 2))
    ml[np.arange(s), 1 - sent] = margin
    bl, yb = _synthetic(3, s)[:2]
    free = fit_calibration(bl, yb, ml, ym, walk, np.zeros(s, dtype=np.int64), weights_sha256="x")
    held = fit_calibration(bl, yb, ml, ym, walk, np.zeros(s, dtype=np.int64), weights_sha256="x",
                           mode_temperature=1.0)
    assert held.mode_temperature == 1.0 and free.mode_temperature > 2.0
    assert held.report["calibrated"]["switch_rate"] == pytest.approx(held.report["label"]["switch_rate"], abs=0.004)
    p_held = np.array([held.mode_probabilities(m, "default", MODES[k])[1 - k] for m, k in zip(ml, sent)])
    p_free = np.array([free.mode_probabilities(m, "default", MODES[k])[1 - k] for m, k in zip(ml, sent)])
    for k in (WALK, STAND):  # within a cell the held read-out is a monotone map of the raw margin
        rows = np.flatnonzero(sent == k)
        order = rows[np.argsort(margin[rows])]
        assert (np.diff(p_held[order]) >= -1e-12).all()
    # the held read-out keeps the head's contrast between windows (log-odds spread = the margin's); the free
    # fit divides it by its temperature, toward one switch rate for all windows of a cell
    def spread(p):
        return np.std(np.log(p / (1 - p))[sent == STAND])

    assert spread(p_held) == pytest.approx(np.std(margin[sent == STAND]), rel=1e-6)
    assert spread(p_free) < 0.5 * spread(p_held)
    with pytest.raises(ValueError, match="mode_temperature must be a positive number"):
        fit_calibration(bl, yb, ml, ym, walk, np.zeros(s, dtype=np.int64), weights_sha256="x", mode_temperature=0.0)
    with pytest.raises(ValueError, match="mode head is not calibrated"):
        fit_calibration(bl, yb, ml, ym, walk, np.zeros(s, dtype=np.int64), weights_sha256="x",
                        heads=("behavior",), mode_temperature=1.0)


def test_a_behavior_only_calibration_leaves_the_mode_to_the_sample_read_out(tmp_path):
    bl, yb, ml, ym, walk, mood = _synthetic(2, 2000)
    cal = fit_calibration(bl, yb, ml, ym, walk, mood, weights_sha256="x", heads=("behavior",))
    assert not cal.calibrates_mode and cal.mode_offsets is None
    assert cal.report["calibrated"]["press_rate"] == pytest.approx(cal.report["label"]["press_rate"], abs=0.005)
    assert HeadCalibration.from_dict(cal.to_dict(), "x") == cal
    with pytest.raises(ValueError, match="not calibrated"):
        cal.mode_probabilities(ml[0], "default", "walk")
    with pytest.raises(ValueError, match="heads"):
        fit_calibration(bl, yb, ml, ym, walk, mood, weights_sha256="x", heads=("mode",))
    # the runtime then draws the mode exactly as --discrete sample does (same stream, same probabilities)
    model = make_model(seed=3).eval()
    model.calibration = HeadCalibration(1.0, (40.0,) + (0.0,) * (NUM_BEHAVIOR_CLASSES - 1), (0.0,) * 5, None,
                                        None, "x", 1)
    human = np.concatenate([[1.5, 0.3, 1.7], quat_from_yaw(np.pi)])
    robot = np.concatenate([[0.0, 0.0, 0.3], quat_from_yaw(0.0)])
    modes = {}
    for discrete in ("sample", "calibrated"):
        p = StreamingPredictor(model, "default", RuntimeConfig(discrete=discrete, seed=4, replan_every=5))
        modes[discrete] = [p.step(i * DT, robot, human).mode for i in range(400)]
    assert modes["sample"] == modes["calibrated"] and len(set(modes["sample"])) == 2


def test_saving_other_weights_never_leaves_a_stale_calibration(tmp_path):
    run = _tiny_run(tmp_path)
    calibrate_checkpoint(run, windows=[_window_file(tmp_path / "round.npz", 6)])
    model = load_checkpoint(run)[0]
    assert model.calibration is not None
    save_checkpoint(run, model, extra={"data_fingerprint": "sha256:abc", "seed": 0, "steps": 1})  # same weights
    assert load_checkpoint(run)[0].calibration == model.calibration
    with torch.no_grad():
        next(model.parameters()).add_(1.0)  # other weights, the old calibration still attached
    save_checkpoint(run, model, extra={"data_fingerprint": "sha256:abc", "seed": 0, "steps": 2})
    assert not (run / CALIBRATION_FILE).exists() and load_checkpoint(run)[0].calibration is None
