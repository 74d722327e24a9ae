"""``autoop demo`` end to end: a quick run with a freshly trained tiny checkpoint writes a report whose
numbers are the JSON's; the full default run (shipped checkpoint, every robot) is marked slow."""

from __future__ import annotations

import json
import re
from pathlib import Path

import pytest

from autoop.cli.main import main
from autoop.demo import DemoConfig, quick_config, run_demo
from autoop.demo_report import ci, ms, pct
from autoop.errors import AutoOpError


@pytest.fixture(scope="module")
def tiny_checkpoint(tmp_path_factory) -> Path:
    """A tiny model trained for a few seconds on a few seconds of freshly collected data."""
    from autoop.hri.collect import CollectConfig, collect

    root = tmp_path_factory.mktemp("tiny")
    collect(root / "data", CollectConfig({"default": 0.2, "happy": 0.2}, seed=7, episode_seconds=6.0), workers=1)
    assert main(["train", "--data", str(root / "data"), "--out", str(root / "run"), "--config", "tiny",
                 "--threads", "1"]) == 0
    return root / "run"


def _check_report_matches_json(out: Path) -> dict:
    doc = json.loads((out / "demo.json").read_text())
    md = (out / "report.md").read_text()
    page = (out / "report.html").read_text()
    expected = [f"{v:.1f}" for v in doc["stage_seconds"].values()] + [f"{doc['total_seconds']:.1f}"]
    for per_emb in doc["evaluation"]["summary"].values():
        for per_mood in per_emb.values():
            for s in per_mood.values():
                expected += [ms(s["fae_deg"], 1), ms(s["te_m"]), ms(s["msd"]), f"{s['real_time_factor'][0]:.1f}x"]
    for r in doc["study"]["per_embodiment"].values():
        for b in r["analysis"]["blocks"].values():
            a = b["accuracy"]
            expected += [f"{a['k']}/{a['n']} correct ({pct(a['p'])}, 95% CI {ci(a['ci'])})"]
        for m in r["analysis"]["simulation"]["operator"].values():
            expected.append(f"{m['accuracy']['k']}/{m['accuracy']['n']} held-out windows")
    for text in expected:
        assert text in md, text
        assert text in page, text
    # every image and video the report shows exists, and the HTML shows the same files as the markdown
    md_files = re.findall(r"\]\(([^)]+\.(?:png|mp4|md))\)", md)
    html_files = re.findall(r"src='([^']+)'", page)
    assert set(html_files) == {f for f in md_files if not f.endswith(".md")}
    for f in md_files:
        assert (out / f).is_file(), f
    assert page.count("<video") == len(doc["videos"]["files"]) and page.count("<img") == md.count("![")
    return doc


def test_quick_demo_writes_a_report_that_matches_its_json(tmp_path, tiny_checkpoint, monkeypatch, capsys):
    monkeypatch.delenv("AUTOOP_G1_CONTROLLER", raising=False)  # g1 on the generic walker: no files needed
    assert main(["demo", "--quick", "--checkpoint", str(tiny_checkpoint), "--out", str(tmp_path / "demo")]) == 0
    out = tmp_path / "demo"
    assert f"report: {out / 'report.html'}" in capsys.readouterr().out
    doc = _check_report_matches_json(out)
    assert doc["embodiments"] == ["bdx", "g1", "talos"] and not doc["skipped_embodiments"]
    assert doc["collection"]["seed"] != doc["collection"]["training_seed"]
    assert set(doc["stage_seconds"]) == {"collect", "evaluate", "study", "video"}
    assert (out / "study" / "bdx" / "report.md").is_file() and (out / "videos" / "video_bdx.mp4").stat().st_size > 0


def test_demo_refuses_a_used_directory_and_bad_sizes(tmp_path, tiny_checkpoint):
    (tmp_path / "old").mkdir()
    (tmp_path / "old" / "report.md").write_text("an earlier report")
    with pytest.raises(AutoOpError, match="not empty"):
        run_demo(tmp_path / "old", quick_config(checkpoint=tiny_checkpoint))
    assert (tmp_path / "old" / "report.md").read_text() == "an earlier report"
    with pytest.raises(AutoOpError, match="participants"):
        DemoConfig(participants=0)
    with pytest.raises(AutoOpError, match="unknown embodiment"):
        run_demo(tmp_path / "new", quick_config(checkpoint=tiny_checkpoint, embodiments=("nope",)))


def test_demo_refuses_a_missing_checkpoint_before_any_rollout(tmp_path):
    assert main(["demo", "--quick", "--checkpoint", str(tmp_path / "missing"), "--out", str(tmp_path / "d")]) == 2
    assert not (tmp_path / "d" / "data").exists()


@pytest.mark.slow
def test_full_default_demo_with_the_shipped_checkpoint(tmp_path):
    from autoop.model import default_checkpoint

    default_checkpoint()  # the shipped model must be installed
    assert main(["demo", "--out", str(tmp_path / "demo")]) == 0
    _check_report_matches_json(tmp_path / "demo")  # its 5-minute budget: benchmarks/demo_wall.py
