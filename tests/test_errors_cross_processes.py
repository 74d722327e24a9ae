"""Errors raised in worker processes reach the parent as the same error (issue 21: a worker's
ValidationError used to hang the process pool for ever, because it could not be unpickled)."""

from __future__ import annotations

import multiprocessing as mp
import pickle

import pytest

from autoop.errors import CheckpointError, CsvImportError, DatasetError
from autoop.train.config import ConfigError
from autoop.train.state import RunError
from interface import UnknownNameError, ValidationError
from studies.errors import StudyError

ERRORS = [
    ValidationError("seconds", 0.0, "must be > 0", where="--seconds"),
    UnknownNameError("embodiment", "nao", ["bdx", "g1", "talos"]),
    DatasetError("data/x", "holds no dataset"),
    CsvImportError("log.csv", "not a number", line=3, column="human_x"),
    CheckpointError("runs/x", "missing model.safetensors"),
    ConfigError("bad config"),
    RunError("runs/x", "locked"),
    StudyError("sheet.csv", "unknown participant", 4, "participant"),
]


@pytest.mark.parametrize("err", ERRORS, ids=lambda e: type(e).__name__)
def test_every_error_pickles_with_its_message_and_attributes(err):
    back = pickle.loads(pickle.dumps(err))
    assert type(back) is type(err) and str(back) == str(err) and back.__dict__ == err.__dict__


def _raise(i: int) -> int:
    if i == 1:
        raise UnknownNameError("embodiment", "nao", ["bdx", "g1", "talos"])
    return i


def test_a_worker_error_reaches_the_parent_without_a_hang():
    with mp.Pool(2) as pool:
        result = pool.map_async(_raise, range(4))
        with pytest.raises(UnknownNameError, match=r"unknown embodiment 'nao'.*known embodiments: bdx, g1, talos"):
            result.get(timeout=60)  # a regression times out here instead of hanging the suite
