"""Checkpoints: exact round trip, and clear refusals of anything wrong."""

from __future__ import annotations

import json

import pytest
import torch

from autoop.errors import AutoOpError, CheckpointError
from autoop.model import load_checkpoint, save_checkpoint
from interface.version import SCHEMA_VERSION
from model_factories import make_batch, make_model, one_thread  # noqa: F401

EXTRA = {"data_fingerprint": "sha256:abc", "seed": 3, "steps": 1200}


def _trained(variant="ours", history=None):
    model = make_model(variant, seed=2, history=history)
    opt = torch.optim.Adam(model.parameters(), lr=1e-2)
    batch = make_batch(0, 8)
    for _ in range(3):  # weights away from their initialization
        opt.zero_grad()
        model.loss(batch, torch.Generator().manual_seed(0))["total"].backward()
        opt.step()
    return model.eval()


@pytest.fixture
def saved(tmp_path):
    model = _trained()
    save_checkpoint(tmp_path / "run", model, extra=EXTRA)
    return model, tmp_path / "run"


@pytest.mark.parametrize("variant,history", [("ours", "single"), ("ours", "frame"), ("transformer", "single"),
                                             ("wo_human", "frame")])
def test_round_trip_is_exact(tmp_path, variant, history):
    model = _trained(variant, history)
    save_checkpoint(tmp_path, model, extra=dict(EXTRA, note="hello"))
    loaded, info = load_checkpoint(tmp_path)
    assert not loaded.training and loaded.config == model.config and loaded.normalizer == model.normalizer
    for (ka, a), (kb, b) in zip(model.state_dict().items(), loaded.state_dict().items(), strict=True):
        assert ka == kb and torch.equal(a, b)
    assert torch.equal(loaded.behavior_weights, model.behavior_weights)
    assert torch.equal(loaded.mode_weights, model.mode_weights)
    batch = make_batch(5, 3)
    args = (batch["human"], batch["past"], batch["mood"])
    a = model.predict(*args, generator=torch.Generator().manual_seed(9))
    b = loaded.predict(*args, generator=torch.Generator().manual_seed(9))
    assert torch.equal(a.commands, b.commands) and torch.equal(a.mode_logits, b.mode_logits)
    assert info["schema_version"] == SCHEMA_VERSION and info["variant"] == variant
    assert info["windows"] == {"past": 15, "future": 25}
    assert (info["data_fingerprint"], info["seed"], info["steps"]) == ("sha256:abc", 3, 1200)
    assert info["extra"] == {"note": "hello"}
    assert info["model"]["history_tokens"] == history == loaded.config.history_tokens
    # a file inside the run directory works as well
    load_checkpoint(tmp_path / "model.safetensors")


def test_weights_file_holds_no_pickle(saved):
    _, run = saved
    head = (run / "model.safetensors").read_bytes()[:8]
    header_len = int.from_bytes(head, "little")
    header = json.loads((run / "model.safetensors").read_bytes()[8:8 + header_len])
    assert all(v["dtype"] == "F32" for k, v in header.items() if k != "__metadata__")


def test_the_same_weights_give_the_same_file_bytes(tmp_path, saved):
    """The weights digest binds calibration.json; re-saving identical weights must not change it."""
    model, run = saved
    first = (run / "model.safetensors").read_bytes()
    for i in range(12):  # a hash-ordered header would differ on about every other save
        save_checkpoint(tmp_path / f"again{i}", model, extra=EXTRA)
        assert (tmp_path / f"again{i}" / "model.safetensors").read_bytes() == first


def _edit_config(run, change):
    doc = json.loads((run / "config.json").read_text())
    change(doc)
    (run / "config.json").write_text(json.dumps(doc))


def test_truncated_weights(saved):
    _, run = saved
    data = (run / "model.safetensors").read_bytes()
    (run / "model.safetensors").write_bytes(data[: len(data) // 2])
    with pytest.raises(CheckpointError, match=r"model\.safetensors: corrupt or truncated"):
        load_checkpoint(run)


def test_corrupt_header(saved):
    _, run = saved
    data = bytearray((run / "model.safetensors").read_bytes())
    data[8:20] = b"\x00garbage!!!\x00"
    (run / "model.safetensors").write_bytes(bytes(data))
    with pytest.raises(CheckpointError, match="corrupt or truncated"):
        load_checkpoint(run)


def test_flipped_weight_bytes(saved):
    _, run = saved
    data = bytearray((run / "model.safetensors").read_bytes())
    data[-10] ^= 0xFF
    (run / "model.safetensors").write_bytes(bytes(data))
    with pytest.raises(CheckpointError, match="SHA-256 differs"):
        load_checkpoint(run)


def test_other_schema_version(saved):
    _, run = saved
    _edit_config(run, lambda d: d.update(schema_version=SCHEMA_VERSION + 1))
    with pytest.raises(CheckpointError, match=r"config\.json: schema version 2, but this code uses .* version 1"):
        load_checkpoint(run)


@pytest.mark.parametrize("key", ["normalization", "class_weights", "model", "weights_sha256"])
def test_missing_key(saved, key):
    _, run = saved
    _edit_config(run, lambda d: d.pop(key))
    with pytest.raises(CheckpointError, match=f"config.json: missing key.*{key}"):
        load_checkpoint(run)


def test_missing_nested_key(saved):
    _, run = saved
    _edit_config(run, lambda d: d["normalization"].pop("past_std"))
    with pytest.raises(CheckpointError, match=r"normalization: .*past_std"):
        load_checkpoint(run)


def test_unknown_variant(saved):
    _, run = saved
    _edit_config(run, lambda d: d.update(variant="ours99"))
    with pytest.raises(CheckpointError, match="unknown variant 'ours99'; known variants: ours, transformer"):
        load_checkpoint(run)


def test_shape_mismatch(saved):
    _, run = saved
    _edit_config(run, lambda d: d["model"].update(ff_dim=48))
    with pytest.raises(CheckpointError, match=r"model\.safetensors: tensor .*linear1\.weight.*\(64, 32\).*\(48, 32\)"):
        load_checkpoint(run)


def test_weights_of_another_variant(tmp_path):
    save_checkpoint(tmp_path / "a", _trained("transformer"), extra=EXTRA)
    save_checkpoint(tmp_path / "b", _trained("ours"), extra=EXTRA)
    (tmp_path / "b" / "model.safetensors").write_bytes((tmp_path / "a" / "model.safetensors").read_bytes())
    _edit_config(tmp_path / "b", lambda d: d.update(
        weights_sha256=json.loads((tmp_path / "a" / "config.json").read_text())["weights_sha256"]))
    with pytest.raises(CheckpointError, match=r"missing tensor.*step_mlp.*unexpected tensor.*output_queries"):
        load_checkpoint(tmp_path / "b")


def test_missing_files(tmp_path, saved):
    # a path that does not exist is named itself, not the config.json of its parent (issue 21)
    with pytest.raises(CheckpointError, match=r"nowhere: no such checkpoint"):
        load_checkpoint(tmp_path / "nowhere")
    (tmp_path / "empty").mkdir()
    with pytest.raises(CheckpointError, match=r"empty/config.json: missing file"):
        load_checkpoint(tmp_path / "empty")
    _, run = saved
    (run / "model.safetensors").unlink()
    with pytest.raises(CheckpointError, match=r"model.safetensors: missing file") as e:
        load_checkpoint(run)
    assert isinstance(e.value, AutoOpError)


def test_not_json(saved):
    _, run = saved
    (run / "config.json").write_text("{not json")
    with pytest.raises(CheckpointError, match="not readable as JSON"):
        load_checkpoint(run)


def test_save_requires_the_run_facts(tmp_path):
    with pytest.raises(ValueError, match="extra is missing seed, steps"):
        save_checkpoint(tmp_path, make_model(), extra={"data_fingerprint": "x"})
    assert not (tmp_path / "model.safetensors").exists()


@pytest.mark.parametrize("edit", [
    lambda d: (d["model"].update(future_frames=30), d["windows"].update(future=30)),  # no tensor depends on N
    lambda d: d["normalization"]["past_std"].__setitem__(0, d["normalization"]["past_std"][0] * 2),
    lambda d: d["class_weights"]["mode"].reverse(),
])
def test_an_edit_no_shape_check_sees_is_refused(saved, edit):
    """Issue 21: a config.json edited consistently (future_frames with its windows) loaded silently."""
    _, run = saved
    _edit_config(run, edit)
    with pytest.raises(CheckpointError, match=r"config\.json: edited after the weights were saved"):
        load_checkpoint(run)


def test_a_checkpoint_saved_before_model_sha256_loads(saved):
    _, run = saved
    _edit_config(run, lambda d: d.pop("model_sha256"))
    load_checkpoint(run)


def test_inference_defaults_change_after_training_and_nothing_else_does(saved, capsys):
    from autoop.cli.main import main
    from autoop.model.calibration import CALIBRATION_FILE, HeadCalibration, save_calibration
    from autoop.model.checkpoint import set_inference_defaults
    from interface import NUM_BEHAVIOR_CLASSES

    model, run = saved
    weights = (run / "model.safetensors").read_bytes()
    sha = json.loads((run / "config.json").read_text())["weights_sha256"]
    with pytest.raises(CheckpointError, match=r"calibrated.*calibration\.json"):
        set_inference_defaults(run, discrete="calibrated")  # no calibration yet
    with pytest.raises(ValueError, match="future_frames not inference defaults"):
        set_inference_defaults(run, future_frames=30)
    with pytest.raises(ValueError, match="sampler_variance"):
        set_inference_defaults(run, sampler_variance="ddim")
    with pytest.raises(ValueError, match="blend_frames"):
        set_inference_defaults(run, blend_frames=-1)
    assert json.loads((run / "config.json").read_text())["model"] == model.config.to_dict()  # refusals wrote nothing
    cal = HeadCalibration(1.5, (0.0,) * NUM_BEHAVIOR_CLASSES, (0.0,) * 5, None, None, sha, 10)
    save_calibration(run, cal)
    calibration = (run / CALIBRATION_FILE).read_bytes()
    assert set_inference_defaults(run, blend_frames=3, sampler_variance="beta", discrete="calibrated") == {
        "blend_frames": (0, 3), "sampler_variance": ("posterior", "beta"), "discrete": ("argmax", "calibrated")}
    again, doc = load_checkpoint(run)  # its model_sha256 was rewritten: it loads
    assert (again.config.blend_frames, again.config.sampler_variance, again.config.discrete) == (3, "beta", "calibrated")
    for k, v in model.config.to_dict().items():
        if k not in ("blend_frames", "sampler_variance", "discrete"):
            assert again.config.to_dict()[k] == v, k
    assert (run / "model.safetensors").read_bytes() == weights and (run / CALIBRATION_FILE).read_bytes() == calibration
    assert again.calibration is not None and doc["extra"]["inference_defaults_set"] == [
        {"blend_frames": {"from": 0, "to": 3}, "sampler_variance": {"from": "posterior", "to": "beta"},
         "discrete": {"from": "argmax", "to": "calibrated"}}]
    a, b = model.state_dict(), again.state_dict()
    assert all(torch.equal(a[k], b[k]) for k in a)
    # the command: without options it shows them; the same values again change nothing
    assert main(["defaults", "--checkpoint", str(run)]) == 0
    assert "blend_frames: 3" in capsys.readouterr().out
    assert main(["defaults", "--checkpoint", str(run), "--blend-frames", "0", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["changed"] == {"blend_frames": {"from": 3, "to": 0}} and out["defaults"]["blend_frames"] == 0
    assert main(["defaults", "--checkpoint", str(run), "--blend-frames", "0"]) == 0
    assert "nothing changed" in capsys.readouterr().out
    assert len(load_checkpoint(run)[1]["extra"]["inference_defaults_set"]) == 2


def test_a_prior_is_copied_in_checked_and_loaded_with_its_step(saved, tmp_path, capsys):
    from autoop.cli.main import main
    from autoop.model.checkpoint import set_inference_defaults, set_prior

    model, run = saved
    base = _trained("transformer")
    save_checkpoint(tmp_path / "base", base, extra=EXTRA)
    with pytest.raises(CheckpointError, match=r"prior.*needs the prior checkpoint here"):
        set_inference_defaults(run, prior_step=4)  # nothing copied in yet
    with pytest.raises(CheckpointError, match="must be a deterministic model"):
        set_prior(run, run)
    save_checkpoint(tmp_path / "long", make_model("transformer", future_frames=50), extra=EXTRA)
    with pytest.raises(CheckpointError, match="future_frames 50, but the model it starts has 25"):
        set_prior(run, tmp_path / "long")
    save_checkpoint(tmp_path / "ops", make_model("transformer", operators=("a", "b")), extra=EXTRA)
    with pytest.raises(CheckpointError, match="needs the same table"):
        set_prior(run, tmp_path / "ops")
    with pytest.raises(CheckpointError, match="only a diffusion model"):
        set_prior(tmp_path / "base", tmp_path / "base")
    assert not (run / "prior").exists()  # the refusals copied nothing
    assert main(["defaults", "--checkpoint", str(run), "--prior", str(tmp_path / "base"), "--prior-step", "4"]) == 0
    assert "prior_step: None -> 4" in capsys.readouterr().out
    again = load_checkpoint(run)[0]
    assert again.config.prior_step == 4 and again.prior is not None and not again.prior.config.diffusion
    assert all(torch.equal(a, b) for a, b in zip(again.prior.state_dict().values(), base.state_dict().values()))
    batch = make_batch(1, 2)
    args = (batch["human"], batch["past"], batch["mood"])
    ref = model.predict(*args, torch.Generator().manual_seed(3)).commands
    got = again.predict(*args, torch.Generator().manual_seed(3)).commands
    assert not torch.allclose(got, ref, atol=1e-3)  # the same weights, another start
    # with the prior's heads, the runtime reads the prior's calibration (copied in with it)
    from autoop.model.calibration import HeadCalibration, save_calibration
    from interface import NUM_BEHAVIOR_CLASSES

    base_sha = json.loads((tmp_path / "base" / "config.json").read_text())["weights_sha256"]
    save_calibration(tmp_path / "base", HeadCalibration(2.0, (0.0,) * NUM_BEHAVIOR_CLASSES, (0.0,) * 5, None, None,
                                                        base_sha, 10))
    with pytest.raises(CheckpointError, match=r"reads the prior's calibration\.json, and it has none"):
        set_inference_defaults(run, prior_heads=True, discrete="calibrated")
    assert main(["defaults", "--checkpoint", str(run), "--prior", str(tmp_path / "base"), "--prior-heads", "on"]) == 0
    heads = load_checkpoint(run)[0]
    assert heads.config.prior_heads and heads.calibration is not None and heads.calibration.weights_sha256 == base_sha
    assert (run / "prior" / "calibration.json").is_file()
    assert load_checkpoint(run, calibration=False)[0].calibration is None  # asked without: none, not the prior's
    from autoop.train.calibrate import calibrate_checkpoint

    with pytest.raises(AutoOpError, match="reads its prior's heads"):
        calibrate_checkpoint(run, windows=["unused.npz"])
    capsys.readouterr()
    assert main(["defaults", "--checkpoint", str(run), "--prior-heads", "off", "--prior-channels",
                 "walk.vx,walk.yaw_rate"]) == 0
    assert load_checkpoint(run)[0].config.prior_channels == ("walk.vx", "walk.yaw_rate")
    assert main(["defaults", "--checkpoint", str(run), "--prior-channels", "none,walk.vx"]) == 2
    assert main(["defaults", "--checkpoint", str(run), "--prior-channels", "none"]) == 0
    assert load_checkpoint(run)[0].config.prior_channels == ()
    (run / "prior" / "model.safetensors").write_bytes(b"broken")
    with pytest.raises(CheckpointError, match="prior"):
        load_checkpoint(run)
    (run / "prior" / "model.safetensors").write_bytes((tmp_path / "base" / "model.safetensors").read_bytes())
    assert main(["defaults", "--checkpoint", str(run), "--prior-step", "none"]) == 0
    off = load_checkpoint(run)[0]
    assert off.config.prior_step is None and off.prior is None
    assert torch.equal(off.predict(*args, torch.Generator().manual_seed(3)).commands, ref)
    assert main(["defaults", "--checkpoint", str(run), "--prior-step", "8"]) == 2  # T = 8: steps 0..7
    assert "prior_step" in capsys.readouterr().err
