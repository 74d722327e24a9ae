"""The resumable training state of a run: ``train_state.safetensors`` + ``train_state.json``.

``train_state.safetensors`` holds tensors only: the raw weights (``model/<name>``), the EMA weights
(``ema/<name>``) and the optimizer's per-parameter state (``optim/<param index>/<key>``, e.g. AdamW's
``step``, ``exp_avg``, ``exp_avg_sq``). ``train_state.json`` is the commit record, written after the
tensors: the step reached, the run's identity (what must match for a resume), the sha256 of the tensor
file, and small JSON state of the loop. A save writes the new tensors as ``train_state.next.safetensors``,
then the record naming them, then moves them into place, so a save cut off at any point resumes (from the
state before it, or from its own once its record is written) instead of leaving tensors and record apart.
Random numbers are drawn from generators seeded by ``(seed, step)``, so the seed and the step are the whole
RNG state. Nothing is pickled; loading reads only JSON and safetensors.
"""

from __future__ import annotations

import json
import os
from pathlib import Path
from typing import Any

import torch
from safetensors import SafetensorError
from safetensors.torch import load_file, save_file
from torch import nn

from autoop.atomic import atomic_path, write_json
from autoop.digest import file_sha256
from autoop.errors import AutoOpError

STATE_TENSORS = "train_state.safetensors"
#: The next state's tensors, written beside the current ones until the commit record names them: a save
#: cut off anywhere leaves either the old record with its tensors, or the new record with these.
STATE_STAGED = "train_state.next.safetensors"
STATE_JSON = "train_state.json"
#: Version of the train-state layout.
STATE_FORMAT: int = 1


class RunError(AutoOpError):
    """A run directory cannot be written or resumed (other data or config, corrupt state)."""

    def __init__(self, path: str | Path, reason: str) -> None:
        self.path = str(path)
        self.reason = reason
        super().__init__(f"{self.path}: {reason}")


def _flat(prefix: str, state: dict[str, torch.Tensor]) -> dict[str, torch.Tensor]:
    return {f"{prefix}/{k}": v.detach().cpu().clone().contiguous() for k, v in state.items()}


def save_train_state(run_dir: Path, *, step: int, model: nn.Module, ema: nn.Module,
                     optimizer: torch.optim.Optimizer, identity: dict[str, Any], loop: dict[str, Any]) -> None:
    """Write the tensors beside the current ones, then the JSON commit record naming them, then move them
    into place (each write atomic; :func:`load_train_state` finishes a save cut off after its record)."""
    tensors = _flat("model", model.state_dict()) | _flat("ema", ema.state_dict())
    scalars: dict[str, dict[str, Any]] = {}
    for index, pstate in optimizer.state_dict()["state"].items():
        for key, value in pstate.items():
            if isinstance(value, torch.Tensor):
                tensors[f"optim/{index}/{key}"] = value.detach().cpu().clone().contiguous()
            else:
                scalars.setdefault(str(index), {})[key] = value
    staged = run_dir / STATE_STAGED
    with atomic_path(staged) as tmp:
        save_file(tensors, str(tmp), metadata={"step": str(step)})
    write_json(run_dir / STATE_JSON, {
        "format": STATE_FORMAT,
        "step": step,
        "identity": identity,
        "tensors_sha256": file_sha256(staged),
        "optimizer_scalars": scalars,
        "loop": loop,
    })
    os.replace(staged, run_dir / STATE_TENSORS)


def read_state_json(run_dir: Path) -> dict[str, Any] | None:
    """The commit record of ``run_dir``, or None where there is none; RunError if it is corrupt."""
    path = run_dir / STATE_JSON
    if not path.exists():
        return None
    try:
        obj = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as e:
        raise RunError(path, f"corrupt training state ({e}); delete the run directory to start over") from None
    if not isinstance(obj, dict):
        raise RunError(path, "corrupt training state (expected a JSON object)")
    for key in ("format", "step", "identity", "tensors_sha256", "optimizer_scalars", "loop"):
        if key not in obj:
            raise RunError(path, f"corrupt training state (missing {key!r})")
    if obj["format"] != STATE_FORMAT:
        raise RunError(path, f"training state format {obj['format']!r}, this AutoOp writes {STATE_FORMAT}")
    return obj


def load_train_state(run_dir: Path, record: dict[str, Any], *, model: nn.Module, ema: nn.Module,
                     optimizer: torch.optim.Optimizer) -> None:
    """Load the tensors named by ``record`` (from :func:`read_state_json`) into the given objects."""
    path, staged = run_dir / STATE_TENSORS, run_dir / STATE_STAGED
    if staged.exists() and file_sha256(staged) == record["tensors_sha256"]:
        os.replace(staged, path)  # a save cut off after its commit record: finish it
    if not path.exists():
        raise RunError(path, "missing (train_state.json refers to it); delete the run directory to start over")
    if file_sha256(path) != record["tensors_sha256"]:
        raise RunError(path, "does not match train_state.json (a write was cut off); delete the run directory "
                             "to start over")
    try:
        tensors = load_file(str(path))
    except (SafetensorError, OSError) as e:
        raise RunError(path, f"corrupt ({e})") from None
    groups: dict[str, dict[str, torch.Tensor]] = {"model": {}, "ema": {}}
    optim: dict[int, dict[str, Any]] = {}
    for name, value in tensors.items():
        head, _, rest = name.partition("/")
        if head in groups:
            groups[head][rest] = value
        elif head == "optim":
            index, _, key = rest.partition("/")
            optim.setdefault(int(index), {})[key] = value
        else:
            raise RunError(path, f"unexpected tensor {name!r}")
    for index, scalars in record["optimizer_scalars"].items():
        optim.setdefault(int(index), {}).update(scalars)
    try:
        model.load_state_dict(groups["model"])
        ema.load_state_dict(groups["ema"])
        optimizer.load_state_dict({"state": optim, "param_groups": optimizer.state_dict()["param_groups"]})
    except (RuntimeError, ValueError, KeyError) as e:
        raise RunError(path, f"does not fit this model ({str(e).splitlines()[0]})") from None
