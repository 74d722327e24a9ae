"""``autoop schema``: print the operator-interface schema."""

from __future__ import annotations

import argparse

from autoop.cli.output import print_json, table
from interface import schema_dict


def add_parser(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("schema", help="print the operator-interface schema (channels, modes, moods, behaviors)",
                       description="Print the operator-interface schema that datasets, models and robots share.")
    p.add_argument("--json", action="store_true", help="print it as one JSON object")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    s = schema_dict()
    if args.json:
        print_json(s)
        return 0
    print(f"AutoOp operator-interface schema, version {s['schema_version']}, {s['fps']} Hz\n")
    print(f"{len(s['channels'])} continuous channels:")
    print(table(["#", "name", "kind", "range", "unit", "walk binding", "stand binding", "meaning"],
                [[c["index"], c["name"], c["kind"], f"[{c['range'][0]:g}, {c['range'][1]:g}]", c["unit"],
                  c["bindings"]["walk"], c["bindings"]["stand"], c["meaning"]] for c in s["channels"]]))
    print(f"\nmodes: {', '.join(s['modes'])} (toggle: {s['mode_toggle_button']}; safe mode: {s['safe_mode']}); "
          f"stick layer modifier: {s['modifier_button']}")
    print("\nmoods:")
    for m in s["moods"]:
        print(f"  {m['name']:<8} {m['description']}")
    print(f"\nbehaviors (class 0 = {s['none_behavior']}; at most {s['max_behaviors_per_mood']} per mood):")
    print(table(["id", "name", "button", "seconds", "modes", "moods"],
                [[b["id"], b["name"], b["button"], b["duration"], ",".join(b["modes"]), ",".join(b["moods"])]
                 for b in s["behaviors"]]))
    return 0
