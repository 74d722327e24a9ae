"""Model checkpoints: ``RUN/model.safetensors`` (weights) + ``RUN/config.json`` (everything else).

``config.json`` holds the format and schema versions, the variant, the model config, the windows (M, N),
the normalization statistics, the class weights, the training-data fingerprint, the seed, the number of
training steps, the SHA-256 of ``model.safetensors`` (so that a corrupt weights file, or weights from
another save, is refused) and ``model_sha256``, the SHA-256 of what gives the weights their meaning (the
variant, model config, windows, normalization and class weights, as written), so that an edited
``future_frames`` or normalization statistic is refused even where no tensor's shape depends on it. Loading reads only JSON and safetensors: no pickle, no ``torch.load``.
Both files are written atomically (:mod:`autoop.atomic`), weights first.
"""

from __future__ import annotations

import hashlib
import json
from pathlib import Path
from typing import Any

import torch
from safetensors.torch import load as load_safetensors
from safetensors.torch import save_file

from autoop.atomic import atomic_path, write_json
from autoop.errors import CheckpointError
from autoop.model.calibration import CALIBRATION_FILE, load_calibration, save_calibration
from autoop.model.config import VARIANTS, ModelConfig
from autoop.model.model import CommandModel
from autoop.model.normalization import Normalizer
from interface.version import SCHEMA_VERSION

#: Version of the checkpoint layout written by :func:`save_checkpoint`.
FORMAT_VERSION: int = 1
WEIGHTS_FILE: str = "model.safetensors"
#: The blocks of ``config.json`` that ``model_sha256`` covers: what the weights mean.
MODEL_BLOCKS: tuple[str, ...] = ("variant", "model", "windows", "normalization", "class_weights")
CONFIG_FILE: str = "config.json"
#: Sub-directory of a run holding the deterministic prior its sampler starts from (``prior_step``).
PRIOR_DIR: str = "prior"
#: Keys every ``config.json`` must have.
REQUIRED_KEYS: tuple[str, ...] = (
    "format_version", "schema_version", "variant", "model", "windows", "normalization", "class_weights",
    "data_fingerprint", "seed", "steps", "weights_sha256",
)
_EXTRA_REQUIRED: tuple[str, ...] = ("data_fingerprint", "seed", "steps")


def _weights(model: CommandModel) -> dict[str, torch.Tensor]:
    return {k: v.detach().to("cpu").contiguous() for k, v in model.state_dict().items()}


def save_checkpoint(run_dir: str | Path, model: CommandModel, *, extra: dict[str, Any]) -> Path:
    """Write ``run_dir/model.safetensors`` and ``run_dir/config.json``; returns ``run_dir``.

    A ``calibration.json`` already there is removed (it was fitted for the weights replaced), unless the
    model carries a calibration of these very weights, which is written.

    Args:
        run_dir: the run directory (created if needed).
        model: the model to save (its current weights; pass the EMA model for inference checkpoints).
        extra: ``data_fingerprint`` (str; ``fingerprint`` is accepted as an alias), ``seed`` (int) and
            ``steps`` (int, training steps); any other JSON-serializable keys are stored under ``extra``.
    """
    run_dir = Path(run_dir)
    extra = dict(extra)
    if "fingerprint" in extra and "data_fingerprint" not in extra:
        extra["data_fingerprint"] = extra.pop("fingerprint")
    missing = [k for k in _EXTRA_REQUIRED if k not in extra]
    if missing:
        raise ValueError(f"save_checkpoint: extra is missing {', '.join(missing)}")
    rest = {k: v for k, v in extra.items() if k not in _EXTRA_REQUIRED}
    try:
        json.dumps(rest)
    except TypeError as e:
        raise ValueError(f"save_checkpoint: extra values must be JSON-serializable ({e})") from None
    cfg = model.config
    weights_path = run_dir / WEIGHTS_FILE
    with atomic_path(weights_path) as tmp:
        # One metadata key: safetensors writes the metadata map in hash order, so a second key would make
        # the same weights give files of other bytes (and another weights_sha256) on every other save.
        save_file(_weights(model), str(tmp), metadata={"format": "pt"})
    digest = hashlib.sha256(weights_path.read_bytes()).hexdigest()
    doc = {
        "format_version": FORMAT_VERSION,
        "schema_version": SCHEMA_VERSION,
        "variant": cfg.variant,
        "model": cfg.to_dict(),
        "windows": {"past": cfg.past_frames, "future": cfg.future_frames},
        "normalization": model.normalizer.to_dict(),
        "class_weights": {
            "behavior": [float(v) for v in model.behavior_weights.cpu()],
            "mode": [float(v) for v in model.mode_weights.cpu()],
        },
        "data_fingerprint": str(extra["data_fingerprint"]),
        "seed": int(extra["seed"]),
        "steps": int(extra["steps"]),
        "weights_sha256": digest,
        "extra": rest,
    }
    doc["model_sha256"] = model_sha256(json.loads(json.dumps(doc)))  # of the values as config.json holds them
    write_json(run_dir / CONFIG_FILE, doc)
    if model.calibration is not None and model.calibration.weights_sha256 == digest:
        save_calibration(run_dir, model.calibration)
    elif (run_dir / CALIBRATION_FILE).exists():
        (run_dir / CALIBRATION_FILE).unlink()  # fitted for the weights just replaced
    return run_dir


def model_sha256(doc: dict[str, Any]) -> str:
    """SHA-256 (hex) of the :data:`MODEL_BLOCKS` of a parsed ``config.json``, as canonical JSON."""
    blocks = {k: doc.get(k) for k in MODEL_BLOCKS}
    return hashlib.sha256(json.dumps(blocks, sort_keys=True, separators=(",", ":")).encode()).hexdigest()


def _check_model_sha256(path: Path, doc: dict[str, Any]) -> None:
    """CheckpointError if ``config.json``'s model blocks were edited after the save (checkpoints saved before
    ``model_sha256`` existed have none and are not checked)."""
    if "model_sha256" not in doc:
        return
    if doc["model_sha256"] != model_sha256(doc):
        raise CheckpointError(path, "edited after the weights were saved: its variant, model, windows, "
                                    "normalization or class_weights no longer match model_sha256 (the weights "
                                    "were trained with other values; retrain, or restore the saved config.json)")


def _read_config(path: Path) -> dict[str, Any]:
    if not path.is_file():
        raise CheckpointError(path, "missing file (a checkpoint directory needs config.json and model.safetensors)")
    try:
        doc = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as e:
        raise CheckpointError(path, f"not readable as JSON ({e})") from None
    if not isinstance(doc, dict):
        raise CheckpointError(path, "expected a JSON object at the top level")
    missing = [k for k in REQUIRED_KEYS if k not in doc]
    if missing:
        raise CheckpointError(path, f"missing key(s) {', '.join(missing)}")
    if doc["format_version"] != FORMAT_VERSION:
        raise CheckpointError(path, f"checkpoint format version {doc['format_version']!r}; this code reads "
                                    f"version {FORMAT_VERSION}")
    if doc["schema_version"] != SCHEMA_VERSION:
        raise CheckpointError(path, f"schema version {doc['schema_version']!r}, but this code uses interface "
                                    f"schema version {SCHEMA_VERSION}; retrain or use matching code")
    if doc["variant"] not in VARIANTS:
        raise CheckpointError(path, f"unknown variant {doc['variant']!r}; known variants: {', '.join(VARIANTS)}")
    return doc


def _parse(path: Path, doc: dict[str, Any]) -> tuple[ModelConfig, Normalizer, torch.Tensor, torch.Tensor]:
    try:
        cfg = ModelConfig.from_dict(doc["model"])
    except (ValueError, LookupError, TypeError) as e:
        raise CheckpointError(path, f"model: {e}") from None
    if cfg.variant != doc["variant"]:
        raise CheckpointError(path, f"variant {doc['variant']!r} differs from model.variant {cfg.variant!r}")
    windows = doc["windows"]
    if not isinstance(windows, dict) or windows != {"past": cfg.past_frames, "future": cfg.future_frames}:
        raise CheckpointError(path, f"windows {windows!r} differ from the model config (past "
                                    f"{cfg.past_frames}, future {cfg.future_frames})")
    try:
        normalizer = Normalizer.from_dict(doc["normalization"])
    except ValueError as e:
        raise CheckpointError(path, f"normalization: {e}") from None
    weights = doc["class_weights"]
    if not isinstance(weights, dict) or set(weights) != {"behavior", "mode"}:
        raise CheckpointError(path, "class_weights: expected an object with keys behavior and mode")
    try:
        bw = torch.tensor(weights["behavior"], dtype=torch.float32)
        mw = torch.tensor(weights["mode"], dtype=torch.float32)
    except (TypeError, ValueError, RuntimeError) as e:
        raise CheckpointError(path, f"class_weights: not lists of numbers ({e})") from None
    return cfg, normalizer, bw, mw


def _read_weights(path: Path, sha256: str) -> dict[str, torch.Tensor]:
    if not path.is_file():
        raise CheckpointError(path, "missing file")
    try:
        data = path.read_bytes()
    except OSError as e:
        raise CheckpointError(path, f"not readable ({e})") from None
    try:
        tensors = load_safetensors(data)
    except Exception as e:  # noqa: BLE001  (safetensors raises its own types for truncated/corrupt data)
        raise CheckpointError(path, f"corrupt or truncated safetensors file ({type(e).__name__}: {e})") from None
    if hashlib.sha256(data).hexdigest() != sha256:
        raise CheckpointError(path, "corrupt or replaced: its SHA-256 differs from weights_sha256 in config.json")
    return tensors


#: Directory of the default checkpoint shipped with the package (see its README.md for how it was made).
DEFAULT_CHECKPOINT: Path = Path(__file__).resolve().parents[1] / "checkpoints" / "default"


def default_checkpoint() -> Path:
    """The shipped default checkpoint's directory; :class:`CheckpointError` if this install lacks it."""
    if not (DEFAULT_CHECKPOINT / "config.json").is_file():
        raise CheckpointError(DEFAULT_CHECKPOINT, "the default checkpoint is not installed (config.json missing)")
    return DEFAULT_CHECKPOINT


def load_checkpoint(run_dir_or_file: str | Path, *, calibration: bool = True) -> tuple[CommandModel, dict[str, Any]]:
    """Load a checkpoint saved by :func:`save_checkpoint`.

    Args:
        run_dir_or_file: the run directory, or a file inside it (``config.json``, ``model.safetensors``).
        calibration: read the run's ``calibration.json`` too (False: leave it, as a new fit does).

    Returns:
        the model, in eval mode on the CPU, and the parsed ``config.json`` (a dict).

    Raises:
        CheckpointError: naming the file and the problem (missing file or key, other schema version,
            unknown variant, corrupt/truncated weights, missing/unexpected tensors, shape mismatch, a
            ``calibration.json`` that is malformed or fitted for other weights).

    The model's :attr:`~autoop.model.CommandModel.calibration` is the run's ``calibration.json`` (None if
    it has none). With ``prior_step`` set, :attr:`~autoop.model.CommandModel.prior` is ``RUN/prior/``
    loaded the same way (its calibration becomes the model's with ``prior_heads``).
    """
    path = Path(run_dir_or_file)
    if not path.exists():  # name what was given, not the config.json next to it (issue 21)
        raise CheckpointError(path, "no such checkpoint (a run directory, or its config.json or model.safetensors)")
    run_dir = path if path.is_dir() else path.parent
    config_path, weights_path = run_dir / CONFIG_FILE, run_dir / WEIGHTS_FILE
    doc = _read_config(config_path)
    cfg, normalizer, bw, mw = _parse(config_path, doc)
    try:
        model = CommandModel(cfg, normalizer, bw, mw)
    except ValueError as e:
        raise CheckpointError(config_path, str(e)) from None
    if not isinstance(doc["weights_sha256"], str):
        raise CheckpointError(config_path, "weights_sha256: expected a hex string")
    tensors = _read_weights(weights_path, doc["weights_sha256"])
    expected = model.state_dict()
    missing = sorted(set(expected) - set(tensors))
    unexpected = sorted(set(tensors) - set(expected))
    if missing or unexpected:
        parts = []
        if missing:
            parts.append(f"missing tensor(s) {', '.join(missing)}")
        if unexpected:
            parts.append(f"unexpected tensor(s) {', '.join(unexpected)}")
        raise CheckpointError(weights_path, f"{'; '.join(parts)} for variant {cfg.variant!r}")
    for name, ref in expected.items():
        got = tensors[name]
        if got.shape != ref.shape or got.dtype != ref.dtype:
            raise CheckpointError(weights_path, f"tensor {name}: {got.dtype} {tuple(got.shape)}, but the model "
                                                f"config needs {ref.dtype} {tuple(ref.shape)}")
    _check_model_sha256(config_path, doc)  # last: an edit the checks above name gets their message
    model.load_state_dict(tensors, strict=True)
    if calibration:
        model.calibration = load_calibration(run_dir, doc["weights_sha256"])
    if cfg.prior_step is not None:
        model.prior = _load_prior(run_dir, cfg, calibration)
        if cfg.prior_heads and calibration:  # the heads read are the prior's: so is their calibration
            model.calibration = model.prior.calibration
    model.eval()
    return model, doc


def _check_prior(path: Path, prior: ModelConfig, cfg: ModelConfig) -> None:
    """A prior for ``cfg``'s sampler: a deterministic model (no prior of its own) with the same windows."""
    if prior.diffusion:
        raise CheckpointError(path, f"a prior must be a deterministic model (variant transformer), not the "
                                    f"diffusion variant {prior.variant!r}")
    if prior.operators and prior.operators != cfg.operators:  # the operator rows the model is given are its own
        raise CheckpointError(path, f"operators {list(prior.operators)}, but the model it starts is conditioned on "
                                    f"{list(cfg.operators)}: a prior conditioned on operators needs the same table")
    for name in ("past_frames", "future_frames"):
        if getattr(prior, name) != getattr(cfg, name):
            raise CheckpointError(path, f"{name} {getattr(prior, name)}, but the model it starts has "
                                        f"{getattr(cfg, name)}")


def _load_prior(run_dir: Path, cfg: ModelConfig, calibration: bool = True) -> CommandModel:
    path = run_dir / PRIOR_DIR
    if not (path / CONFIG_FILE).is_file():
        raise CheckpointError(path, f"model config prior_step {cfg.prior_step} needs the prior checkpoint here "
                                    "(`autoop defaults --checkpoint RUN --prior BASELINE_RUN --prior-step K`)")
    prior = load_checkpoint(path, calibration=calibration)[0]
    _check_prior(path, prior.config, cfg)
    return prior


def set_prior(run_dir: str | Path, prior_run: str | Path) -> Path:
    """Copy the deterministic checkpoint ``prior_run`` (its config and weights) into ``run_dir/prior/``, the
    prior a diffusion model's sampler starts from once its ``prior_step`` is set (docs/model.md "Prior
    start"); both are loaded first, so that a broken or unfitting one is refused. Returns the directory."""
    model = load_checkpoint(run_dir, calibration=False)[0]
    if not model.config.diffusion:
        raise CheckpointError(Path(run_dir), "only a diffusion model starts its sampler from a prior")
    src = Path(prior_run)
    prior = load_checkpoint(src)[0]
    src = src if src.is_dir() else src.parent
    _check_prior(src, prior.config, model.config)
    dst = Path(run_dir) / PRIOR_DIR
    dst.mkdir(exist_ok=True)
    names = [WEIGHTS_FILE, CONFIG_FILE] + ([CALIBRATION_FILE] if prior.calibration is not None else [])
    stale = dst / CALIBRATION_FILE
    if prior.calibration is None and stale.exists():
        stale.unlink()
    for name in names:  # the weights first: the config names their hash, the calibration both
        with atomic_path(dst / name) as tmp:
            tmp.write_bytes((src / name).read_bytes())
    return dst


#: The model-config fields that are inference settings only (the defaults of the runtime's own settings):
#: they give no weight its meaning, so :func:`set_inference_defaults` may change them after training.
INFERENCE_DEFAULTS: tuple[str, ...] = ("guidance", "discrete", "mode_hold", "blend_frames", "sampler_variance",
                                       "sampler_temperature", "prior_step", "prior_heads", "prior_channels")


def set_inference_defaults(run_dir: str | Path, **changes: Any) -> dict[str, tuple[Any, Any]]:
    """Change the inference defaults a checkpoint stores (:data:`INFERENCE_DEFAULTS`), keeping its weights,
    their hash and its calibration; ``config.json`` is rewritten (atomically) with a new ``model_sha256``
    and the change appended to ``extra.inference_defaults_set``, so that the file says which defaults were
    set after training.

    Args:
        run_dir: the run directory; it is loaded first, so that a broken checkpoint is refused, not rewritten.
        changes: field -> new value (checked as :class:`~autoop.model.config.ModelConfig` checks it).

    Returns:
        field -> ``(old, new)`` for the fields whose value changed.

    Raises:
        CheckpointError: the checkpoint does not load, or ``discrete="calibrated"`` for a checkpoint with
            no ``calibration.json``.
        ValueError: a field that is not an inference default, or a value its config refuses.
    """
    from dataclasses import replace

    unknown = sorted(set(changes) - set(INFERENCE_DEFAULTS))
    if unknown:
        raise ValueError(f"set_inference_defaults: {', '.join(unknown)} not inference defaults (those are "
                         f"{', '.join(INFERENCE_DEFAULTS)}; the others change what the weights mean: retrain)")
    model, doc = load_checkpoint(run_dir)
    path = Path(run_dir) / CONFIG_FILE
    cfg = replace(model.config, **changes)  # ModelConfig checks each value
    prior = model.prior
    if cfg.prior_step is not None and prior is None:
        prior = _load_prior(Path(run_dir), cfg)  # refuses a missing or unfitting RUN/prior/ with its reason
    if cfg.prior_heads and cfg.discrete == "calibrated" and prior is not None and prior.calibration is None:
        raise CheckpointError(Path(run_dir) / PRIOR_DIR, "prior_heads with discrete 'calibrated' reads the "
                                                         "prior's calibration.json, and it has none: calibrate "
                                                         "the prior first, then copy it in again (--prior)")
    if cfg.discrete == "calibrated" and model.calibration is None:
        raise CheckpointError(path, "discrete 'calibrated' needs a calibration.json: fit one first (`autoop "
                                    "calibrate --checkpoint RUN --windows ROUND.npz`)")
    changed = {k: (getattr(model.config, k), getattr(cfg, k)) for k in changes
               if getattr(model.config, k) != getattr(cfg, k)}
    if not changed:
        return {}
    doc["model"] = cfg.to_dict()
    extra = doc.setdefault("extra", {})
    extra.setdefault("inference_defaults_set", []).append({k: {"from": a, "to": b} for k, (a, b) in changed.items()})
    doc["model_sha256"] = model_sha256(json.loads(json.dumps(doc)))
    write_json(path, doc)
    return changed
