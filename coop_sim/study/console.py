"""The experimenter console and the participant's questionnaire page (``coop-sim study console``).

A small aiohttp app on loopback: ``/`` is the experimenter's console (participant code, the order,
start / pause / abort / repeat a drive, end the session early with a reason: stopped for motion
sickness, withdrawn, excluded; close the session for the next participant, progress, the drive's injection feedback: live from the
service's LSL markers with ``--lsl``, else when the drive ends; timestamped notes), ``/participant`` the participant's page on the GUI screen (the consent text,
the questionnaires before the first drive, the instructions before a block, the questionnaires
after a drive and after the last; mouse, keys or a gamepad). Both pages are static files
(``study/templates/console.html``, ``participant.html``) that speak the JSON API below. The
session's state is :mod:`coop_sim.study.session` (on disk at every change), a drive's process is
:mod:`coop_sim.study.live`. Requests must name a loopback host; a POST from another site's page
(an ``Origin`` that is not this console) is refused.
"""

from __future__ import annotations

import asyncio
import json
import re
import socket
from pathlib import Path
from typing import Any

from aiohttp import web

from coop_sim.contracts.errors import CoopSimError
from coop_sim.results import parquet_io
from coop_sim.study import dataset, live, participant_page
from coop_sim.study.model import STAGES, Study
from coop_sim.study.session import Session, open_session

PAGES = Path(__file__).parent / "templates"
FEEDBACK_KINDS = ("button", "selection", "selection_rejected", "injection", "injection_rejected", "injection_released")


class Console:
    """The console's state: the study, at most one participant's session, at most one drive running."""

    def __init__(self, study: Study, out: Path, runner: live.RunnerConfig) -> None:
        if runner.kind == "headless" and any(c.layers == "off" for c in study.conditions):
            raise CoopSimError(
                f"study {study.name!r} has drives without the GUI's layers, which the headless runner cannot realise (it shows no GUI); "
                "use --runner live, or pilot the layers factor with coop-sim study simulate"
            )
        self.study, self.layout, self.runner = study, dataset.StudyLayout(out.resolve()), runner
        dataset.keep_protocol(
            self.layout, study.file, study.file_sha256, [q.file for q in study.questionnaires], study.session.consent_file
        )
        self.session: Session | None = None
        self.drive: live.DriveProcess | None = None
        self.aborted = False
        self.feedback: list[dict[str, Any]] = []
        self.markers: Any = None
        if runner.kind == "live" and runner.lsl:  # the drive's presses and injections as they happen
            from coop_sim.study.lsl_outlet import MarkerFeed

            self.markers = MarkerFeed(runner.session)

    def open(self, code: str) -> Session:
        if self.drive is not None:
            raise CoopSimError("a drive is running; abort it before changing the participant")
        self.session = open_session(self.study, self.layout, code)
        return self.session

    def close(self) -> None:
        """Close the participant's session (it stays on disk: opening the code again resumes it);
        not while a drive runs or its answers are due (they would be nobody's)."""
        self.check()  # a drive that has just ended is recorded first
        if self.drive is not None:
            raise CoopSimError(f"drive {self.drive.drive.number} is running; abort it or let it end before closing the session")
        s = self.session
        if s is not None and s.outcome is None:
            due = [d.number for d in s.drives if s.states[d.number].status == "done" and s.pending_questionnaires(d.number)]
            if due:
                raise CoopSimError(
                    f"drive {due[0]}'s questionnaires are not answered yet (the participant's page); close the session after them"
                )
        self.session, self.feedback = None, []

    def need_session(self) -> Session:
        if self.session is None:
            raise CoopSimError("no participant: enter a participant code first")
        return self.session

    def start(self, number: int | None) -> None:
        s = self.need_session()
        if self.drive is not None:
            raise CoopSimError(f"drive {self.drive.drive.number} is running; abort it first")
        if number is None:
            nxt = s.next_drive()
            if nxt is None:
                raise CoopSimError(f"participant {s.code} has done every drive")
            number = nxt.number
        pending = [
            d.number for d in s.drives if d.number < number and s.pending_questionnaires(d.number) and s.states[d.number].status == "done"
        ]
        if pending:
            raise CoopSimError(f"drive {pending[0]}'s questionnaires are not answered yet (the participant's page)")
        d = s.begin(number)
        self.aborted, self.feedback = False, []
        attempt = s.states[number].attempts
        info = {
            "participant": s.code, "drive": number, "attempt": attempt, "block": d.block, "condition": d.condition.label,
            "factor_mode": d.condition.mode, "factor_layers": d.condition.layers, "practice": d.practice, "study": self.study.name,
            "study_sha256": self.study.file_sha256,
        }  # fmt: skip
        self.drive = live.DriveProcess(self.runner, d, live.attempt_dir(self.layout.root, s.code, number, attempt), info)

    def finish(self, status: str, reason: str) -> None:
        """End the participant's session early (a running drive is aborted first, to be repeated if
        the session is ever resumed: it is not)."""
        s = self.need_session()
        if self.drive is not None:
            self.abort()
        s.finish(status, reason)

    def abort(self) -> None:
        if self.drive is None:
            raise CoopSimError("no drive is running")
        self.aborted = True
        self.drive.stop()
        self.check()

    def check(self) -> None:
        """Called often: a drive that ended is recorded (its files into the dataset, or why it failed)."""
        proc, s = self.drive, self.session
        if self.markers is not None:
            for m in self.markers.take():
                if m.get("kind") == "drive_start":
                    self.feedback = []
                elif m.get("kind") in FEEDBACK_KINDS:
                    self.feedback.append({k: m.get(k) for k in ("t_s", "kind", "vehicle_id", "reason")})
        if proc is None or s is None or proc.poll() is None:
            return
        self.drive = None
        number = proc.drive.number
        files = live.run_files(self.runner, proc.out)
        if self.aborted:
            s.end(number, "interrupted", "aborted by the experimenter; repeat it")
        elif proc.poll() == 0 and files is not None:
            d = proc.drive
            cols = {"scenario": d.scenario, "mode": d.condition.mode, "seed": d.seed, "condition": d.condition.label, "block": d.block}
            dataset.write_drive_run(self.layout, s.code, number, files, cols, live.session_file(self.runner, proc.out))
            ev = parquet_io.read_columns(files["events"], ["t_s", "kind", "vehicle_id", "reason"])
            self.feedback = [r for r in dataset.rows(ev) if r["kind"] in FEEDBACK_KINDS]
            s.end(number, "done")
        else:
            s.end(number, "failed", proc.error_text())

    def participant_view(self) -> dict[str, Any]:
        """What the participant's page shows now (:func:`coop_sim.study.participant_page.view`)."""
        return participant_page.view(self.study, self.session, self.drive is not None)

    def state(self) -> dict[str, Any]:
        s = self.session
        base: dict[str, Any] = {"study": self.study.name, "title": self.study.title, "participant": None}
        if s is None:
            return base
        rows = [self._row(s, d.number) for d in s.drives]
        nxt = s.next_drive()
        done = sum(r["status"] == "done" for r in rows)
        return {
            **base, "participant": {"code": s.code, "number": s.number, "group": s.order_group}, "drives": rows,
            "running": None if self.drive is None else self.drive.drive.number, "paused": bool(self.drive and self.drive.paused),
            "next": None if nxt is None else nxt.number, "progress": {"done": done, "total": len(rows)},
            "notes": s.notes, "feedback": self.feedback, "break": s.current_break(),
            "consent": None if not self.study.session.consent else (s.consent or {}).get("answer", "not answered yet"),
            "outcome": s.outcome, "analysed": s.analysed,
            "stages": {k: {"questionnaires": list(self.study.session.before if k == "before" else self.study.session.after),
                           "answered": list(s.stage_answered[k])} for k in STAGES},
        }  # fmt: skip

    @staticmethod
    def _row(s: Session, number: int) -> dict[str, Any]:
        d, st = s.drive(number), s.states[number]
        return {
            "drive": number, "block": d.block, "condition": d.condition.label, "scenario": d.scenario, "seed": d.seed, "practice": d.practice,
            "questionnaires": list(d.questionnaires), "status": st.status, "attempts": st.attempts, "error": st.error, "answered": st.answered,
        }  # fmt: skip


LOOPBACK = ("127.0.0.1", "localhost", "[::1]")


def guard(request: web.Request) -> None:
    host = (request.host or "").rsplit(":", 1)[0]
    if host not in LOOPBACK:
        raise refuse(f"host {request.host!r}: the console answers on loopback only", web.HTTPForbidden)
    origin = request.headers.get("Origin")
    if request.method == "POST" and origin is not None and origin != f"{request.scheme}://{request.host}":
        raise refuse("a request from another site's page", web.HTTPForbidden)


#: What a request body may be: at most this many bytes, objects and lists nested at most this deep
#: (the answers are two deep); more is refused with a 4xx, never parsed into a 500.
MAX_BODY_BYTES = 64 * 1024
MAX_DEPTH = 4
ITEM_KEY = re.compile(r"[0-9]{1,4}")


def refuse(text: str, status: type[web.HTTPClientError] = web.HTTPBadRequest) -> web.HTTPClientError:
    """A refusal the pages show: ``{"error": text}``."""
    return status(text=json.dumps({"error": text}), content_type="application/json")


def _depth(value: Any) -> int:
    """How deep objects and lists nest in a parsed JSON value (without recursion)."""
    deepest, stack = 0, [(value, 1)]
    while stack:
        v, d = stack.pop()
        if isinstance(v, dict | list):
            deepest = max(deepest, d)
            stack.extend((c, d + 1) for c in (v.values() if isinstance(v, dict) else v))
    return deepest


def _no_constant(name: str) -> Any:
    raise ValueError(f"{name} is not a JSON number")


async def body_of(request: web.Request) -> dict[str, Any]:
    """The request's JSON object (an empty body is ``{}``), within the size and depth above."""
    try:
        raw = await request.read()
    except web.HTTPRequestEntityTooLarge as exc:
        error = json.dumps({"error": f"a request body of more than {MAX_BODY_BYTES // 1024} KiB"})
        raise web.HTTPRequestEntityTooLarge(
            MAX_BODY_BYTES, request.content_length or 0, text=error, content_type="application/json"
        ) from exc
    if not raw.strip():
        return {}
    try:
        body = json.loads(raw.decode("utf-8"), parse_constant=_no_constant)
    except RecursionError:
        raise refuse(f"a JSON body nested more than {MAX_DEPTH} deep") from None
    except ValueError:  # not JSON, not UTF-8, NaN or Infinity, an integer of thousands of digits
        raise refuse("expected a JSON object (UTF-8)") from None
    if not isinstance(body, dict):
        raise refuse("expected a JSON object")
    if _depth(body) > MAX_DEPTH:
        raise refuse(f"a JSON body nested more than {MAX_DEPTH} deep")
    return body


def given_field(body: dict[str, Any], key: str) -> Any:
    if key not in body:
        raise refuse(f"{key!r} missing")
    return body[key]


def whole(body: dict[str, Any], key: str) -> int:
    """A whole number as JSON has it (``1``; not ``1.5``, ``1.0``, ``true`` or ``"1"``)."""
    value = given_field(body, key)
    if not isinstance(value, int) or isinstance(value, bool):
        raise refuse(f"{key}: expected a whole number, got {json.dumps(value)[:40]}")
    return value


def text(body: dict[str, Any], key: str, limit: int) -> str:
    value = given_field(body, key)
    if not isinstance(value, str):
        raise refuse(f"{key}: expected a text, got {json.dumps(value)[:40]}")
    if len(value) > limit:
        raise refuse(f"{key}: {len(value)} characters, at most {limit}")
    return value


def answers(body: dict[str, Any]) -> dict[int, object]:
    """The answers' ``{"item": answer}`` (``answers``; ``positions`` is the older name, every item a
    whole number): item numbers as decimal keys; each answer is checked against its item's type by
    the questionnaire (:meth:`coop_sim.study.questionnaires.Questionnaire.check`)."""
    key = "answers" if "answers" in body or "positions" not in body else "positions"
    given = given_field(body, key)
    if not isinstance(given, dict):
        raise refuse(f"{key}: expected an object {{item: answer}}")
    out: dict[int, object] = {}
    for item in given:
        if not ITEM_KEY.fullmatch(item):
            raise refuse(f"{key}: item {json.dumps(item)[:40]} is not an item number")
        out[int(item)] = whole(given, item) if key == "positions" else given[item]
    return out


def _own_session(console: Console, body: dict[str, Any]) -> Session:
    code = text(body, "participant", 20)
    s = console.need_session()
    if code != s.code:  # a page left open from an earlier session
        raise CoopSimError(f"these answers are participant {code}'s, whose session is not open (now: {s.code}); reload the page")
    return s


def _answers(console: Console, body: dict[str, Any]) -> None:
    """The participant's page sends one questionnaire's answers: after a ``drive``, or of a ``stage``."""
    name = text(body, "questionnaire", 100)
    where = text(body, "stage", 10) if body.get("stage") is not None else whole(body, "drive")
    given = answers(body)
    s = _own_session(console, body)
    if isinstance(where, str):
        s.answer_stage(where, name, given)
    else:
        s.answer(where, name, given)


def _consent(console: Console, body: dict[str, Any]) -> None:
    agree = given_field(body, "agree")
    if not isinstance(agree, bool):
        raise refuse(f"agree: expected true or false, got {json.dumps(agree)[:40]}")
    _own_session(console, body).give_consent(agree)


def make_app(console: Console) -> web.Application:
    def act(fn: Any) -> Any:
        async def handler(request: web.Request) -> web.Response:
            guard(request)
            body = await body_of(request) if request.method == "POST" else {}
            try:
                fn(body)
            except (CoopSimError, ValueError) as exc:
                return web.json_response({"error": str(exc)}, status=400)
            return web.json_response(console.state())

        return handler

    def page(name: str) -> Any:
        async def handler(request: web.Request) -> web.FileResponse:
            guard(request)
            return web.FileResponse(PAGES / name, headers={"Cache-Control": "no-store"})

        return handler

    async def state(request: web.Request) -> web.Response:
        guard(request)
        console.check()
        return web.json_response(console.state())

    async def participant(request: web.Request) -> web.Response:
        guard(request)
        console.check()
        return web.json_response(console.participant_view())

    def pause(_: dict[str, Any]) -> None:
        if console.drive is None:
            raise CoopSimError("no drive is running")
        console.drive.pause()

    def resume(_: dict[str, Any]) -> None:
        if console.drive is None:
            raise CoopSimError("no drive is running")
        console.drive.resume()

    app = web.Application(client_max_size=MAX_BODY_BYTES)
    app.router.add_get("/", page("console.html"))
    app.router.add_get("/participant", page("participant.html"))
    app.router.add_get("/api/state", state)
    app.router.add_get("/api/participant", participant)
    app.router.add_post("/api/open", act(lambda b: console.open(text(b, "code", 20))))
    app.router.add_post("/api/start", act(lambda b: console.start(None if b.get("drive") is None else whole(b, "drive"))))
    app.router.add_post("/api/pause", act(pause))
    app.router.add_post("/api/resume", act(resume))
    app.router.add_post("/api/abort", act(lambda b: console.abort()))
    app.router.add_post("/api/close", act(lambda b: console.close()))
    app.router.add_post("/api/note", act(lambda b: console.need_session().note(text(b, "text", 2000))))
    app.router.add_post("/api/end_break", act(lambda b: console.need_session().end_break()))
    app.router.add_post("/api/answers", act(lambda b: _answers(console, b)))
    app.router.add_post("/api/consent", act(lambda b: _consent(console, b)))
    app.router.add_post("/api/end_session", act(lambda b: console.finish(text(b, "outcome", 20), text(b, "reason", 500))))

    async def watch(app: web.Application) -> Any:
        async def loop() -> None:
            while True:
                console.check()
                await asyncio.sleep(0.2)

        task = asyncio.create_task(loop())
        yield
        task.cancel()
        if console.drive is not None:  # Ctrl-C during a drive: stopped, and marked to be repeated
            console.aborted = True
            console.drive.stop()
            console.check()

    app.cleanup_ctx.append(watch)
    return app


def serve_console(console: Console, port: int, participant: str | None = None) -> int:
    """Serve on loopback ``port`` (0: a free one); the addresses printed are those of the port bound."""
    if participant:
        console.open(participant)
    try:
        sock = socket.create_server(("127.0.0.1", port))
    except OSError as exc:
        raise CoopSimError(f"--port {port}: {exc.strerror or exc}; give another port (0: a free one)") from None
    base = f"http://127.0.0.1:{sock.getsockname()[1]}"
    print(
        f"study console: {base}/ (experimenter), participant's page: {base}/participant  (Ctrl-C stops; the same command resumes)",
        flush=True,
    )
    web.run_app(make_app(console), sock=sock, print=None, handle_signals=True)
    return 0
