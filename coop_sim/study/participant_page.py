"""What the participant's page shows (``/api/participant``), in the session's order: the consent
text, the questionnaires before the first drive, a drive's questionnaires due, a break, the next
block's instructions, the questionnaires after the last drive, the end; each questionnaire with its
items' types and what each type needs. Pure: the console serves it."""

from __future__ import annotations

from typing import Any

from coop_sim.study.model import Study
from coop_sim.study.questionnaires import Questionnaire
from coop_sim.study.session import Session


def view(study: Study, s: Session | None, driving: bool) -> dict[str, Any]:
    """What the participant's page shows now, in the session's order: the consent, the
    questionnaires before the first drive, a drive's questionnaires due, a break, the next
    drive's instructions, the questionnaires after the last drive, the end."""
    if s is None:
        return {"kind": "wait", "text": study.instruction("welcome")}
    if s.sickness_stopped and s.pending_stage("after"):  # the SSQ after, at the stop
        return questionnaire_view(study.questionnaire(s.pending_stage("after")[0]), s.code, stage="after")
    if s.outcome is not None and s.outcome["status"] != "complete":
        return {"kind": "end", "participant": s.code, "text": "The session has ended. Thank you for your time."}
    if s.consent_due:
        return {"kind": "consent", "participant": s.code, "text": study.session.consent}
    before = s.pending_stage("before")
    if before:
        return questionnaire_view(study.questionnaire(before[0]), s.code, stage="before")
    for d in s.drives:
        if s.states[d.number].status == "done" and s.pending_questionnaires(d.number):
            return questionnaire_view(study.questionnaire(s.pending_questionnaires(d.number)[0]), s.code, drive=d.number)
    if driving:
        return {"kind": "driving", "text": ""}
    b = s.current_break()
    if b is not None:
        return {"kind": "break", "participant": s.code, "drive": b["after_drive"], "remaining_s": round(b["remaining_s"], 1),
                "planned_s": b["planned_s"], "text": "A break. Please rest; the next drive starts when it is over."}  # fmt: skip
    nxt = s.next_drive()
    if nxt is None:
        after = s.pending_stage("after")
        if after:
            return questionnaire_view(study.questionnaire(after[0]), s.code, stage="after")
        return {"kind": "end", "participant": s.code, "text": study.instruction("end")}
    key = "practice" if nxt.practice else nxt.condition.mode
    first = nxt.practice or nxt.number == 1 or s.drive(nxt.number - 1).block != nxt.block
    return {
        "kind": "wait",
        "text": study.instruction(key) if first else "",
        "welcome": study.instruction("welcome") if nxt.number == s.drives[0].number else "",
    }


def questionnaire_view(q: Questionnaire, code: str, drive: int | None = None, stage: str | None = None) -> dict[str, Any]:
    """A questionnaire as the participant's page renders it: each item with its type and what the
    type needs (a scale's anchors, a choice's options, a number's range, a text's length)."""
    items = [
        {"number": i.number, "kind": i.kind, "text": i.text, "left": i.left, "right": i.right, "options": list(i.options),
         "min": i.lo, "max": i.hi, "integer": i.integer, "max_chars": i.max_chars}
        for i in q.items
    ]  # fmt: skip
    return {"kind": "questionnaire", "participant": code, "drive": drive, "stage": stage, "name": q.name, "title": q.title,
            "instructions": q.instructions, "points": q.points, "anchors": list(q.anchors), "items": items}  # fmt: skip
