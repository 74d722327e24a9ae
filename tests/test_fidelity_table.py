"""The paper's table from fidelity results over training seeds (autoop experiments fidelity-table): tiny
trained variants, two seeds each, run by the fidelity benchmark on a tiny set."""

from __future__ import annotations

import json

import numpy as np
import pytest

from autoop.cli.main import main
from autoop.eval.evaluate import SCRIPTED
from autoop.eval.fidelity_results import FidelityResultError
from autoop.eval.fidelity_set import SetPart, SetSpec, build_set
from autoop.eval.fidelity_table import fidelity_table, markdown, verdict
from autoop.hri.collect import CollectConfig, collect

TINY = SetSpec("tiny-table", (SetPart("training", 0.2, 21),), episode_seconds=5.0, moods=("default", "sad"))


@pytest.fixture(scope="module")
def results(tmp_path_factory):
    root = tmp_path_factory.mktemp("ftable")
    data = root / "ds"
    collect(data, CollectConfig({"default": 0.3}, seed=3, episode_seconds=6.0), workers=1)
    fset = build_set(root / "set", TINY, workers=1)
    out = {}
    for variant in ("transformer", "ours"):
        for seed in (0, 1):
            run = root / f"{variant}_s{seed}"
            assert main(["train", "--data", str(data), "--out", str(run), "--config", "tiny", "--variant", variant,
                         "--steps", "4", "--seed", str(seed), "--quiet", "--threads", "1"]) == 0
            res = root / f"fid_{variant}_s{seed}"
            assert main(["fidelity", "--set", str(fset.root), "--out", str(res), "--checkpoint", str(run),
                         "--embodiment", "bdx", "--seeds", "1", "--workers", "1"]) == 0
            out.setdefault(variant, []).append(res)
    return out


def _rows(folder):
    return [json.loads(line) for line in (folder / "rollouts.jsonl").read_text().splitlines()]


def test_each_seed_mean_and_the_orderings_come_from_the_rollouts(results):
    doc = fidelity_table(results, mood="default")
    for variant, label in (("transformer", "transformer"), ("ours", "Ours 25 frames")):
        e = doc["table"][label]
        assert len(e["checkpoints"]) == 2
        for k, folder in enumerate(results[variant]):
            rows = [r for r in _rows(folder) if r["mood"] == "default" and r["policy"] == e["checkpoints"][k]]
            assert rows and e["fae_deg"]["per_seed"][k] == pytest.approx(np.mean([r["fae_deg"] for r in rows]))
        assert e["fae_deg"]["mean"] == pytest.approx(np.mean(e["fae_deg"]["per_seed"]))
        assert e["msd"]["sd"] == pytest.approx(np.std(e["msd"]["per_seed"], ddof=1))
        lo, hi = e["fae_deg"]["minus_operator_ci"]
        assert lo <= e["fae_deg"]["minus_operator"] <= hi
        assert len(e["observers"]) == 2 and len(e["mean_abs_fae_gap_over_moods"]["per_seed"]) == 2
        for o, folder in zip(e["observers"], results[variant], strict=True):  # each seed's own result
            dc = json.loads((folder / "fidelity.json").read_text())["embodiment"]["bdx"]["observers"]["discriminator"]
            assert (o["discriminator"], o["motion_discriminator"]) == (dc["accuracy"], dc["motion_accuracy"])
    op = [r for r in _rows(results["ours"][0]) if r["mood"] == "default" and r["policy"] == SCRIPTED]
    assert doc["table"]["scripted operator"]["fae_deg"]["mean"] == pytest.approx(np.mean([r["fae_deg"] for r in op]))
    checks = {c["claim"]: c for c in doc["orderings"]}
    fae = checks["diffusion beats the transformer baseline on FAE"]
    t, o = doc["table"]["transformer"], doc["table"]["Ours 25 frames"]
    assert fae["per_seed_pair"] == pytest.approx([a - b for a, b in zip(o["fae_deg"]["per_seed"],
                                                                         t["fae_deg"]["per_seed"], strict=True)])
    assert fae["diff"] == pytest.approx(o["fae_deg"]["mean"] - t["fae_deg"]["mean"])
    assert fae["verdict"] == verdict("<", fae["diff_ci"], fae["seed_t_interval"])
    assert checks["w/o human loses tracking (higher TE than ours)"]["verdict"] == "not run"
    pooled = fidelity_table(results, mood="all")
    every = [r for r in _rows(results["ours"][0]) if r["policy"] == SCRIPTED]
    assert pooled["episodes"] == len({r["episode"] for r in every}) > doc["episodes"] == len(op) > 0


def test_a_result_of_several_variants_gives_each_variant_its_own_checkpoints(results):
    root = results["ours"][0].parent
    mixed = root / "fid_mixed_s0"
    assert main(["fidelity", "--set", str(root / "set"), "--out", str(mixed), "--checkpoint", str(root / "transformer_s0"),
                 "--checkpoint", str(root / "ours_s0"), "--embodiment", "bdx", "--seeds", "1", "--workers", "1"]) == 0
    apart = fidelity_table(results, mood="default")["table"]
    together = fidelity_table({"transformer": [mixed, results["transformer"][1]],
                               "ours": [mixed, results["ours"][1]]}, mood="default")["table"]
    for label in ("transformer", "Ours 25 frames"):
        assert together[label]["checkpoints"] == apart[label]["checkpoints"]
        assert together[label]["fae_deg"]["per_seed"] == pytest.approx(apart[label]["fae_deg"]["per_seed"])
    with pytest.raises(FidelityResultError, match="holds no checkpoint of it"):
        fidelity_table({"wo_human": [mixed]}, mood="default")


def test_verdicts_by_hand():
    nan = (float("nan"), float("nan"))
    assert verdict("<", (-3.0, -1.0), (-4.0, -0.5)) == "holds"
    assert verdict("<", (-3.0, -1.0), (-4.0, +0.5)) == "undecided"  # the training seeds do not agree
    assert verdict("<", (+1.0, +3.0), nan) == "reversed"  # one seed: the episodes decide
    assert verdict(">", (+1.0, +3.0), (+0.5, +4.0)) == "holds"
    assert verdict(">", (-1.0, +3.0), (+0.5, +4.0)) == "undecided"


def test_the_reference_row_is_named_for_the_operators_the_results_ran_against(results):
    doc = fidelity_table(results, mood="default")
    assert doc["operators"] in (None, "scripted")
    rows = [line.split(" | ")[0] for line in markdown(doc).splitlines() if line.startswith("| ")]
    assert "| scripted operator" in rows
    population = {**doc, "operators": "multimodal"}  # what a result run with --operators multimodal records
    rows = [line.split(" | ")[0] for line in markdown(population).splitlines() if line.startswith("| ")]
    assert "| multimodal operators (one per episode)" in rows and "| scripted operator" not in rows
    assert "scripted operator" in population["table"]  # the JSON key stays


def test_the_command_writes_the_table_and_refuses_what_it_cannot_compare(results, tmp_path, capsys):
    t, o = (",".join(map(str, results[v])) for v in ("transformer", "ours"))
    out = tmp_path / "t2"
    assert main(["experiments", "fidelity-table", "--variant", f"transformer={t}", "--variant", f"ours={o}",
                 "--out", str(out)]) == 0
    assert "| Ours 25 frames | 2 |" in (out / "table.md").read_text()
    assert json.loads((out / "table.json").read_text())["mood"] == "default"
    capsys.readouterr()
    assert main(["experiments", "fidelity-table", "--variant", f"nope={t}", "--out", str(out)]) == 2
    assert "unknown variant 'nope'" in capsys.readouterr().err
    assert main(["experiments", "fidelity-table", "--variant", f"ours={o}", "--variant", f"ours={o}",
                 "--out", str(out)]) == 2
    assert "given twice" in capsys.readouterr().err
    with pytest.raises(FidelityResultError, match="trained as 'transformer'"):
        fidelity_table({"wo_human": results["transformer"]})
    with pytest.raises(FidelityResultError, match="given twice"):
        fidelity_table({"transformer": results["transformer"], "ours": results["transformer"][:1]})
    with pytest.raises(FidelityResultError, match="not a readable fidelity result"):
        fidelity_table({"ours": [tmp_path / "missing"]})


def test_a_tagged_recipe_is_a_row_of_its_own_and_a_comparison_is_paired(results, tmp_path, capsys):
    # seed 1 of ours as "another recipe" of ours: its row, and ours+b - ours from the rows' own numbers
    doc = fidelity_table({"ours": results["ours"][:1], "ours+b": results["ours"][1:]}, mood="default",
                         compare=[("ours+b", "ours")])
    a, b = doc["table"]["Ours 25 frames (b)"], doc["table"]["Ours 25 frames"]
    assert a["checkpoints"] != b["checkpoints"]
    comp = {c["metric"]: c for c in doc["comparisons"]}
    assert set(comp) == {"fae_deg", "msd", "walk_fraction", "mean_abs_fae_gap_over_moods"}
    for m in ("fae_deg", "msd", "walk_fraction"):
        assert comp[m]["diff"] == pytest.approx(a[m]["mean"] - b[m]["mean"])
        lo, hi = comp[m]["diff_ci"]
        assert lo <= comp[m]["diff"] <= hi
        assert comp[m]["verdict"] in ("a lower", "a higher", "undecided")
        if lo > 0:
            assert comp[m]["verdict"] == "a higher"  # one seed pair: the episode interval decides
    gap = comp["mean_abs_fae_gap_over_moods"]
    assert gap["diff"] == pytest.approx(a["mean_abs_fae_gap_over_moods"]["mean"]
                                        - b["mean_abs_fae_gap_over_moods"]["mean"])
    assert gap["verdict"] == "undecided"  # one seed pair: no interval
    assert all(c["verdict"] == "not run" for c in doc["orderings"])  # the paper's rows read untagged names
    with pytest.raises(FidelityResultError, match="trained as 'ours'"):
        fidelity_table({"transformer+x": results["ours"]})
    with pytest.raises(FidelityResultError, match="not among the results' names"):
        fidelity_table({"ours": results["ours"]}, compare=[("ours", "ours+b")])
    o, ob = str(results["ours"][0]), str(results["ours"][1])
    out = tmp_path / "cmp"
    assert main(["experiments", "fidelity-table", "--variant", f"ours={o}", "--variant", f"ours+b={ob}",
                 "--compare", "ours+b,ours", "--out", str(out)]) == 0
    md = (out / "table.md").read_text()
    assert "| Ours 25 frames (b) | 1 |" in md and "| Ours 25 frames (b) - Ours 25 frames | fae_deg |" in md
    capsys.readouterr()
    assert main(["experiments", "fidelity-table", "--variant", f"ours={o}", "--compare", "ours,transformer",
                 "--out", str(out)]) == 2
    assert "'transformer' is not given by a --variant" in capsys.readouterr().err


def test_a_checkpoint_read_another_way_is_a_row_of_its_own(results, tmp_path):
    """The same training seeds with another runtime setting (--blend-frames) are a recipe beside them; the
    same result twice is still refused."""
    import autoop.eval.fidelity_results as fr

    first = json.loads((results["ours"][0] / "fidelity.json").read_text())
    blended = tmp_path / "fid_ours_b3"
    assert main(["fidelity", "--set", first["set"]["root"], "--out", str(blended), "--checkpoint",
                 first["checkpoints"][0], "--embodiment", "bdx", "--seeds", "1", "--workers", "1",
                 "--blend-frames", "3"]) == 0
    doc = fidelity_table({"ours": results["ours"][:1], "ours+b3": [blended]}, mood="default",
                         compare=[("ours+b3", "ours")])
    e = doc["table"]["Ours 25 frames (b3)"]
    assert e["checkpoints"] == [f"{first['checkpoints'][0]} (blend_frames=3)"]
    rows = [r for r in _rows(blended) if r["mood"] == "default" and r["policy"] == first["checkpoints"][0]]
    assert rows and e["fae_deg"]["per_seed"][0] == pytest.approx(np.mean([r["fae_deg"] for r in rows]))
    assert doc["table"]["Ours 25 frames"]["checkpoints"] == [first["checkpoints"][0]]
    with pytest.raises(FidelityResultError, match="same runtime settings"):
        fr.merge_results([fr.load_result(results["ours"][0])] * 2, "bdx")
    # a setting only one of the two results names (an older result's runtime lacks the key) differs too
    b3, plain = fr.load_result(blended), fr.load_result(results["ours"][0])
    del plain[0]["runtime"]["blend_frames"]
    _, names = fr.merge_results([b3, plain], "bdx")
    assert names == [first["checkpoints"][0], f"{first['checkpoints'][0]} (blend_frames=None)"]


def test_a_result_of_several_checkpoints_reads_as_one_result_per_seed(results, tmp_path):
    """``autoop fidelity --checkpoint A --checkpoint B`` (a recipe's seeds run together) gives the table
    the numbers of the two one-checkpoint results, each seed with its own observers."""
    import autoop.eval.fidelity_results as fr

    first = json.loads((results["transformer"][0] / "fidelity.json").read_text())
    runs = [json.loads((f / "fidelity.json").read_text())["checkpoints"][0] for f in results["transformer"]]
    both = tmp_path / "fid_transformer_both"
    assert main(["fidelity", "--set", first["set"]["root"], "--out", str(both), "--checkpoint", runs[0],
                 "--checkpoint", runs[1], "--embodiment", "bdx", "--seeds", "1", "--workers", "1"]) == 0
    pieces = fr.load_results(both)
    assert [d["checkpoints"] for d, _ in pieces] == [[runs[0]], [runs[1]]]
    doc = json.loads((both / "fidelity.json").read_text())["embodiment"]["bdx"]["observers"]
    for k, (piece, rows) in enumerate(pieces):
        assert {r["policy"] for r in rows} <= {runs[k], *fr.REFERENCE}
        o = fr.observer_scores(piece, "bdx")
        assert o["discriminator"] == doc["discriminator"]["per_checkpoint"][k]["accuracy"]
        assert o["mood_recognition"] == doc["mood_recognition"]["per_checkpoint"][k]["model"]
        assert o["operator_mood_recognition"] == doc["mood_recognition"]["operator"]
    together = fidelity_table({"transformer": [both]}, mood="default")["table"]["transformer"]
    apart = fidelity_table({"transformer": results["transformer"]}, mood="default")["table"]["transformer"]
    assert together["checkpoints"] == apart["checkpoints"] == runs
    for m in ("fae_deg", "msd", "walk_fraction"):
        np.testing.assert_allclose(together[m]["per_seed"], apart[m]["per_seed"])
    np.testing.assert_allclose(together["mean_abs_fae_gap_over_moods"]["per_seed"],
                               apart["mean_abs_fae_gap_over_moods"]["per_seed"])
    with pytest.raises(FidelityResultError, match="holds 2 checkpoints"):
        fr.load_result(both)
