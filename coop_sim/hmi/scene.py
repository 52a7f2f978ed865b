"""Scene messages for the driver HMI: schema ``coop.scene/1`` on ``coop/v1/<session>/scene``.

One builder for both paths: the co-simulation service publishes :func:`scene_message` live
(:class:`ScenePublisher`, 10 Hz of simulation time), and :mod:`coop_sim.hmi.replay` rebuilds the same
messages from a finished run's Parquet files. Positions are road coordinates (``s_m`` along the
corridor, ``d_m`` left of the centre of main lane 0), SI units in every name. The page
(``services/hmi/``) draws exactly what a message says; it never computes a belief itself.

A message (JSON)::

    {"schema": "coop.scene/1", "seq": 12, "t_s": 1.2, "published_unix_ms": 1765664000123.4,
     "scenario": "s2_sports_car", "mode": "cooperative", "bridge_online": true, "layers": "on",
     "driver_layers": "off", "prediction_threshold": 0.5,
     "road": {"lane_width_m": 3.5, "ego_lane": 1, "lanes": [{"lane": 0, "centre_d_m": 0.0,
              "start_s_m": .., "end_s_m": ..}, ...], "ramp_sd_m": [[s, d], ...]},
     "ego": {"s_m", "d_m", "yaw_rad", "lane", "speed_mps", "accel_mps2", "length_m", "width_m",
             "indicator_left", "indicator_right", "brake_light", "behaviour"},
     "plan": {"behaviour": "left", "sd_m": [[s_ego, d_ego], [s, d] at each knot of the plan]} | null,
     "vehicles": [{"id", "vtype", "s_m", "d_m", "yaw_rad", "length_m", "width_m", "speed_mps",
                   "brake_light", "indicator_left", "indicator_right", "p_change_left", "p_change_right",
                   "predicted": "left" | "right" | null, "selected": bool}, ...]}

``vehicles`` holds what the system perceives (confirmed tracks, at their estimated position);
``brake_light`` and the indicators are SUMO's signals (the page blinks an indicator that is on);
``predicted`` is set where a lane-change probability reaches the threshold; ``selected`` marks a
vehicle whose lane change the driver injected (still active). ``layers`` is ``"off"`` in a study's
drive without the GUI's layers (the page then draws no plan, prediction arrow or selection, and the
message carries none); absent means ``"on"``. ``driver_layers = "on"``: the driver view shows them too (absent: off).
"""

from __future__ import annotations

import json
import math
import time
from collections.abc import Callable, Iterable, Mapping
from typing import Any

from coop_sim.contracts.wire import FEEDBACK_SCHEMA, SCENE_SCHEMA
from coop_sim.world.road import Corridor
from coop_sim.world.types import ControlRecord, WorldSnapshot

#: Whether the GUI shows its layers (plan, predicted lane changes, the driver's selection): a study factor.
LAYERS = ("on", "off")
VIEW_BEHIND_M = 80.0
VIEW_AHEAD_M = 300.0


def check_layers(layers: str, driver_layers: str, dash: str = "") -> None:
    """Refuse levels not in :data:`LAYERS`, and the driver view's layers in a drive without any (``dash="--"``: named as options)."""
    names = (f"{dash}layers", "--driver-layers" if dash else "driver_layers")
    for name, v in zip(names, (layers, driver_layers), strict=True):
        if v not in LAYERS:
            raise ValueError(f"{name} {v!r}: give one of {', '.join(LAYERS)}")
    if (layers, driver_layers) == ("off", "on"):
        raise ValueError(f"{names[0]} off with {names[1]} on: a drive without the GUI's layers has none to show in the driver view")


def _num(x: Any, default: float = 0.0) -> float:
    """A JSON-safe float (NaN/inf/None -> default)."""
    if x is None:
        return default
    x = float(x)
    return x if math.isfinite(x) else default


def road(corridor: Corridor, ego_s_m: float, ego_d_m: float) -> dict[str, Any]:
    """The lanes in view of the ego (clipped to ``VIEW_BEHIND_M`` / ``VIEW_AHEAD_M``)."""
    lo, hi = ego_s_m - VIEW_BEHIND_M, ego_s_m + VIEW_AHEAD_M
    lanes = []
    for lane in range(corridor.min_lane, corridor.main_lanes):
        start = corridor.lane_start_s_m.get(lane, 0.0)
        end = corridor.lane_end_s_m.get(lane, corridor.length_m)
        if end < lo or start > hi:
            continue
        lanes.append({"lane": lane, "centre_d_m": corridor.lane_centre_d(lane), "start_s_m": max(start, lo), "end_s_m": min(end, hi)})
    ramp = [[s, d] for s, d in corridor.ramp_sd_m]
    in_view = len(ramp) > 1 and ramp[0][0] < hi and ramp[-1][0] > lo
    return {
        "lane_width_m": corridor.lane_width_m,
        "ego_lane": corridor.lane_of_d(ego_d_m),
        "lanes": lanes,
        "ramp_sd_m": ramp if in_view else [],
    }


def predicted_direction(p_left: float | None, p_right: float | None, threshold: float) -> str | None:
    """The side of the red arrow: the more probable lane change at or above the threshold."""
    left, right = p_left or 0.0, p_right or 0.0
    if max(left, right) < threshold:
        return None
    return "left" if left >= right else "right"


def vehicle_entry(row: Mapping[str, Any], threshold: float) -> dict[str, Any]:
    """One perceived vehicle of a scene from a row with the columns of ``vehicles.parquet``."""
    s = row.get("est_s_m")
    d = row.get("est_d_m")
    p_left, p_right = row.get("p_change_left"), row.get("p_change_right")
    return {
        "id": row["vehicle_id"],
        "vtype": row["vtype"],
        "s_m": _num(s if s is not None else row["s_m"]),
        "d_m": _num(d if d is not None else row["d_m"]),
        "yaw_rad": _num(row["yaw_rad"]),
        "length_m": _num(row["length_m"], 4.5),
        "width_m": _num(row.get("width_m"), 1.8),
        "speed_mps": _num(row.get("est_speed_mps", row.get("speed_mps"))),
        "brake_light": bool(row.get("brake_light")),
        "indicator_left": bool(row.get("indicator_left")),
        "indicator_right": bool(row.get("indicator_right")),
        "p_change_left": _num(p_left),
        "p_change_right": _num(p_right),
        "predicted": predicted_direction(p_left, p_right, threshold),
        "selected": bool(row.get("injected")),
    }


def plan_entry(ego: Mapping[str, Any]) -> dict[str, Any] | None:
    """The planned trajectory as road points from the ego through the plan's knots (the recorded
    ``plan_s_m``/``plan_d_m``), or None when nothing plans (reactive mode)."""
    s_knots, d_knots = ego.get("plan_s_m"), ego.get("plan_d_m")
    if not s_knots or not d_knots or len(s_knots) != len(d_knots):
        return None
    points = [[_num(ego["s_m"]), _num(ego["d_m"])]] + [[_num(s), _num(d)] for s, d in zip(s_knots, d_knots, strict=True)]
    return {"behaviour": ego.get("behaviour") or "keep", "sd_m": points}


def scene_message(
    *,
    seq: int,
    t_s: float,
    scenario: str,
    mode: str,
    corridor: Corridor,
    ego: Mapping[str, Any],
    vehicles: Iterable[Mapping[str, Any]],
    bridge_online: bool | None,
    threshold: float,
    published_unix_ms: float | None = None,
    layers: str = "on",
    driver_layers: str = "off",
) -> dict[str, Any]:
    """A scene from the ego's row (``ego.parquet`` columns plus ``length_m``/``width_m``) and the
    vehicles' rows (``vehicles.parquet`` columns); only perceived vehicles in view are kept.

    ``layers = "off"`` (a study's drive without the GUI's layers): the message says so in its
    ``layers`` field, and carries no layer to draw either (no plan, no predicted lane change, no
    selected vehicle), so a page that ignored the flag would still show none. ``driver_layers``: see the module."""
    check_layers(layers, driver_layers)
    ego_s, ego_d = _num(ego["s_m"]), _num(ego["d_m"])
    lo, hi = ego_s - VIEW_BEHIND_M, ego_s + VIEW_AHEAD_M
    perceived = (vehicle_entry(v, threshold) for v in vehicles if v.get("track_confirmed"))
    shown = [e for e in perceived if lo <= e["s_m"] <= hi]
    if layers == "off":
        shown = [{**e, "predicted": None, "selected": False} for e in shown]
    return {
        "schema": SCENE_SCHEMA,
        "seq": seq,
        "t_s": round(t_s, 6),
        "published_unix_ms": published_unix_ms if published_unix_ms is not None else time.time() * 1e3,
        "scenario": scenario,
        "mode": mode,
        "bridge_online": bridge_online,
        "layers": layers,
        "driver_layers": driver_layers,
        "prediction_threshold": threshold,
        "road": road(corridor, ego_s, ego_d),
        "ego": {
            "s_m": ego_s,
            "d_m": ego_d,
            "yaw_rad": _num(ego["yaw_rad"]),
            "lane": int(ego["lane"]),
            "speed_mps": _num(ego["speed_mps"]),
            "accel_mps2": _num(ego["accel_mps2"]),
            "length_m": _num(ego.get("length_m"), 4.8),
            "width_m": _num(ego.get("width_m"), 1.9),
            "indicator_left": bool(ego["indicator_left"]),
            "indicator_right": bool(ego["indicator_right"]),
            "brake_light": bool(ego["brake_light"]),
            "behaviour": ego.get("behaviour"),
        },
        "plan": plan_entry(ego) if layers == "on" else None,
        "vehicles": shown,
    }


#: Limits of a scene the HMI accepts (a bigger or stranger one is counted and dropped).
MAX_VEHICLES, MAX_LANES, MAX_POINTS, MAX_TEXT = 500, 16, 400, 64
_VEHICLE_NUMBERS = ("s_m", "d_m", "yaw_rad", "length_m", "width_m")
_VEHICLE_OPTIONAL_NUMBERS = ("speed_mps", "p_change_left", "p_change_right")
_EGO_NUMBERS = ("s_m", "d_m", "yaw_rad", "speed_mps", "length_m", "width_m")
_EGO_FLAGS = ("indicator_left", "indicator_right", "brake_light")
_DIRECTIONS = (None, "left", "right")


class _Bad(Exception):
    """Why a received message cannot be drawn (``reason``: short, a count's key)."""

    def __init__(self, reason: str) -> None:
        super().__init__(reason)
        self.reason = reason


def _finite(obj: Mapping[str, Any], key: str, where: str, *, optional: bool = False, bound: float = 1e7) -> None:
    v = obj.get(key)
    if optional and v is None:
        return
    if isinstance(v, bool) or not isinstance(v, int | float) or not math.isfinite(v) or abs(v) > bound:
        raise _Bad(f"{where}.{key} not a finite number")


def _text(obj: Mapping[str, Any], key: str, where: str, *, optional: bool = False) -> None:
    v = obj.get(key)
    if optional and v is None:
        return
    if not isinstance(v, str) or len(v) > MAX_TEXT:
        raise _Bad(f"{where}.{key} not a text of at most {MAX_TEXT} characters")


def _flag(obj: Mapping[str, Any], key: str, where: str, *, optional: bool = False) -> None:
    v = obj.get(key)
    if not isinstance(v, bool) and not (optional and v is None):
        raise _Bad(f"{where}.{key} not true or false")


def _points(v: Any, where: str) -> None:
    if not isinstance(v, list) or len(v) > MAX_POINTS:
        raise _Bad(f"{where} not a list of at most {MAX_POINTS} points")
    for p in v:
        if not (
            isinstance(p, list)
            and len(p) == 2
            and all(isinstance(x, int | float) and not isinstance(x, bool) and math.isfinite(x) for x in p)
        ):
            raise _Bad(f"{where} has a point that is not [s, d]")


def _check_scene(m: Any) -> None:
    if not isinstance(m, dict):
        raise _Bad("not a JSON object")
    if m.get("schema") != SCENE_SCHEMA:
        raise _Bad("wrong schema")
    _finite(m, "t_s", "scene")
    _finite(m, "seq", "scene", optional=True, bound=2**53)
    _finite(m, "published_unix_ms", "scene", optional=True, bound=1e15)
    _finite(m, "prediction_threshold", "scene", optional=True)
    _text(m, "scenario", "scene", optional=True)
    _text(m, "mode", "scene", optional=True)
    _flag(m, "bridge_online", "scene", optional=True)
    if bad := [k for k in ("layers", "driver_layers") if m.get(k) not in (None, *LAYERS)]:
        raise _Bad(f"scene.{bad[0]} not on, off or absent")
    ego = m.get("ego")
    if not isinstance(ego, dict):
        raise _Bad("ego missing")
    for k in _EGO_NUMBERS:
        _finite(ego, k, "ego")
    _finite(ego, "accel_mps2", "ego", optional=True)
    _finite(ego, "lane", "ego", optional=True)
    for k in _EGO_FLAGS:
        _flag(ego, k, "ego")
    _text(ego, "behaviour", "ego", optional=True)
    road = m.get("road")
    if not isinstance(road, dict) or not isinstance(road.get("lanes"), list) or len(road["lanes"]) > MAX_LANES:
        raise _Bad(f"road.lanes missing or more than {MAX_LANES}")
    _finite(road, "lane_width_m", "road", optional=True)
    for lane in road["lanes"]:
        if not isinstance(lane, dict):
            raise _Bad("road.lanes has an entry that is not an object")
        for k in ("lane", "centre_d_m", "start_s_m", "end_s_m"):
            _finite(lane, k, "road.lanes")
    if road.get("ramp_sd_m") is not None:
        _points(road["ramp_sd_m"], "road.ramp_sd_m")
    plan = m.get("plan")
    if plan is not None:
        if not isinstance(plan, dict):
            raise _Bad("plan not an object")
        _text(plan, "behaviour", "plan", optional=True)
        _points(plan.get("sd_m"), "plan.sd_m")
    vehicles = m.get("vehicles")
    if not isinstance(vehicles, list) or len(vehicles) > MAX_VEHICLES:
        raise _Bad(f"vehicles missing or more than {MAX_VEHICLES}")
    for v in vehicles:
        if not isinstance(v, dict):
            raise _Bad("vehicles has an entry that is not an object")
        _text(v, "id", "vehicles")
        _text(v, "vtype", "vehicles")
        for k in _VEHICLE_NUMBERS:
            _finite(v, k, "vehicles")
        for k in _VEHICLE_OPTIONAL_NUMBERS:
            _finite(v, k, "vehicles", optional=True)
        _flag(v, "selected", "vehicles")
        for k in ("brake_light", "indicator_left", "indicator_right"):
            _flag(v, k, "vehicles", optional=True)
        if v.get("predicted") not in _DIRECTIONS:
            raise _Bad("vehicles.predicted not left, right or null")


def _check_feedback(m: Any) -> None:
    if not isinstance(m, dict):
        raise _Bad("not a JSON object")
    if m.get("schema") != FEEDBACK_SCHEMA:
        raise _Bad("wrong schema")
    _finite(m, "t_s", "feedback")
    _text(m, "reason", "feedback")
    _text(m, "selected", "feedback", optional=True)
    _finite(m, "published_unix_ms", "feedback", optional=True, bound=1e15)
    if m.get("direction") not in _DIRECTIONS:
        raise _Bad("feedback.direction not left, right or null")
    d = m.get("detail")
    if d is not None and (not isinstance(d, str) or len(d) > 1000):
        raise _Bad("feedback.detail not a text of at most 1000 characters")


def validate_scene(message: Any) -> str | None:
    """Why a received scene message cannot be drawn (a short reason: field and problem), or None
    when it can. Every field the page reads is checked: types, finite numbers within 1e7, texts of
    at most 64 characters, at most 500 vehicles, 16 lanes and 400 points per line (the HMI counts
    and drops bad ones)."""
    try:
        _check_scene(message)
    except _Bad as exc:
        return exc.reason
    return None


def validate_feedback(message: Any) -> str | None:
    """Why a received press-feedback message cannot be shown, or None."""
    try:
        _check_feedback(message)
    except _Bad as exc:
        return exc.reason
    return None


class ScenePublisher:
    """Loop observer of the co-simulation service: a scene every ``period_s`` of simulation time.

    ``publish`` takes the encoded message (the Zenoh publisher's ``put``); ``bridge_online`` says
    whether the eye-tracker bridge is there (None: no driver input in this mode).
    """

    def __init__(
        self, publish: Callable[[bytes], None], bridge_online: Callable[[], bool | None], period_s: float = 0.1,
        layers: str = "on", driver_layers: str = "off",
    ) -> None:  # fmt: skip
        check_layers(layers, driver_layers, "--")
        self.layers, self.driver_layers = layers, driver_layers
        self.publish = publish
        self.bridge_online = bridge_online
        self.period_s = period_s
        self.seq = 0
        self._next_t_s = 0.0
        self._corridor: Corridor | None = None
        self._scenario = ""
        self._mode = ""
        self._threshold = 0.5

    def on_start(self, scenario: Any, mode: str, corridor: Corridor) -> None:
        self._corridor, self._scenario, self._mode = corridor, scenario.name, mode
        self._threshold = scenario.prediction.display_threshold
        self._next_t_s = 0.0

    def on_end(self, end_reason: str) -> None:
        pass

    def on_event(self, event: Any) -> None:
        pass

    def on_step(self, snapshot: WorldSnapshot, record: ControlRecord, beliefs: Mapping[str, Mapping[str, Any]]) -> None:
        ego = snapshot.ego
        if ego is None or self._corridor is None or snapshot.t_s + 1e-9 < self._next_t_s:
            return
        self._next_t_s = snapshot.t_s + self.period_s - 1e-9
        ego_row = {
            "s_m": ego.s_m, "d_m": ego.d_m, "yaw_rad": ego.yaw_rad, "lane": self._corridor.lane_of_d(ego.d_m),
            "speed_mps": ego.speed_mps, "accel_mps2": ego.accel_mps2, "length_m": ego.length_m, "width_m": ego.width_m,
            "indicator_left": ego.signals.indicator_left, "indicator_right": ego.signals.indicator_right,
            "brake_light": ego.signals.brake_light,
            "behaviour": record.behaviour, "plan_s_m": record.plan_s_m, "plan_d_m": record.plan_d_m,
        }  # fmt: skip
        empty: dict[str, Any] = {}
        rows = [
            {
                **v._asdict(),
                "brake_light": v.signals.brake_light,
                "indicator_left": v.signals.indicator_left,
                "indicator_right": v.signals.indicator_right,
                **beliefs.get(v.vehicle_id, empty),
            }
            for v in snapshot.others
            if v.vehicle_id in beliefs
        ]
        self.seq += 1
        msg = scene_message(
            seq=self.seq, t_s=snapshot.t_s, scenario=self._scenario, mode=self._mode, corridor=self._corridor,
            ego=ego_row, vehicles=rows, bridge_online=self.bridge_online(), threshold=self._threshold,
            layers=self.layers, driver_layers=self.driver_layers,
        )  # fmt: skip
        self.publish(json.dumps(msg).encode())
