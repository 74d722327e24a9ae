"""Terminal entry of forced-choice answers, trial by trial, appending each answer as soon as it is given.

Run again after an interruption and it starts at the first trial without an answer; answers already
recorded are never asked again nor rewritten.
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

from studies.sheets import Answer, Response, Study, append_answers, append_responses, load_study, now

QUIT = ("q", "quit", "exit")


def parse_choice(text: str, labels: tuple[str, ...]) -> str | None:
    """A label from its name, a unique prefix, or its 1-based number; None if none matches."""
    t = text.strip().lower()
    if not t:
        return None
    if t.isdigit():
        i = int(t)
        return labels[i - 1] if 1 <= i <= len(labels) else None
    exact = [lab for lab in labels if lab.lower() == t]
    if exact:
        return exact[0]
    prefix = [lab for lab in labels if lab.lower().startswith(t)]
    return prefix[0] if len(prefix) == 1 else None


def enter(root: str | Path, participant: str, ask: Callable[[str], str] = input,
          say: Callable[[str], None] = print, questionnaire: bool = True) -> int:
    """Prompt for ``participant``'s remaining trials (then questionnaire items); returns answers recorded.

    ``ask`` returns the typed line (EOF or ``q`` stops, keeping everything entered so far).
    """
    study = load_study(root)
    if participant not in study.schedule.participants:
        from studies.errors import StudyError

        raise StudyError(study.root, f"participant {participant!r} is not in the schedule "
                         f"({study.schedule.participants[0]}..{study.schedule.participants[-1]})")
    recorded = 0
    pending = study.pending(participant)
    say(f"{participant}: {len(pending)} trial(s) to answer" + (" (q to stop)" if pending else ""))
    for t in pending:
        block = study.protocol.block(t.block)
        choices = "  ".join(f"{i + 1}) {lab}" for i, lab in enumerate(block.labels))
        say(f"[{t.block} {t.trial}/{block.trials}] run: {t.condition} for {t.seconds:g} s, then ask. {choices}")
        label = _ask_until(ask, say, lambda s, labels=block.labels: parse_choice(s, labels))
        if label is None:
            say(f"stopped; {recorded} answer(s) recorded, run again to continue")
            return recorded
        append_responses(study.root, [Response(participant, t.block, t.trial, t.condition, label, now(), "prompt")])
        recorded += 1
    if questionnaire:
        recorded += _questions(study, participant, ask, say)
    say(f"{participant}: done ({recorded} answer(s) recorded this session)")
    return recorded


def _questions(study: Study, participant: str, ask: Callable[[str], str], say: Callable[[str], None]) -> int:
    n = 0
    for item in study.pending_questions(participant):
        q = study.protocol.question(item)
        say(f"[questionnaire] \"{q.text}\" 1 (strongly disagree) .. {q.scale} (strongly agree)")

        def score(s: str, scale: int = q.scale) -> int | None:
            s = s.strip()
            return int(s) if s.isdigit() and 1 <= int(s) <= scale else None

        value = _ask_until(ask, say, score)
        if value is None:
            return n
        append_answers(study.root, [Answer(participant, q.id, value, now(), "prompt")])
        n += 1
    return n


def _ask_until(ask: Callable[[str], str], say: Callable[[str], None], parse: Callable[[str], object]):
    while True:
        try:
            text = ask("> ")
        except EOFError:
            return None
        if text.strip().lower() in QUIT:
            return None
        value = parse(text)
        if value is not None:
            return value
        say(f"not an answer: {text.strip()!r}")
