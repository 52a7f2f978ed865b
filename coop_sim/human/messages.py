"""The driver's input on the wire: gaze samples and button presses, parsed and validated.

A gaze sample ``{"schema": "coop.gaze/1", "source", "seq", "device_time_us", "panel", "x_px", "y_px",
"valid"}`` and a button event ``{"schema": "coop.button/1", "source", "seq", "device_time_us"}``
(JSON, units in the names). ``source`` names the bridge (optional, default ""): sequence numbers are
per source, so one source's messages never shadow another's. The device clock of a recorded session
is the simulation clock (microseconds), so a replay is deterministic.

Every field is checked (types, finite numbers, integers within +-2**53, pixels inside the panel,
payload size and nesting through :func:`coop_sim.transport.payload.decode`); a message that fails
raises :class:`~coop_sim.transport.payload.BadMessage` with a short reason.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

from coop_sim.contracts.errors import MessageError
from coop_sim.contracts.wire import BUTTON_SCHEMA, GAZE_SCHEMA
from coop_sim.human.display import Display
from coop_sim.transport.payload import MAX_INT, BadMessage, boolean, decode, integer, name, number, schema

__all__ = [
    "BUTTON_SCHEMA",
    "GAZE_SCHEMA",
    "BadMessage",
    "ButtonPress",
    "GazeSample",
    "MessageError",
    "button_message",
    "gaze_message",
    "parse_button",
    "parse_gaze",
]


@dataclass(frozen=True, slots=True, kw_only=True)
class GazeSample:
    seq: int
    t_s: float
    panel: str
    x_px: float
    y_px: float
    valid: bool
    source: str = ""


@dataclass(frozen=True, slots=True, kw_only=True)
class ButtonPress:
    seq: int
    t_s: float
    source: str = ""


#: Pixels of an invalid sample (the tracker lost the eyes) may lie off the panel, within this.
MAX_OFF_PANEL_PX = 1e5


def parse_gaze(payload: dict[str, Any] | bytes | str, display: Display) -> GazeSample:
    m = decode(payload, "gaze")
    schema(m, GAZE_SCHEMA)
    source, seq, t_us = name(m, "source"), integer(m, "seq"), sim_time_us(m)
    panel = m.get("panel")
    names = [p.name for p in display.panels]
    if not isinstance(panel, str) or panel not in names:
        raise BadMessage("unknown panel", f"panel must be one of {names}")
    p = display.panel(panel)
    valid = boolean(m, "valid")
    if valid:
        x, y = number(m, "x_px", 0.0, p.width_px), number(m, "y_px", 0.0, p.height_px)
    else:
        x, y = number(m, "x_px", -MAX_OFF_PANEL_PX, MAX_OFF_PANEL_PX), number(m, "y_px", -MAX_OFF_PANEL_PX, MAX_OFF_PANEL_PX)
    return GazeSample(source=source, seq=seq, t_s=t_us * 1e-6, panel=panel, x_px=x, y_px=y, valid=valid)


def parse_button(payload: dict[str, Any] | bytes | str) -> ButtonPress:
    m = decode(payload, "button")
    schema(m, BUTTON_SCHEMA)
    return ButtonPress(source=name(m, "source"), seq=integer(m, "seq"), t_s=sim_time_us(m) * 1e-6)


def sim_time_us(m: dict[str, Any]) -> int:
    """The message's time on the simulation clock: ``sim_time_us`` where the service mapped a live
    device clock (:mod:`coop_sim.human.clocks`), else ``device_time_us`` (a replay: device = simulation time)."""
    device = integer(m, "device_time_us", 0, MAX_INT)
    return integer(m, "sim_time_us", 0, MAX_INT) if "sim_time_us" in m else device


def gaze_message(s: GazeSample) -> dict[str, Any]:
    m = {"schema": GAZE_SCHEMA, "seq": s.seq, "device_time_us": round(s.t_s * 1e6), "panel": s.panel,
         "x_px": round(s.x_px, 2), "y_px": round(s.y_px, 2), "valid": s.valid}  # fmt: skip
    return {**m, "source": s.source} if s.source else m


def button_message(b: ButtonPress) -> dict[str, Any]:
    m = {"schema": BUTTON_SCHEMA, "seq": b.seq, "device_time_us": round(b.t_s * 1e6)}
    return {**m, "source": b.source} if b.source else m
