"""Gaze input: message schema and validation, recorded sessions, and the selection of Eq. (1)-(2).

Messages (JSON, ``schema`` versioned, units in names): a gaze sample
``{"schema": "coop.gaze/1", "seq", "device_time_us", "panel", "x_px", "y_px", "valid"}`` and a
button event ``{"schema": "coop.button/1", "seq", "device_time_us"}``. The device clock of a
recorded session is the simulation clock (microseconds), so a replay is deterministic.

Recorded session (``gaze/*.gaze.jsonl``): one JSON object per line; the first is the header
``{"schema": "coop.gaze-session/1", "scenario", "description", "display"}``, the others are
messages with a ``topic`` ("gaze" or "button").

Selection (the paper's Eq. 1-2): for a button press, the valid samples of the window before it
give gaze rays (world frame, ego pose at each sample); for every perceived vehicle v,
``e_v = sin(alpha_v) = |ray x (v - eye)| / |v - eye|``, averaged over the samples, over the vehicles
with ``alpha_v`` in [0, pi/2] (in front of the eye along the ray). The smallest wins if it is below
``accept_sin`` and clearly below the runner-up; its side of the ego gives the lane-change direction.
"""

from __future__ import annotations

import json
import math
from collections import deque
from collections.abc import Iterable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from coop_sim.display import Display

GAZE_SCHEMA = "coop.gaze/1"
BUTTON_SCHEMA = "coop.button/1"
SESSION_SCHEMA = "coop.gaze-session/1"
#: Height of the point of a vehicle the driver looks at (its body's middle), by type.
LOOK_HEIGHT_M = {"truck": 1.8, "van": 1.2}
DEFAULT_LOOK_HEIGHT_M = 0.75


@dataclass(frozen=True, slots=True, kw_only=True)
class GazeSample:
    seq: int
    t_s: float
    panel: str
    x_px: float
    y_px: float
    valid: bool


@dataclass(frozen=True, slots=True, kw_only=True)
class ButtonPress:
    seq: int
    t_s: float


class MessageError(ValueError):
    """A message that is malformed, out of range or not of our schema (counted and dropped)."""


def parse_gaze(payload: dict[str, Any] | bytes | str, display: Display) -> GazeSample:
    m = _load(payload)
    if m.get("schema") != GAZE_SCHEMA:
        raise MessageError(f"schema {m.get('schema')!r}, expected {GAZE_SCHEMA!r}")
    seq, t_us = _int(m, "seq"), _int(m, "device_time_us")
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
    return GazeSample(seq=seq, t_s=t_us * 1e-6, panel=panel, x_px=x, y_px=y, valid=valid)


def parse_button(payload: dict[str, Any] | bytes | str) -> ButtonPress:
    m = _load(payload)
    if m.get("schema") != BUTTON_SCHEMA:
        raise MessageError(f"schema {m.get('schema')!r}, expected {BUTTON_SCHEMA!r}")
    return ButtonPress(seq=_int(m, "seq"), t_s=_int(m, "device_time_us") * 1e-6)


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


@dataclass(slots=True)
class InputStats:
    gaze: int = 0
    buttons: int = 0
    malformed: int = 0
    duplicate: int = 0
    out_of_order: int = 0


class HumanInput:
    """Validated, de-duplicated gaze history and button queue, fed on the loop thread.

    Gaze samples arriving out of order are re-sorted into the history (the selection window is by
    device time); a sample or press whose (source, seq) was seen already is dropped as a duplicate.
    """

    def __init__(self, display: Display, history_s: float = 2.0) -> None:
        self.display = display
        self.history_s = history_s
        self.samples: deque[GazeSample] = deque()
        self.presses: deque[ButtonPress] = deque()
        self.stats = InputStats()
        self._seen_gaze: set[int] = set()
        self._seen_button: set[int] = set()

    def add_gaze(self, payload: dict[str, Any] | bytes | str) -> None:
        try:
            s = parse_gaze(payload, self.display)
        except MessageError:
            self.stats.malformed += 1
            return
        if s.seq in self._seen_gaze:
            self.stats.duplicate += 1
            return
        self._seen_gaze.add(s.seq)
        self.stats.gaze += 1
        if self.samples and s.t_s < self.samples[-1].t_s:
            self.stats.out_of_order += 1
            items = sorted([*self.samples, s], key=lambda g: g.t_s)
            self.samples = deque(items)
        else:
            self.samples.append(s)
        while self.samples and self.samples[0].t_s < self.samples[-1].t_s - self.history_s:
            self.samples.popleft()

    def add_button(self, payload: dict[str, Any] | bytes | str) -> None:
        try:
            b = parse_button(payload)
        except MessageError:
            self.stats.malformed += 1
            return
        if b.seq in self._seen_button:
            self.stats.duplicate += 1
            return
        self._seen_button.add(b.seq)
        self.stats.buttons += 1
        self.presses.append(b)

    def window(self, t_press_s: float, window_s: float) -> list[GazeSample]:
        return [s for s in self.samples if t_press_s - window_s <= s.t_s <= t_press_s + 1e-9 and s.valid]


# --------------------------------------------------------------------------- selection


@dataclass(frozen=True, slots=True, kw_only=True)
class SelectionConfig:
    window_s: float = 0.3
    """Valid gaze samples of this long before the press are used."""
    accept_deg: float = 3.0
    """A vehicle farther than this from the gaze ray (angle seen from the eye) is not selected."""
    margin_ratio: float = 0.6
    """The best e_v must be below this fraction of the runner-up's (else: ambiguous) ..."""
    margin_abs_deg: float = 0.3
    """... unless it is at least this much better in angle."""


@dataclass(frozen=True, slots=True, kw_only=True)
class Candidate:
    vehicle_id: str
    x_m: float
    y_m: float
    z_m: float
    lane: int


@dataclass(frozen=True, slots=True, kw_only=True)
class Selection:
    vehicle_id: str | None
    reason: str
    """"selected" or why nothing was: no valid gaze, nothing near the gaze, ambiguous."""
    e_best: float = math.nan
    e_second: float = math.nan
    n_samples: int = 0
    scores: dict[str, float] = field(default_factory=dict)


def e_values(origin: np.ndarray, direction: np.ndarray, points: np.ndarray) -> np.ndarray:
    """Eq. (1): sin(alpha) between the ray and the eye->point vector; NaN behind (alpha > 90 deg)."""
    v = points - origin
    norm = np.linalg.norm(v, axis=1)
    cross = np.linalg.norm(np.cross(direction, v), axis=1)
    e = cross / np.maximum(norm, 1e-9)
    return np.where(v @ direction >= 0.0, e, np.nan)


def perpendicular_distances(origin: np.ndarray, direction: np.ndarray, points: np.ndarray) -> np.ndarray:
    """Plain distance of each point from the ray (the proximity-biased alternative to e_v)."""
    v = points - origin
    return np.where(v @ direction >= 0.0, np.linalg.norm(np.cross(direction, v), axis=1), np.nan)


def select(
    rays: Iterable[tuple[np.ndarray, np.ndarray]], candidates: list[Candidate], config: SelectionConfig, metric: str = "e_v"
) -> Selection:
    """Eq. (2): the candidate minimising the mean e_v over the rays (or plain distance, for comparison)."""
    rays = list(rays)
    if not rays:
        return Selection(vehicle_id=None, reason="no valid gaze")
    if not candidates:
        return Selection(vehicle_id=None, reason="nothing near the gaze", n_samples=len(rays))
    points = np.array([[c.x_m, c.y_m, c.z_m] for c in candidates])
    f = e_values if metric == "e_v" else perpendicular_distances
    scores = np.nanmean(np.array([f(o, d, points) for o, d in rays]), axis=0) if rays else np.full(len(candidates), np.nan)
    order = [i for i in np.argsort(np.where(np.isnan(scores), np.inf, scores)) if not math.isnan(scores[i])]
    named = {c.vehicle_id: float(s) for c, s in zip(candidates, scores, strict=True) if not math.isnan(s)}
    if not order:
        return Selection(vehicle_id=None, reason="nothing near the gaze", n_samples=len(rays), scores=named)
    best = float(scores[order[0]])
    second = float(scores[order[1]]) if len(order) > 1 else math.inf
    if metric == "e_v":
        if best > math.sin(math.radians(config.accept_deg)):
            return Selection(
                vehicle_id=None, reason="nothing near the gaze", e_best=best, e_second=second, n_samples=len(rays), scores=named
            )
        clear = best < config.margin_ratio * second or math.degrees(math.asin(min(second, 1.0)) - math.asin(best)) >= config.margin_abs_deg
        if not clear:
            return Selection(vehicle_id=None, reason="ambiguous", e_best=best, e_second=second, n_samples=len(rays), scores=named)
    return Selection(
        vehicle_id=candidates[order[0]].vehicle_id, reason="selected", e_best=best, e_second=second, n_samples=len(rays), scores=named
    )


# --------------------------------------------------------------------------- recorded sessions


@dataclass(frozen=True, slots=True, kw_only=True)
class Session:
    scenario: str
    description: str
    messages: tuple[tuple[str, dict[str, Any]], ...]
    """(topic, message) in device-time order."""


def read_session(path: Path) -> Session:
    lines = [ln for ln in path.read_text().splitlines() if ln.strip()]
    if not lines:
        raise ValueError(f"{path}: empty gaze session")
    header = json.loads(lines[0])
    if header.get("schema") != SESSION_SCHEMA:
        raise ValueError(f"{path}: first line must be a {SESSION_SCHEMA} header")
    msgs = []
    for i, ln in enumerate(lines[1:], 2):
        m = json.loads(ln)
        topic = m.pop("topic", None)
        if topic not in ("gaze", "button"):
            raise ValueError(f"{path}:{i}: topic must be gaze or button")
        msgs.append((topic, m))
    msgs.sort(key=lambda tm: tm[1].get("device_time_us", 0))
    return Session(scenario=header.get("scenario", ""), description=header.get("description", ""), messages=tuple(msgs))


def write_session(path: Path, session: Session) -> None:
    tmp = path.with_name(path.name + ".tmp")
    with tmp.open("w") as f:
        f.write(json.dumps({"schema": SESSION_SCHEMA, "scenario": session.scenario, "description": session.description}) + "\n")
        for topic, m in session.messages:
            f.write(json.dumps({"topic": topic, **m}) + "\n")
    tmp.replace(path)
