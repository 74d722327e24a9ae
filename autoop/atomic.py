"""Atomic file writes: write beside the target, fsync, then rename over it.

A crash mid-write leaves at most a ``.tmp-*`` file behind, never a truncated file under the real name.

One implementation serves the whole project: it lives in :mod:`studies.atomic` because ``studies/`` may
not import ``autoop`` (the layers: ``autoop`` uses ``studies``, never the reverse;
tests/test_studies_layers.py), and is re-exported here for the command model's writers.
"""

from __future__ import annotations

from studies.atomic import atomic_path, write_json, write_text

__all__ = ["atomic_path", "write_json", "write_text"]
