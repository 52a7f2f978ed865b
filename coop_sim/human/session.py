"""Recorded gaze sessions (``gaze/*.gaze.jsonl``): read and written.

One JSON object per line; the first is the header ``{"schema": "coop.gaze-session/1", "scenario",
"description"}``, the others are messages with a ``topic`` ("gaze" or "button"). A live session
recorded by the service (``coop-sim serve --out``) adds per line ``delivered_us`` (the simulation
step the service took it in: a replay delivers it then), ``recorded_source`` and
``recorded_device_time_us`` (the live source and its device clock); ``device_time_us`` is then
the simulation time the service mapped it to.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from coop_sim.atomic import open_replacing
from coop_sim.contracts.errors import SessionError
from coop_sim.contracts.wire import SESSION_SCHEMA

#: The session a run used, kept beside its tables: ``RUN/session.gaze.jsonl`` (``coop-sim run --out``,
#: ``coop-sim serve --out``), ``OUT/session/<partition>/session.gaze.jsonl`` in a batch or a study dataset.
SESSION_FILE = "session.gaze.jsonl"


@dataclass(frozen=True, slots=True, kw_only=True)
class Session:
    scenario: str
    description: str
    messages: tuple[tuple[str, dict[str, Any]], ...]
    """(topic, message) in device-time order."""


def read_session(path: Path) -> Session:
    """A recorded session; a file that is not one raises :class:`SessionError` naming the line."""
    try:
        text = Path(path).read_text(encoding="utf-8")
    except FileNotFoundError:
        raise SessionError(f"{path}: no such gaze session file; give a .gaze.jsonl file (e.g. gaze/s2_sports_car.gaze.jsonl)") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise SessionError(f"{path}: cannot read it as UTF-8 text ({exc}); give a .gaze.jsonl file") from None
    lines = [(i, ln) for i, ln in enumerate(text.splitlines(), 1) if ln.strip()]
    if not lines:
        raise SessionError(f"{path}: empty gaze session; its first line must be a {SESSION_SCHEMA} header")

    def obj(i: int, ln: str) -> dict[str, Any]:
        try:
            m = json.loads(ln)
        except (ValueError, RecursionError) as exc:
            raise SessionError(f"{path}:{i}: not JSON ({exc}); each line is one JSON object") from None
        if not isinstance(m, dict):
            raise SessionError(f"{path}:{i}: a JSON {type(m).__name__}, expected an object")
        return m

    header = obj(*lines[0])
    if header.get("schema") != SESSION_SCHEMA:
        raise SessionError(f"{path}:{lines[0][0]}: the first line must be a header with schema {SESSION_SCHEMA!r}")
    msgs = []
    for i, ln in lines[1:]:
        m = obj(i, ln)
        topic = m.pop("topic", None)
        if topic not in ("gaze", "button"):
            raise SessionError(f"{path}:{i}: topic must be gaze or button, got {topic!r}")
        t = m.get("device_time_us")
        if isinstance(t, bool) or not isinstance(t, int) or not 0 <= t < 2**62:
            raise SessionError(f"{path}:{i}: device_time_us must be a non-negative integer (microseconds), got {t!r}")
        d = m.get("delivered_us", t)
        if isinstance(d, bool) or not isinstance(d, int) or not 0 <= d < 2**62:
            raise SessionError(f"{path}:{i}: delivered_us must be a non-negative integer (microseconds), got {d!r}")
        msgs.append((topic, m))
    msgs.sort(key=lambda tm: delivery_us(tm[1]))
    return Session(scenario=str(header.get("scenario", "")), description=str(header.get("description", "")), messages=tuple(msgs))


def delivery_us(message: dict[str, Any]) -> int:
    """When a replay delivers a message: at ``delivered_us`` (a recorded live session: the step the
    live service took it in), else at its ``device_time_us``."""
    return int(message.get("delivered_us", message.get("device_time_us", 0)))


def write_session(path: Path, session: Session) -> None:
    """Write ``path`` whole or not at all (:mod:`coop_sim.atomic`: nothing is left on a full disk)."""
    with open_replacing(path) as f:
        f.write(json.dumps({"schema": SESSION_SCHEMA, "scenario": session.scenario, "description": session.description}) + "\n")
        for topic, m in session.messages:
            f.write(json.dumps({"topic": topic, **m}) + "\n")
