"""Checksums of an episode's frame data, written beside it and checked when it is read (issue 21).

Each episode row of ``meta/episodes`` carries one ``checksum/<feature>`` column per frame feature: the
sha256 (hex) of that feature's values for the episode's frames, as the contiguous little-endian bytes of
the feature's numpy dtype (``(n,)`` or ``(n, d)`` in frame order). A checksum is taken of the values, not
of the parquet file's bytes, so it does not depend on how episodes were grouped into data files, and a
flipped byte that still decodes (a float in ``action.axes`` changed) is found as surely as one that
does not. Episodes written before checksums existed have none and are read unchecked.
"""

from __future__ import annotations

import hashlib

import numpy as np

from autoop.data.features import FEATURES, FEATURES_BY_NAME

#: Prefix of the checksum columns in ``meta/episodes``.
CHECKSUM_PREFIX = "checksum/"


def feature_checksum(name: str, values: np.ndarray) -> str:
    """sha256 (hex) of feature ``name``'s values for one episode's frames."""
    dtype = FEATURES_BY_NAME[name].numpy_dtype.newbyteorder("<")
    return hashlib.sha256(np.ascontiguousarray(values, dtype=dtype).tobytes()).hexdigest()


def episode_checksums(columns: dict[str, np.ndarray]) -> dict[str, str]:
    """Checksums of every frame feature of one episode, keyed by feature name."""
    return {f.name: feature_checksum(f.name, columns[f.name]) for f in FEATURES}


def first_mismatch(expected: dict[str, str], columns: dict[str, np.ndarray]) -> str | None:
    """The first feature (in ``FEATURES`` order) whose values no longer match ``expected``; None if all do."""
    for f in FEATURES:
        if f.name in expected and feature_checksum(f.name, columns[f.name]) != expected[f.name]:
            return f.name
    return None


__all__ = ["CHECKSUM_PREFIX", "episode_checksums", "feature_checksum", "first_mismatch"]
