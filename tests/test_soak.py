"""The soak benchmark's code path (benchmarks/soak.py), on a short run so that it cannot rot."""

from __future__ import annotations

import importlib.util
import json
from pathlib import Path

import pytest

import embodiments
from model_factories import make_model, one_thread  # noqa: F401  (fixture)

ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="module")
def soak():
    spec = importlib.util.spec_from_file_location("soak_benchmark", ROOT / "benchmarks" / "soak.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_soak_cli_prints_a_row_per_block_and_writes_json(soak, tmp_path, capsys):
    """30 simulated seconds with the shipped checkpoint on bdx, rows every 15 s, episodes of 12 s."""
    out = tmp_path / "soak.json"
    assert soak.main(["--minutes", "0.5", "--block-minutes", "0.25", "--episode-minutes", "0.2", "--dropout", "0.05",
                      "--json", str(out)]) == 0
    text = capsys.readouterr().out
    assert soak.HEADER in text and "RSS " in text and "x real time overall" in text
    rows = json.loads(out.read_text())["rows"]
    assert [r["block"] for r in rows] == [1, 2] and [r["sim_min"] for r in rows] == pytest.approx([0.25, 0.5])
    episodes, falls = sum(r["episodes"] for r in rows), sum(r["falls"] for r in rows)
    assert 3 <= episodes <= 3 + falls  # 12 s episodes chained (at 0, 12 and 24 s); a fall starts one early
    for r in rows:
        assert set(r) == set(soak.COLUMNS) and soak.format_row(r) in text
        assert r["rss_mib"] > 50 and 0 < r["tick_p50_ms"] <= r["tick_p99_ms"] <= r["tick_max_ms"]
        assert 0 < r["plan_p50_ms"] <= r["plan_p99_ms"] and r["physics_ms"] > 0 and r["rtf"] > 1
        assert r["untracked"] >= 0.02 and 0 <= r["walk"] <= 1  # at least the injected NaN frames (5 %)


def test_soak_chains_episodes(soak):
    """A tiny untrained model for 20 s of 5 s episodes: four episodes, two blocks."""
    rows = soak.soak(minutes=20 / 60, model=make_model(seed=0), block_minutes=10 / 60, episode_minutes=5 / 60,
                     dropout=0.0)
    assert [r["episodes"] for r in rows] == [2, 2] and [r["falls"] for r in rows] == [0, 0]
    with pytest.raises(SystemExit):
        soak.main(["--minutes", "0"])


class _AlwaysPushed(embodiments.Bdx):
    """bdx pushed over (150 N forward on the torso for 0.2 s) half a second into every episode."""

    name = "bdx_always_pushed"

    def step(self):
        on = 0.5 <= self.t < 0.7
        self.data.xfrc_applied[self._root, :3] = (150.0, 0.0, 0.0) if on else (0.0, 0.0, 0.0)
        return super().step()


def test_soak_counts_a_fall_and_starts_the_next_episode(soak):
    embodiments.REGISTRY.register(_AlwaysPushed)
    try:
        rows = soak.soak(minutes=10 / 60, embodiment=_AlwaysPushed.name, model=make_model(seed=0),
                         block_minutes=5 / 60, episode_minutes=5 / 60, dropout=0.0)
    finally:
        embodiments.REGISTRY._classes.pop(_AlwaysPushed.name, None)
    falls, episodes = sum(r["falls"] for r in rows), sum(r["episodes"] for r in rows)
    assert falls >= 5 and episodes in (falls, falls + 1)  # each episode ends in its fall, then the next starts


def test_soak_refuses_a_turn_limit_outside_the_normalized_range(soak):
    for bad in ("0", "1.5", "-0.2"):
        with pytest.raises(SystemExit):
            soak.main(["--minutes", "0.1", "--max-turn", bad])
