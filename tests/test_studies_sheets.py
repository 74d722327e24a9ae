"""Response sheets: validation, append-only entry that survives interruption, import, analysis, report, CLI."""

from __future__ import annotations

import json

import pytest

from autoop.cli.main import main
from studies.analyze import analyze_dir
from studies.entry import enter, parse_choice
from studies.errors import StudyError
from studies.protocol import load_protocol
from studies.schedule import make_schedule
from studies.sheets import RESPONSES, import_sheet, load_study, write_study

HEAD = "participant,block,trial,response\n"


@pytest.fixture
def study(tmp_path):
    p = load_protocol("paper")
    return write_study(tmp_path / "study", p, make_schedule(p, 20, seed=0))


def _sheet(tmp_path, text, name="sheet.csv"):
    path = tmp_path / name
    path.write_text(text)
    return path


def _trial(study, pid, block, condition, skip=0):
    return [t for t in load_study(study).schedule.of(pid, block) if t.condition == condition][skip].trial


@pytest.mark.parametrize(("row", "field", "words"), [
    ("P01,mood,1,bored", "response", "unknown label 'bored'"),
    ("P99,mood,1,happy", "participant", "not in the schedule"),
    ("P01,mood,9,happy", "trial", "no trial 9"),
    ("P01,quiz,1,happy", "block", "unknown block"),
    ("P01,mood,x,happy", "trial", "expected an integer"),
])
def test_bad_rows_are_refused_with_line_and_field(study, tmp_path, row, field, words):
    sheet = _sheet(tmp_path, HEAD + "P01,mood,2,happy\n" + row + "\n")
    with pytest.raises(StudyError) as e:
        import_sheet(study, sheet, "responses")
    assert e.value.line == 3 and e.value.field == field and words in str(e.value)
    assert not (study / RESPONSES).exists()  # all rows or none


def test_duplicates_are_refused_within_a_sheet_and_against_recorded_answers(study, tmp_path):
    with pytest.raises(StudyError, match="duplicated trial") as e:
        import_sheet(study, _sheet(tmp_path, HEAD + "P01,mood,1,happy\nP01,mood,1,sad\n"), "responses")
    assert e.value.line == 3
    assert import_sheet(study, _sheet(tmp_path, HEAD + "P01,mood,1,happy\n"), "responses") == 1
    before = (study / RESPONSES).read_bytes()
    with pytest.raises(StudyError, match="already answered"):
        import_sheet(study, _sheet(tmp_path, HEAD + "P01,mood,2,sad\nP01,mood,1,sad\n", "b.csv"), "responses")
    assert (study / RESPONSES).read_bytes() == before


def test_condition_mismatch_and_corrupt_files(study, tmp_path):
    t = load_study(study).schedule.of("P01", "mood")[0]
    wrong = next(c for c in ("happy", "sad") if c != t.condition)
    with pytest.raises(StudyError, match="does not match the schedule"):
        import_sheet(study, _sheet(tmp_path, f"participant,block,trial,condition,response\nP01,mood,1,{wrong},sad\n"),
                     "responses")
    bad = tmp_path / "bin.csv"
    bad.write_bytes(HEAD.encode() + b"P01,mood,1,\xff\xfe\n")
    with pytest.raises(StudyError, match="corrupt file: not UTF-8"):
        import_sheet(study, bad, "responses")
    with pytest.raises(StudyError, match=r"line 2: expected 4 fields, got 2"):
        import_sheet(study, _sheet(tmp_path, HEAD + "P01,mood\n"), "responses")
    with pytest.raises(StudyError, match="header lacks column"):
        import_sheet(study, _sheet(tmp_path, "who,what\nP01,1\n"), "responses")
    (study / RESPONSES).write_text("participant,block,trial,condition,response,recorded_at,source\nP01,mo")
    with pytest.raises(StudyError, match=r"responses.csv: line 2: expected 7 fields"):
        load_study(study)


def test_questionnaire_import_checks_items_and_scores(study, tmp_path):
    head = "participant,item,score\n"
    with pytest.raises(StudyError, match=r"score 6 outside 1..5"):
        import_sheet(study, _sheet(tmp_path, head + "P01,engaging,6\n"), "questionnaire")
    with pytest.raises(StudyError, match="unknown item 'fun'"):
        import_sheet(study, _sheet(tmp_path, head + "P01,fun,3\n"), "questionnaire")
    assert import_sheet(study, _sheet(tmp_path, head + "P01,engaging,5\nP02,engaging,4\n"), "questionnaire") == 2
    assert [a.score for a in load_study(study).answers] == [5, 4]


def test_entry_appends_each_answer_and_resumes_after_an_interruption(study):
    said = []
    answers = iter(["2", "nonsense", "operator", "q"])
    assert enter(study, "P01", ask=lambda _: next(answers), say=said.append) == 2
    assert any("not an answer" in s for s in said)
    first = (study / RESPONSES).read_bytes()

    def eof(_):
        raise EOFError

    assert enter(study, "P01", ask=eof, say=said.append) == 0  # Ctrl-D: nothing lost, nothing added
    more = iter(["model", "op", "1", "2", "3", "4", "5", "4", "3"])
    assert enter(study, "P01", ask=lambda _: next(more), say=said.append) == 9
    assert (study / RESPONSES).read_bytes().startswith(first)  # recorded answers never rewritten
    s = load_study(study)
    assert [r.trial for r in s.responses if r.block == "operator"] == [1, 2, 3, 4]
    assert len(s.responses) == 8 and not s.pending("P01") and len(s.answers) == 3
    with pytest.raises(StudyError, match="not in the schedule"):
        enter(study, "P42", ask=eof, say=said.append)
    assert parse_choice("sh", ("happy", "sad", "angry", "shy")) == "shy"
    assert parse_choice("s", ("happy", "sad", "angry", "shy")) is None  # ambiguous prefix


def _paper_answers(study):
    """Sheets reproducing the paper's operator matrix (22/40 and 22/40 correct) and perfect moods."""
    s = load_study(study)
    rows = []
    for i, pid in enumerate(s.schedule.participants):
        for t in s.schedule.of(pid, "operator"):
            k = [u.trial for u in s.schedule.of(pid, "operator") if u.condition == t.condition].index(t.trial)
            right = (2 * i + k) % 40 < 22 if t.condition == "operator" else (2 * i + k + 7) % 40 < 22
            other = "model" if t.condition == "operator" else "operator"
            rows.append(f"{pid},operator,{t.trial},{t.condition if right else other}")
        for t in s.schedule.of(pid, "mood"):
            rows.append(f"{pid},mood,{t.trial},{t.condition}")
    return HEAD + "\n".join(rows) + "\n"


def test_analysis_reproduces_the_paper_check_and_writes_a_report(study, tmp_path):
    import_sheet(study, _sheet(tmp_path, _paper_answers(study)), "responses")
    likert = "participant,item,score\n" + "".join(f"P{i + 1:02d},engaging,{5 if i < 18 else 4}\n" for i in range(20))
    import_sheet(study, _sheet(tmp_path, likert, "q.csv"), "questionnaire")
    r = analyze_dir(study)
    op = r["blocks"]["operator"]
    assert op["counts"] == [[22, 18], [18, 22]] and op["accuracy"]["k"] == 44 and op["accuracy"]["n"] == 80
    assert op["accuracy"]["p_value"] == pytest.approx(0.434, abs=1e-3)
    assert op["equivalence"]["equivalent"] and op["independence"]["test"] == "Fisher's exact test"
    mood = r["blocks"]["mood"]
    assert mood["accuracy"]["p"] == 1.0 and all(c["p_holm"] < 0.001 for c in mood["per_class"].values())
    assert r["questionnaire"]["engaging"]["mean"] == pytest.approx(4.9) and r["complete"]
    out = tmp_path / "rep" / "report.md"
    assert main(["study", "report", str(study), "--out", str(out)]) == 0
    text = out.read_text()
    assert "44 were correct (55.0%, 95% Clopper-Pearson CI [43.5, 66.2]" in text and "p = 0.434" in text
    assert (tmp_path / "rep" / "report_operator_confusion.png").stat().st_size > 1000
    assert (tmp_path / "rep" / "report_likert.png").exists()


def test_cli_schedule_analyze_and_errors(tmp_path, capsys):
    d = tmp_path / "cli"
    assert main(["study", "schedule", "paper", "--participants", "12", "--seed", "5", "--out", str(d)]) == 0
    assert "operator: 6 orders, used 2, 2, 2, 2, 2, 2 times" in capsys.readouterr().out
    assert json.loads((d / "schedule.json").read_text())["seed"] == 5
    assert main(["study", "schedule", "paper", "--out", str(d)]) == 2  # never overwritten
    assert "already exists" in capsys.readouterr().err
    (tmp_path / "s.csv").write_text(HEAD + "P01,mood,1,bored\n")
    assert main(["study", "import", str(d), str(tmp_path / "s.csv")]) == 2
    assert "line 2, field 'response': unknown label 'bored'" in capsys.readouterr().err
    assert main(["study", "analyze", str(d), "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["responses"] == 0
    assert main(["study", "power", "--target", "paper-operator", "--participants", "10", "--sims", "50",
                 "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["rows"][0]["trials"] == 40


def _no_constant(name):
    raise AssertionError(f"bare {name} in the JSON output: not valid JSON")


def test_analyze_json_of_a_block_without_answers_is_strict_json(tmp_path, capsys):
    """Issue 21: `study analyze --json` printed bare NaN (a block's proportion and intervals with no
    answers), which Python reads but JSON parsers refuse; now null."""
    d = tmp_path / "empty"
    assert main(["study", "schedule", "paper", "--participants", "12", "--out", str(d)]) == 0
    capsys.readouterr()
    assert main(["study", "analyze", str(d), "--json"]) == 0
    out = capsys.readouterr().out
    assert "NaN" not in out and "Infinity" not in out
    result = json.loads(out, parse_constant=_no_constant)
    block = result["blocks"]["operator"]
    assert block["trials"] == 0 and block["accuracy"] is None  # was NaN


def test_cli_simulate_refuses_a_missing_checkpoint_before_any_rollout(tmp_path, capsys):
    assert main(["study", "simulate", "--checkpoint", str(tmp_path / "none"), "--data", str(tmp_path),
                 "--out", str(tmp_path / "sim")]) == 2
    assert "checkpoint" in capsys.readouterr().err and not (tmp_path / "sim").exists()


def test_the_interval_labels_follow_alpha(study, tmp_path, capsys):
    """`study analyze --alpha 0.1` computes 90% Clopper-Pearson intervals: the sentences say 90% (and the
    TOST's 1 - 2 alpha = 80%), not 95% (issue 21); alpha outside (0, 0.5) is refused by the argument layer."""
    import_sheet(study, _sheet(tmp_path, _paper_answers(study)), "responses")
    assert main(["study", "analyze", str(study), "--alpha", "0.1"]) == 0
    out = capsys.readouterr().out
    assert "44 were correct (55.0%, 90% Clopper-Pearson CI" in out and "(80% CI" in out and "95% Clopper" not in out
    assert "Per presented class (accuracy, 90% CI" in out
    assert main(["study", "analyze", str(study)]) == 0
    out = capsys.readouterr().out
    assert "95% Clopper-Pearson CI [43.5, 66.2]" in out and "(90% CI" in out
    for bad in ("0.5", "0", "1.5", "nan"):
        assert main(["study", "analyze", str(study), "--alpha", bad]) == 2
        assert "--alpha: expected a finite number in (0, 0.5)" in capsys.readouterr().err


def test_a_non_utf8_byte_is_named_by_line_and_column(study, tmp_path, capsys):
    """Issue 20: the refusal used to say only "invalid continuation byte at byte 3082"; it names the line and
    the column (in characters, after a multi-byte UTF-8 letter too) where the bad byte is, in the library and
    on the command line, and nothing is appended."""
    rows = "".join(f"P{i:02d},mood,1,happy\n" for i in range(1, 11))  # lines 2..11
    bad = tmp_path / "latin1.csv"
    # line 12: "P11,mood,1," then "é" (fine, UTF-8), then "s" and a Latin-1 "é" (0xe9 before "d": invalid)
    bad.write_bytes(HEAD.encode() + rows.encode() + "P11,mood,1,é".encode() + b"s\xe9d\n")
    offset = len(HEAD.encode() + rows.encode() + "P11,mood,1,é".encode()) + 1
    with pytest.raises(StudyError) as e:
        import_sheet(study, bad, "responses")
    assert (e.value.line, e.value.column) == (12, 14)
    assert (f"line 12, column 14: corrupt file: not UTF-8 text (byte 0xe9: invalid continuation byte, at byte "
            f"{offset} of the file)") in str(e.value)
    assert main(["study", "import", str(study), str(bad)]) == 2
    assert "latin1.csv: line 12, column 14: corrupt file: not UTF-8" in capsys.readouterr().err
    assert not (study / RESPONSES).exists()
    # a byte-order mark (Excel's "CSV UTF-8") is not counted: the same line and column, the file offset + 3
    bom = tmp_path / "bom.csv"
    bom.write_bytes(b"\xef\xbb\xbf" + bad.read_bytes())
    with pytest.raises(StudyError, match=rf"line 12, column 14: .* at byte {offset + 3} of") as e:
        import_sheet(study, bom, "responses")
    # the first line, first column
    first = tmp_path / "first.csv"
    first.write_bytes(b"\xffparticipant,block,trial,response\n")
    with pytest.raises(StudyError, match=r"first.csv: line 1, column 1: corrupt file: not UTF-8 text \(byte 0xff"):
        import_sheet(study, first, "responses")


def test_a_non_utf8_protocol_is_named_by_line_and_column(tmp_path):
    from studies.protocol import load_protocol

    path = tmp_path / "lab.toml"
    path.write_bytes(b'[study]\nname = "caf\xe9"\n')
    with pytest.raises(StudyError, match=r"lab.toml: line 2, column 12: corrupt file: not UTF-8 text"):
        load_protocol(path)


def test_an_edited_protocol_is_refused_naming_what_changed(study, tmp_path, capsys):
    """Issue 20: an edited margin used to be accepted silently and changed the result. The schedule records
    the protocol's values; every command that reads the study refuses, naming the key and both values."""
    assert import_sheet(study, _sheet(tmp_path, HEAD + "P01,operator,1,model\nP01,mood,1,happy\n"),
                        "responses") == 2
    before = json.dumps(analyze_dir(study)["blocks"])
    meta = json.loads((study / "schedule.json").read_text())
    assert meta["protocol_values"]["block"][0]["equivalence_margin"] == 0.15
    path = study / "protocol.toml"
    original = path.read_text()
    edited = original.replace("equivalence_margin = 0.15", "equivalence_margin = 0.25")
    assert edited != original
    path.write_text(edited)
    with pytest.raises(StudyError) as e:
        load_study(study)
    assert e.value.path == str(path)
    msg = str(e.value)
    assert "changed since the schedule was written" in msg and "block[1].equivalence_margin 0.15 -> 0.25" in msg
    assert meta["protocol_sha256"][:12] in msg
    assert main(["study", "analyze", str(study)]) == 2
    assert "block[1].equivalence_margin 0.15 -> 0.25" in capsys.readouterr().err
    assert main(["study", "report", str(study), "--out", str(study / "report.md")]) == 2
    assert not (study / "report.md").exists()
    # several changes: a value, a list, an added key
    path.write_text(original.replace("participants = 20", "participants = 24")
                    .replace('conditions = ["happy", "sad", "angry", "shy"]', 'conditions = ["happy", "sad"]')
                    .replace("trial_seconds = 60", "trial_seconds = 60\nequivalence_margin = 0.2"))
    with pytest.raises(StudyError) as e:
        load_study(study)
    assert ('block[2].conditions ["happy", "sad", "angry", "shy"] -> ["happy", "sad"]; block[2].equivalence_margin '
            'added (= 0.2); study.participants 20 -> 24') in str(e.value)
    # only a comment: still refused (the hash is the record), and the message says no value changed
    path.write_text("# a note\n" + original)
    with pytest.raises(StudyError, match="only comments or layout differ, no value"):
        load_study(study)
    path.write_text(original)  # restored: accepted, the same result
    assert json.dumps(analyze_dir(study)["blocks"]) == before


def test_an_old_schedule_with_only_the_hash_says_the_hash_differs(study):
    meta_path = study / "schedule.json"
    meta = json.loads(meta_path.read_text())
    del meta["protocol_values"]  # as schedules were written before issue 20
    meta_path.write_text(json.dumps(meta))
    assert load_study(study).protocol.sha256 == meta["protocol_sha256"]  # unchanged: accepted
    path = study / "protocol.toml"
    path.write_text(path.read_text().replace("trial_seconds = 30", "trial_seconds = 45"))
    with pytest.raises(StudyError, match=r"records protocol_sha256 \w{12}\.\.\., the file's is \w{12}\.\.\.\): "
                                         r"schedule.json records only the hash"):
        load_study(study)
