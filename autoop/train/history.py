"""Loss history of a run: ``history.json`` and the ``loss_curve.png`` picture.

``history.json``: ``{"train": [{"step", "total", "continuous", "behavior", "mode"}, ...], "val": [...]}``.
A train point is the mean of the losses of the steps since the previous point (``step`` is its last
step); a val point is the EMA model's loss over the validation windows at that step.
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from autoop.atomic import atomic_path, write_json

HISTORY_JSON = "history.json"
LOSS_CURVE_PNG = "loss_curve.png"
LOSS_KEYS: tuple[str, ...] = ("total", "continuous", "behavior", "mode")


@dataclass
class History:
    """Loss points, in step order (mutable: the training loop appends to it)."""

    train: list[dict[str, float]] = field(default_factory=list)
    val: list[dict[str, float]] = field(default_factory=list)

    def to_dict(self) -> dict[str, Any]:
        return {"train": list(self.train), "val": list(self.val)}

    def until(self, step: int) -> History:
        """The points up to ``step`` (what a resume from ``step`` keeps)."""
        return History([p for p in self.train if p["step"] <= step], [p for p in self.val if p["step"] <= step])

    @classmethod
    def read(cls, run_dir: Path) -> History:
        """``history.json`` of a run, or an empty history where it is absent or unreadable."""
        try:
            d = json.loads((run_dir / HISTORY_JSON).read_text(encoding="utf-8"))
            return cls([dict(p) for p in d["train"]], [dict(p) for p in d["val"]])
        except (OSError, ValueError, KeyError, TypeError):
            return cls()

    def write(self, run_dir: Path) -> None:
        write_json(run_dir / HISTORY_JSON, self.to_dict())

    def plot(self, run_dir: Path, title: str) -> Path:
        """``loss_curve.png``: total loss (train and validation) and the train/val components, log scale."""
        import matplotlib

        matplotlib.use("Agg")
        from matplotlib.figure import Figure

        fig = Figure(figsize=(10, 4), dpi=100)
        axes = fig.subplots(1, 2)
        for points, name, style in ((self.train, "train", "-"), (self.val, "validation", "o-")):
            if points:
                axes[0].plot([p["step"] for p in points], [p["total"] for p in points], style, label=name,
                             markersize=3)
        axes[0].set_title(f"total loss - {title}")
        for color, key in zip(("tab:blue", "tab:green", "tab:purple"), LOSS_KEYS[1:], strict=True):
            for points, name, style in ((self.train, "train", "-"), (self.val, "val", "o--")):
                if points:
                    axes[1].plot([p["step"] for p in points], [p[key] for p in points], style, color=color,
                                 label=f"{key} ({name})", markersize=3)
        axes[1].set_title("components")
        for ax in axes:
            ax.set_xlabel("step")
            ax.set_yscale("log")
            ax.grid(True, alpha=0.3)
            if ax.get_legend_handles_labels()[0]:
                ax.legend(fontsize=7)
        fig.tight_layout()
        path = run_dir / LOSS_CURVE_PNG
        with atomic_path(path) as tmp:
            fig.savefig(tmp, format="png")
        return path
