"""Protocols (TOML, errors naming file and field) and counterbalanced schedules."""

from __future__ import annotations

import itertools
from collections import Counter

import pytest

from studies.errors import StudyError
from studies.protocol import load_protocol, parse_protocol
from studies.schedule import make_schedule, williams_square
from studies.sheets import write_study

MINIMAL = """
[study]
name = "t"
participants = 4

[[block]]
id = "mood"
kind = "mood_recognition"
conditions = ["happy", "sad", "angry", "shy"]
trial_seconds = 60
"""


def test_the_paper_protocol():
    p = load_protocol("paper")
    assert p.participants == 20
    op, mood = p.blocks
    assert op.kind == "operator_recognition" and op.trials == 4 and op.trial_seconds == 30 and op.mood == "default"
    assert op.equivalence_margin == 0.15
    assert mood.conditions == ("happy", "sad", "angry", "shy") and mood.trial_seconds == 60 and mood.trials == 4
    assert [q.id for q in p.questions] == ["experience", "engaging", "reacting"] and p.questions[0].neutral == 3


@pytest.mark.parametrize(("edit", "field", "words"), [
    (('"shy"]', '"bored"]'), "block[1].conditions", "unknown mood 'bored'"),
    (("trial_seconds = 60", "trial_seconds = -1"), "block[1].trial_seconds", "positive"),
    (("trial_seconds = 60", 'trial_seconds = "long"'), "block[1].trial_seconds", "expected"),
    (('kind = "mood_recognition"', 'kind = "quiz"'), "block[1].kind", "unknown kind"),
    (("participants = 4", "participant = 4"), "study.participant", "unknown key"),
    (('id = "mood"\n', ""), "block[1].id", "missing"),
])
def test_bad_protocols_name_the_file_and_field(edit, field, words):
    with pytest.raises(StudyError) as e:
        parse_protocol(MINIMAL.replace(*edit), "lab.toml")
    assert e.value.field == field and words in str(e.value) and str(e.value).startswith("lab.toml:")


def test_bad_toml_and_missing_file(tmp_path):
    with pytest.raises(StudyError, match=r"lab.toml: invalid TOML.*line 3"):
        parse_protocol('[study]\nname = "x"\nparticipants = = 3\n', "lab.toml")
    with pytest.raises(StudyError, match="no such protocol file"):
        load_protocol(tmp_path / "nope.toml")


@pytest.mark.parametrize("n", [2, 3, 4, 5])
def test_williams_squares_are_balanced(n):
    rows = williams_square(n)
    assert len(rows) == (n if n % 2 == 0 else 2 * n)
    for pos in range(n):  # every condition in every position equally often
        assert len(set(Counter(r[pos] for r in rows).values())) == 1
    pairs = Counter((a, b) for r in rows for a, b in itertools.pairwise(r))
    assert len(pairs) == n * (n - 1) and len(set(pairs.values())) == 1  # every ordered pair equally often


def test_schedules_use_each_order_equally_and_are_seeded():
    p = load_protocol("paper")
    s = make_schedule(p, 24, seed=3)
    assert s.order_counts["mood"] == (6, 6, 6, 6) and s.order_counts["operator"] == (4,) * 6
    assert s.balanced("mood") and s.balanced("operator")
    for pid in s.participants:  # each participant: every mood once, each setting twice
        assert sorted(t.condition for t in s.of(pid, "mood")) == sorted(p.block("mood").conditions)
        assert Counter(t.condition for t in s.of(pid, "operator")) == {"operator": 2, "model": 2}
    first = Counter(t.condition for t in s.trials if t.block == "mood" and t.trial == 1)
    assert set(first.values()) == {6}
    assert make_schedule(p, 24, seed=3) == s and make_schedule(p, 24, seed=4) != s
    twenty = make_schedule(p, 20, seed=0)
    assert twenty.balanced("mood") and not twenty.balanced("operator")  # 20 is not a multiple of 6
    assert max(twenty.order_counts["operator"]) - min(twenty.order_counts["operator"]) == 1


def test_a_schedule_is_written_once(tmp_path):
    p = load_protocol("paper")
    write_study(tmp_path / "s", p, make_schedule(p, 4))
    before = (tmp_path / "s" / "schedule.csv").read_bytes()
    with pytest.raises(StudyError, match="already exists"):
        write_study(tmp_path / "s", p, make_schedule(p, 4, seed=9))
    assert (tmp_path / "s" / "schedule.csv").read_bytes() == before
