"""``autoop defaults``: show or change the inference defaults a checkpoint stores (its weights kept)."""

from __future__ import annotations

import argparse

from autoop.cli import args as a
from autoop.cli.output import print_json
from autoop.errors import AutoOpError
from interface.channels import CHANNEL_NAMES


def add_parser(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "defaults", help="show or change a checkpoint's stored inference defaults",
        description="The settings the runtime takes from a checkpoint when not given (guidance, how the discrete "
                    "heads are read, the mode hold, plan blending, the sampler's step variance and temperature, "
                    "the prior it starts from: "
                    "autoop.model.checkpoint.INFERENCE_DEFAULTS). Without options, prints them; with options, "
                    "rewrites RUN/config.json with the new values (the weights, their hash and the calibration "
                    "kept; the change is recorded under extra.inference_defaults_set). The other model settings "
                    "give the weights their meaning and are not changed here: retrain.",
    )
    p.add_argument("--checkpoint", type=a.InPath("dir", "run directory"), required=True,
                   help="run directory of a trained model")
    a.add_inference_default_options(p)
    p.add_argument("--prior", type=a.InPath("dir", "run directory"), default=None, metavar="BASELINE_RUN",
                   help="copy this deterministic (transformer) checkpoint into RUN/prior/, the prior the sampler "
                        "starts from at --prior-step (docs/model.md \"Prior start\")")
    p.add_argument("--prior-step", type=a.PRIOR_STEP, default=None, metavar="K",
                   help="start the sampler at diffusion step K from the prior's x0 noised to it (0 .. T-1; "
                        "'none': from noise, as trained)")
    p.add_argument("--prior-heads", choices=["on", "off"], default=None,
                   help="on: read the behavior and mode heads of the prior (and its calibration), the diffusion "
                        "model refining the continuous commands only; off: the diffusion model's own heads")
    p.add_argument("--prior-channels", type=a.NameList(("none", *CHANNEL_NAMES), "channel"), default=None,
                   metavar="NAMES",
                   help="comma-separated channels sent as the prior predicts them, unrefined (e.g. "
                        "walk.vx,walk.vy,walk.yaw_rate); 'none': every channel refined")
    p.add_argument("--json", action="store_true", help="print the defaults (and the changes) as JSON")
    p.set_defaults(func=run_defaults)


def run_defaults(args: argparse.Namespace) -> int:
    from autoop.model.checkpoint import INFERENCE_DEFAULTS, load_checkpoint, set_inference_defaults, set_prior

    changes = {k: getattr(args, k) for k in INFERENCE_DEFAULTS if getattr(args, k) is not None}
    if changes.get("prior_step") == a.NO_PRIOR:
        changes["prior_step"] = None
    if "prior_heads" in changes:
        changes["prior_heads"] = changes["prior_heads"] == "on"
    if "prior_channels" in changes:
        if "none" in changes["prior_channels"] and len(changes["prior_channels"]) > 1:
            raise AutoOpError("--prior-channels: 'none' stands alone (no channel from the prior)")
        changes["prior_channels"] = tuple(c for c in changes["prior_channels"] if c != "none")
    if args.prior is not None:
        set_prior(args.checkpoint, args.prior)
    try:
        changed = set_inference_defaults(args.checkpoint, **changes) if changes else {}
    except ValueError as e:  # a value the checkpoint's config refuses (a prior step past its T)
        raise AutoOpError(f"{args.checkpoint}: {e}") from None
    cfg = load_checkpoint(args.checkpoint)[0].config
    now = {k: getattr(cfg, k) for k in INFERENCE_DEFAULTS}
    if args.json:
        print_json({"checkpoint": str(args.checkpoint), "defaults": now,
                    "changed": {k: {"from": x, "to": y} for k, (x, y) in changed.items()}})
        return 0
    for k, v in now.items():
        print(f"{k}: {changed[k][0]} -> {v}" if k in changed else f"{k}: {v}")
    if changes and not changed:
        print("(nothing changed: the checkpoint already stores these values)")
    return 0
