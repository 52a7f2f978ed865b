"""A live participant's session: pseudonymous code, order, drive states and notes, kept on disk.

The session file ``OUT/sessions/<code>.json`` is rewritten atomically at every change (a drive
started, finished, aborted; a note; answers), so a crash or Ctrl-C loses nothing that happened:
drives done stay done, a drive that was running is marked ``interrupted`` when the session is
opened again and can be repeated. Opening the same code again resumes the session. Every change
also rewrites the participant's ``drives`` rows and its ``participants`` row
(:mod:`coop_sim.study.dataset`): nothing identifying is stored, only the code.

The session's stages, in order (the study's ``[session]``): consent (the participant agrees to the
study's text before anything; declining ends the session, ``declined``, with no data), the
questionnaires ``before`` the first drive, the drives with their questionnaires and breaks, the
questionnaires ``after`` the last drive; then the session is ``complete``. The experimenter may end
it early at any time with a reason (:meth:`Session.finish`): ``stopped`` (motion sickness),
``withdrawn`` (the participant asked), ``excluded``; a stop rule (a score above its threshold, as
the answers come in) stops it by itself. Every ending is recorded with its reason and who ended it,
in the session file, in a note and in the ``participants`` row, whose ``analysed`` says whether the
data (always kept) go into the analysis, as the study's ``[session] withdrawn``/``stopped`` say.
"""

from __future__ import annotations

import hashlib
import json
import os
import re
import time
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

from coop_sim.contracts.errors import ScenarioError
from coop_sim.study import dataset
from coop_sim.study.design import Drive, condition_order, schedule
from coop_sim.study.model import STAGES, Study
from coop_sim.study.questionnaires import Questionnaire
from coop_sim.study.responses import answer_row

SCHEMA = "coop.study-session/1"
#: A pseudonymous code: up to four letters then one to six digits (P07, S0123, 42).
CODE = re.compile(r"[A-Za-z]{0,4}[0-9]{1,6}")


def check_code(code: str) -> str:
    """The code if it is pseudonymous; a name or an e-mail address is refused with the fix."""
    if "@" in code:
        raise ScenarioError(
            f"participant code {code!r} looks like an e-mail address; give a pseudonymous code such as P07, never an address"
        )
    if not CODE.fullmatch(code):
        raise ScenarioError(
            f"participant code {code!r} is not a pseudonymous code; give up to four letters and one to six digits such as P07 (never a name)"
        )
    return code.upper()


@dataclass(slots=True)
class DriveState:
    drive: int
    status: str = "planned"
    """planned, running, done (its files complete), failed (the run raised), interrupted (stopped midway: repeat it)."""
    attempts: int = 0
    started_unix_s: float | None = None
    ended_unix_s: float | None = None
    error: str = ""
    answered: list[str] = field(default_factory=list)
    """Questionnaires answered after this drive."""


@dataclass(slots=True)
class Session:
    study: Study
    layout: dataset.StudyLayout
    code: str
    number: int
    drives: list[Drive]
    states: dict[int, DriveState]
    notes: list[dict[str, Any]]
    consent: dict[str, Any] | None = None
    """``answer`` (``agreed``, ``declined``), ``unix_s``, ``sha256`` of the text agreed to; None: not asked yet."""
    outcome: dict[str, Any] | None = None
    """How the session ended: ``status`` (one of :data:`~coop_sim.study.model.OUTCOMES`), ``reason``,
    ``by`` (``participant``, ``experimenter``, ``rule``), ``unix_s``; None while it goes on."""
    stage_answered: dict[str, list[str]] = field(default_factory=lambda: {k: [] for k in STAGES})
    breaks: list[dict[str, Any]] = field(default_factory=list)
    """The breaks the study's ``[pauses]`` give (after a drive that is done, before the next):
    ``after_drive``, ``start_unix_s``, ``planned_s``, ``end_unix_s`` (None while it lasts) and
    ``ended`` (``elapsed``, or ``early`` when the experimenter ended it)."""

    @property
    def path(self) -> Path:
        return session_path(self.layout, self.code)

    @property
    def order_group(self) -> int:
        return condition_order(self.study, self.number)[0]

    def drive(self, number: int) -> Drive:
        for d in self.drives:
            if d.number == number:
                return d
        raise ScenarioError(f"drive {number}: participant {self.code} has drives {self.drives[0].number}..{self.drives[-1].number}")

    def next_drive(self) -> Drive | None:
        """The first drive not done (planned, interrupted or failed), in the participant's order."""
        return next((d for d in self.drives if self.states[d.number].status != "done"), None)

    def pending_questionnaires(self, number: int) -> list[str]:
        return [q for q in self.drive(number).questionnaires if q not in self.states[number].answered]

    @property
    def consent_due(self) -> bool:
        """The study asks consent and the participant has not answered yet."""
        return bool(self.study.session.consent) and self.consent is None

    def pending_stage(self, stage: str) -> list[str]:
        """The questionnaires of the session's stage ``before`` or ``after`` not answered yet."""
        names = self.study.session.before if stage == "before" else self.study.session.after
        return [q for q in names if q not in self.stage_answered[stage]]

    @property
    def analysed(self) -> bool:
        """Whether this participant's data go into the analysis (they are kept either way)."""
        status = self.outcome["status"] if self.outcome else "in progress"
        plan = self.study.session
        return {"declined": "exclude", "excluded": "exclude", "withdrawn": plan.withdrawn, "stopped": plan.stopped}.get(status) != "exclude"

    def _must_be_open(self) -> None:
        if self.outcome is not None:
            raise ScenarioError(f"participant {self.code}'s session has ended ({self.outcome['status']}: {self.outcome['reason']})")
        if self.consent_due:
            raise ScenarioError(f"participant {self.code} has not answered the consent yet (the participant's page)")

    def give_consent(self, agree: bool) -> None:
        """The participant's answer to the consent text; declining ends the session (no drive, no data)."""
        if not self.study.session.consent:
            raise ScenarioError(f"study {self.study.name!r} asks no consent ([session] consent)")
        if self.consent is not None:
            raise ScenarioError(f"participant {self.code} has answered the consent already ({self.consent['answer']})")
        now = time.time()
        sha = hashlib.sha256(self.study.session.consent.encode()).hexdigest()
        self.consent = {"answer": "agreed" if agree else "declined", "unix_s": now, "sha256": sha}
        if not agree:
            self.outcome = {"status": "declined", "reason": "the participant did not agree to the consent text", "by": "participant",
                            "unix_s": now}  # fmt: skip
            self.notes.append({"unix_s": now, "drive": None, "text": "session ended: the participant did not agree to the consent text"})
        self.save()

    def finish(self, status: str, reason: str, by: str = "experimenter") -> dict[str, Any]:
        """End the session early: ``stopped``, ``withdrawn`` or ``excluded``, with a reason (never
        while a drive runs: abort it first). A complete or stopped session may still be withdrawn or
        excluded afterwards (the participant asks later, or is found ineligible)."""
        if status not in ("stopped", "withdrawn", "excluded"):
            raise ScenarioError(f"{status!r}: a session is ended early as stopped, withdrawn or excluded")
        if not reason.strip():
            raise ScenarioError(f"{status}: give the reason (it is recorded)")
        if any(st.status == "running" for st in self.states.values()):
            raise ScenarioError(f"participant {self.code}: a drive is running; abort it first")
        if self.outcome is not None and (self.outcome["status"] not in ("complete", "stopped") or status == "stopped"):
            raise ScenarioError(f"participant {self.code}'s session has ended already ({self.outcome['status']})")
        now = time.time()
        self.outcome = {"status": status, "reason": reason.strip(), "by": by, "unix_s": now}
        self.notes.append({"unix_s": now, "drive": None, "text": f"session {status} by the {by}: {reason.strip()}"})
        self.save()
        return self.outcome

    @property
    def sickness_stopped(self) -> bool:
        """Stopped (motion sickness, by the experimenter or a rule): the questionnaires ``after``
        the last drive are still asked, so the SSQ's after is the one at the stop."""
        return self.outcome is not None and self.outcome["status"] == "stopped"

    def _stop_rules(self, q: Questionnaire, rows: list[dict[str, Any]]) -> None:
        if self.outcome is not None:
            return
        scores = q.scores({r["item"]: r["position"] if r["value"] is None else r["value"] for r in rows if r["score"] is not None})
        for rule in self.study.session.stop_rules:
            v = scores.get(rule.score) if rule.questionnaire == q.name else None
            if v is not None and v > rule.above:
                self.finish("stopped", f"stop rule: {q.name} {rule.score} {v:.2f} above {rule.above:g}", by="rule")
                return

    def _complete_if_done(self) -> None:
        done = self.next_drive() is None and not any(self.pending_questionnaires(d.number) for d in self.drives)
        if self.outcome is None and done and not self.pending_stage("after"):
            self.outcome = {"status": "complete", "reason": "every stage done", "by": "participant", "unix_s": time.time()}

    # ------------------------------------------------------------------ changes (each persisted)

    def begin(self, number: int) -> Drive:
        """Mark drive ``number`` running (a repeat clears what it left); refused during a break."""
        drive = self.drive(number)
        state = self.states[number]
        self._must_be_open()
        before = self.pending_stage("before")
        if before:
            raise ScenarioError(f"participant {self.code} has not answered {before[0]!r} yet, which comes before the first drive")
        if any(s.status == "running" for s in self.states.values()):
            raise ScenarioError(f"participant {self.code}: a drive is running; abort it first")
        b = self.current_break()
        if b is not None:
            raise ScenarioError(
                f"participant {self.code} is on a break after drive {b['after_drive']} ({b['remaining_s']:.0f} of "
                f"{b['planned_s']:.0f} s left); wait, or end the break early from the console"
            )
        if state.attempts:
            dataset.clear_drive(self.layout, self.code, number)
        state.status, state.attempts, state.error, state.answered = "running", state.attempts + 1, "", []
        state.started_unix_s, state.ended_unix_s = time.time(), None
        self.save()
        return drive

    def end(self, number: int, status: str, error: str = "") -> None:
        """Record how drive ``number`` ended; a drive done begins the break its study gives after it
        (once its questionnaires are answered; none after the last drive)."""
        state = self.states[number]
        state.status, state.error, state.ended_unix_s = status, error, time.time()
        if status == "done" and not self.pending_questionnaires(number):
            self._begin_break(number, state.ended_unix_s)
        self._complete_if_done()
        self.save()

    def _begin_break(self, number: int, now: float) -> None:
        pause = self.drive(number).pause_after_s
        if pause > 0 and self.next_drive() is not None:
            self.breaks.append({"after_drive": number, "start_unix_s": now, "planned_s": pause, "end_unix_s": None, "ended": None})

    def current_break(self, now: float | None = None) -> dict[str, Any] | None:
        """The break that is on at ``now`` (default: the wall clock), with ``remaining_s``; None if none.
        A break whose time is up is recorded as ended then (``elapsed``)."""
        now = time.time() if now is None else now
        if not self.breaks or self.breaks[-1]["end_unix_s"] is not None:
            return None
        b = self.breaks[-1]
        due = b["start_unix_s"] + b["planned_s"]
        if now >= due:
            b["end_unix_s"], b["ended"] = due, "elapsed"
            self.save()
            return None
        return {**b, "remaining_s": due - now}

    def end_break(self, now: float | None = None) -> dict[str, Any]:
        """The experimenter ends the break early (recorded, with a note)."""
        now = time.time() if now is None else now
        b = self.current_break(now)
        if b is None:
            raise ScenarioError("no break is on")
        last = self.breaks[-1]
        last["end_unix_s"], last["ended"] = now, "early"
        self.notes.append(
            {"unix_s": now, "drive": None, "text": f"break after drive {b['after_drive']} ended early by the experimenter "
             f"after {now - b['start_unix_s']:.0f} of {b['planned_s']:.0f} s"}
        )  # fmt: skip
        self.save()
        return last

    def note(self, text: str) -> dict[str, Any]:
        running = [n for n, s in self.states.items() if s.status == "running"]
        entry = {"unix_s": time.time(), "drive": running[0] if running else None, "text": text}
        self.notes.append(entry)
        self.save()
        return entry

    def _checked(self, q: Questionnaire, given: dict[int, object]) -> list[dict[str, Any]]:
        """Every item's answer checked (:meth:`Questionnaire.check`), as rows; one missing or extra refused."""
        items = {i.number for i in q.items}
        extra = sorted(set(given) - items)
        if extra:
            raise ScenarioError(f"{q.name}: no item {extra[0]}; its items are {min(items)}..{max(items)}")
        missing = sorted(items - set(given))
        if missing:
            raise ScenarioError(f"{q.name}: item {missing[0]} unanswered; answer every item")
        return [answer_row(q.name, q.check(n, given[n])) for n in sorted(given)]

    def answer(self, number: int, questionnaire: str, given: dict[int, object]) -> None:
        """Store the answers to one questionnaire after drive ``number`` (raw positions or values,
        scores beside). Only after a drive that is done; answering the same questionnaire again
        replaces its answers. A stop rule on it may end the session."""
        d = self.drive(number)
        q = self.study.questionnaire(questionnaire)
        self._must_be_open()
        if questionnaire not in d.questionnaires:
            raise ScenarioError(f"drive {number} has no questionnaire {questionnaire!r}; it has {', '.join(d.questionnaires) or 'none'}")
        status = self.states[number].status
        if status != "done":
            raise ScenarioError(f"drive {number} is {status}: its questionnaires are answered once it is done")
        new = self._checked(q, given)
        old = [r for r in dataset.rows(_read_file(self.layout.responses_path(self.code, number))) if r["questionnaire"] != questionnaire]
        extra = {"block": d.block, "condition": d.condition.label, "synthetic": False}
        dataset.write_responses(
            self.layout, self.code, number, [{**r, **extra} for r in (old + [dict(x) for x in new])], self.study.file_sha256
        )
        if questionnaire not in self.states[number].answered:
            self.states[number].answered.append(questionnaire)
            if not self.pending_questionnaires(number):  # the rest starts when the answers are in
                self._begin_break(number, time.time())
        self._complete_if_done()
        self.save()
        self._stop_rules(q, new)

    def answer_stage(self, stage: str, questionnaire: str, given: dict[int, object]) -> None:
        """Store the answers to a questionnaire of the session's stage ``before`` (after consent,
        before the first drive starts) or ``after`` (once every drive is done)."""
        if stage not in STAGES:
            raise ScenarioError(f"stage {stage!r}: the session's stages are {', '.join(STAGES)}")
        if not (stage == "after" and self.sickness_stopped):  # a session stopped for sickness still takes its after-SSQ
            self._must_be_open()
        names = self.study.session.before if stage == "before" else self.study.session.after
        if questionnaire not in names:
            raise ScenarioError(f"the {stage} stage has no questionnaire {questionnaire!r}; it has {', '.join(names) or 'none'}")
        if stage == "before" and any(st.attempts for st in self.states.values()):
            raise ScenarioError("the drives have begun: the questionnaires before the first drive are closed")
        if stage == "after" and self.next_drive() is not None and not self.sickness_stopped:
            raise ScenarioError(f"drive {self.next_drive().number} is not done: the questionnaires after the last drive come after it")  # type: ignore[union-attr]
        q = self.study.questionnaire(questionnaire)
        new = self._checked(q, given)
        path = self.layout.stage_responses_path(self.code, stage)
        old = [r for r in dataset.rows(_read_file(path)) if r["questionnaire"] != questionnaire]
        rows = [{**{k: v for k, v in r.items() if k != "stage"}, "synthetic": False} for r in old + [dict(x) for x in new]]
        dataset.write_stage_responses(self.layout, self.code, stage, rows, self.study.file_sha256)
        if questionnaire not in self.stage_answered[stage]:
            self.stage_answered[stage].append(questionnaire)
        self._complete_if_done()
        self.save()
        self._stop_rules(q, new)

    def save(self) -> None:
        data = {
            "schema": SCHEMA, "code": self.code, "number": self.number, "study_sha256": self.study.file_sha256,
            "drives": [asdict(s) for s in self.states.values()], "notes": self.notes,
            "breaks": self.breaks, "consent": self.consent, "outcome": self.outcome, "stage_answered": self.stage_answered,
        }  # fmt: skip
        self.path.parent.mkdir(parents=True, exist_ok=True)
        tmp = self.path.with_name(f".{self.path.name}.tmp")
        tmp.write_text(json.dumps(data, indent=1))
        os.replace(tmp, self.path)
        dataset.write_drives(self.layout, self.code, [self._drive_row(d) for d in self.drives], self.study.file_sha256)
        dataset.write_participant(self.layout, self.code, self._participant_row(), self.study.file_sha256)

    def _participant_row(self) -> dict[str, Any]:
        group, order = condition_order(self.study, self.number)
        return {
            "order_group": group, "order": ",".join(self.study.conditions[i].label for i in order), "style": None, "synthetic": False,
            "study": self.study.name, "study_sha256": self.study.file_sha256,
            "consent": None if self.consent is None else self.consent["answer"],
            "status": "in progress" if self.outcome is None else self.outcome["status"],
            "status_reason": None if self.outcome is None else self.outcome["reason"], "analysed": self.analysed,
        }  # fmt: skip

    def _drive_row(self, d: Drive) -> dict[str, Any]:
        s = self.states[d.number]
        return {
            "drive": d.number, "block": d.block, "condition": d.condition.label, "mode": d.condition.mode, "layers": d.condition.layers,
            "scenario": d.scenario, "seed": d.seed, "repetition": d.repetition, "practice": d.practice, "status": s.status,
            "attempts": s.attempts,
            "run": "", "error": s.error or None, "order_group": self.order_group, "questionnaires": ",".join(d.questionnaires),
            "synthetic": False, "session_start_s": None, "session_end_s": None,
            "wall_time_s": (s.ended_unix_s - s.started_unix_s) if s.ended_unix_s and s.started_unix_s else None,
            "started_at": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime(s.started_unix_s)) if s.started_unix_s else None,
        }  # fmt: skip


def _read_file(path: Path) -> dict[str, list[Any]]:
    from coop_sim.results import parquet_io

    return parquet_io.read_columns(path) if path.exists() else {}


def session_path(layout: dataset.StudyLayout, code: str) -> Path:
    return layout.root / "sessions" / f"{code}.json"


def open_session(study: Study, layout: dataset.StudyLayout, code: str) -> Session:
    """The participant's session: resumed from its file (a running drive marked interrupted), or a
    new one with the next participant number (its order group follows from it)."""
    code = check_code(code)
    path = session_path(layout, code)
    if path.exists():
        data = json.loads(path.read_text())
        if data.get("schema") != SCHEMA or data.get("study_sha256") != study.file_sha256:
            raise ScenarioError(f"{path}: a session of another study or format; give another --out")
        states = {int(s["drive"]): DriveState(**s) for s in data["drives"]}
        session = Session(
            study, layout, code, int(data["number"]), schedule(study, int(data["number"])), states, list(data["notes"]),
            consent=data.get("consent"), outcome=data.get("outcome"),
            stage_answered={k: list(data.get("stage_answered", {}).get(k, [])) for k in STAGES}, breaks=list(data.get("breaks", [])),
        )  # fmt: skip
        for s in session.states.values():
            if s.status == "running":
                s.status, s.error = "interrupted", "the session stopped during the drive; repeat it"
        session.save()
        return session
    number = len(list((layout.root / "sessions").glob("*.json"))) + 1
    drives = schedule(study, number)
    session = Session(study, layout, code, number, drives, {d.number: DriveState(d.number) for d in drives}, [])
    session.save()
    return session
