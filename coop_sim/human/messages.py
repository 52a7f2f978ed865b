"""The driver's input on the wire: gaze samples and button presses, parsed and validated.

A gaze sample ``{"schema": "coop.gaze/1", "seq", "device_time_us", "panel", "x_px", "y_px", "valid"}``
and a button event ``{"schema": "coop.button/1", "seq", "device_time_us"}`` (JSON, units in the
names). The device clock of a recorded session is the simulation clock (microseconds), so a replay
is deterministic. A message that is not of this form raises :class:`MessageError`.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass
from typing import Any

from coop_sim.contracts.errors import MessageError
from coop_sim.contracts.wire import BUTTON_SCHEMA, GAZE_SCHEMA
from coop_sim.human.display import Display

__all__ = [
    "BUTTON_SCHEMA",
    "GAZE_SCHEMA",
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


def parse_gaze(payload: dict[str, Any] | bytes | str, display: Display) -> GazeSample:
    m = _load(payload)
    if m.get("schema") != GAZE_SCHEMA:
        raise MessageError(f"schema {m.get('schema')!r}, expected {GAZE_SCHEMA!r}")
    seq, t_us = _int(m, "seq"), _sim_time_us(m)
    panel = m.get("panel")
    names = [p.name for p in display.panels]
    if panel not in names:
        raise MessageError(f"panel {panel!r} not one of {names}")
    p = display.panel(panel)
    x, y = _num(m, "x_px"), _num(m, "y_px")
    valid = m.get("valid")
    if not isinstance(valid, bool):
        raise MessageError("valid must be true or false")
    if valid and not (0 <= x <= p.width_px and 0 <= y <= p.height_px):
        raise MessageError(f"pixel ({x}, {y}) outside the {p.width_px}x{p.height_px} panel")
    return GazeSample(seq=seq, t_s=t_us * 1e-6, panel=panel, x_px=x, y_px=y, valid=valid, source=_source(m))


def parse_button(payload: dict[str, Any] | bytes | str) -> ButtonPress:
    m = _load(payload)
    if m.get("schema") != BUTTON_SCHEMA:
        raise MessageError(f"schema {m.get('schema')!r}, expected {BUTTON_SCHEMA!r}")
    return ButtonPress(seq=_int(m, "seq"), t_s=_sim_time_us(m) * 1e-6, source=_source(m))


def _sim_time_us(m: dict[str, Any]) -> int:
    """The message's time on the simulation clock: ``sim_time_us`` where the service mapped a live
    device clock (:mod:`coop_sim.human.clocks`), else ``device_time_us`` (a replay: device = simulation time)."""
    _int(m, "device_time_us")
    return _int(m, "sim_time_us") if "sim_time_us" in m else _int(m, "device_time_us")


def _source(m: dict[str, Any]) -> str:
    src = m.get("source", "")
    if not isinstance(src, str):
        raise MessageError(f"source must be a string, got {src!r}")
    return src


def gaze_message(s: GazeSample) -> dict[str, Any]:
    return {"schema": GAZE_SCHEMA, "seq": s.seq, "device_time_us": round(s.t_s * 1e6), "panel": s.panel,
            "x_px": round(s.x_px, 2), "y_px": round(s.y_px, 2), "valid": s.valid}  # fmt: skip


def button_message(b: ButtonPress) -> dict[str, Any]:
    return {"schema": BUTTON_SCHEMA, "seq": b.seq, "device_time_us": round(b.t_s * 1e6)}


def _load(payload: dict[str, Any] | bytes | str) -> dict[str, Any]:
    if isinstance(payload, dict):
        return payload
    try:
        m = json.loads(payload)
    except (ValueError, UnicodeDecodeError) as exc:
        raise MessageError(f"not JSON: {exc}") from exc
    if not isinstance(m, dict):
        raise MessageError("not a JSON object")
    return m


def _int(m: dict[str, Any], key: str) -> int:
    v = m.get(key)
    if isinstance(v, bool) or not isinstance(v, int) or v < 0:
        raise MessageError(f"{key} must be a non-negative integer, got {v!r}")
    return v


def _num(m: dict[str, Any], key: str) -> float:
    v = m.get(key)
    if isinstance(v, bool) or not isinstance(v, int | float) or not math.isfinite(v):
        raise MessageError(f"{key} must be a finite number, got {v!r}")
    return float(v)
