"""Run metrics for ``summary.parquet`` (pure numpy over the recorded columns).

Acceleration is SUMO's per-step value; jerk its finite difference over one step. Braking counts as
positive deceleration. NaN where a value does not exist (no lane change, no leader); the result
files store it as null (:mod:`coop_sim.results.parquet_io`).

**Kinematic need of a cut-in** (:func:`need_decel_mps2`): the least constant deceleration with
which the ego, braking from its state at the cut-in's start, keeps the safe gap
(:data:`SAFE_STANDSTILL_GAP_M` + :data:`SAFE_TIME_GAP_S` x its speed) behind the vehicle from the
moment the vehicle's body first overlaps the ego's laterally, as the run recorded it (the ego's
body where it was at the start: an ego that keeps its lane and brakes). The vehicle holds its
speed, and one braking at the start goes on braking so to a stop (the SSM definitions' constant
speeds, and no credit for an acceleration a follower cannot count on). It is what the situation
asked of an ego that reacted at once, beside what the ego did; its definitions are the metrics'
own, so it means the same whatever planner drove the run.

Conflicts (:mod:`coop_sim.results.conflicts`, between the bodies): ``min_ttc_s``, ``min_thw_s``,
``max_drac_mps2`` over the ego's steps, ``min_pet_s`` the least post-encroachment time of the run's
lane changes and merges (the ego's or another vehicle's, into the other's way).

Harm done to others: ``max_imposed_decel_mps2`` is the strongest braking of a vehicle whose
leader in SUMO's car following is the ego at that step (the ego columns ``imposed_*``), with that
vehicle (``max_imposed_vehicle_id``): a vehicle beside the ego that brakes to fall in behind it
for its own lane change, or not to pass it on the right (SUMO's LC2013), brakes for its own wishes,
not behind the ego; ``emergency_brakings`` counts other vehicles' episodes of braking
beyond their type's ``decel`` (``emergency_braking`` events), ``emergency_brakings_for_ego`` those
in which SUMO's leader of the braking vehicle was the ego; ``teleports`` and ``emergency_stops``
count SUMO's own.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from coop_sim.contracts.events import EventKind
from coop_sim.results.footprints import half_extent_d_m, heading_rad, lateral_gap_m, overlap_laterally

#: First braking is the first step decelerating harder than this (the summary column first_brake_t_s).
BRAKE_THRESHOLD_MPS2 = 1.0
#: The need is searched up to this (m/s^2, about 2 g: more than any car's tyres give); a need at
#: the cap means no braking restores the safe gap.
NEED_CAP_MPS2 = 20.0
#: How long after the cut-in's start the safe gap is checked (s), on a grid of this step (s).
NEED_HORIZON_S = 20.0
NEED_GRID_S = 0.05
#: The safe gap at standstill (m, bumper to bumper): the intelligent driver model's minimum gap s0
#: (Treiber, Hennecke & Helbing 2000, Phys. Rev. E 62, 1805, Table I), the minGap of the runs' cars
#: (sumo_nets/vtypes.add.xml): the room the drivers around the ego keep to a stopped leader.
SAFE_STANDSTILL_GAP_M = 2.0
#: The safe gap's time gap (s, of the ego's speed): half the 0.9 s below which German law fines a
#: time gap above 80 km/h (Bussgeldkatalog-Verordnung, Nr. 12.6); closer is a hazard, not a style.
SAFE_TIME_GAP_S = 0.5


def need_decel_mps2(
    gap_m: float,
    ego_speed_mps: float,
    leader_speed_mps: float,
    leader_accel_mps2: float,
    *,
    enter_s: float = 0.0,
    standstill_gap_m: float = SAFE_STANDSTILL_GAP_M,
    t_safe_s: float = SAFE_TIME_GAP_S,
) -> float:
    """The least constant deceleration (m/s^2, >= 0; at most :data:`NEED_CAP_MPS2`) with which the
    gap (bumper to bumper, ``gap_m`` now) stays at least ``standstill_gap_m + t_safe_s * v_ego``
    from ``enter_s`` on, the ego braking from ``ego_speed_mps`` (to a stop at most) and the leader
    holding its speed, or braking to a stop at ``leader_accel_mps2`` if that is negative."""
    t = np.arange(enter_s, max(enter_s, NEED_HORIZON_S) + 1e-9, NEED_GRID_S)
    vl = max(leader_speed_mps, 0.0)
    if leader_accel_mps2 < 0.0:
        tl = np.minimum(t, vl / -leader_accel_mps2)
        leader = vl * tl + 0.5 * leader_accel_mps2 * tl * tl
    else:
        leader = vl * t
    v0 = max(ego_speed_mps, 0.0)

    def keeps(decel: float) -> bool:
        if decel <= 0.0:
            v, s = np.full(len(t), v0), v0 * t
        else:
            tt = np.minimum(t, v0 / decel)
            v, s = v0 - decel * tt, v0 * tt - 0.5 * decel * tt * tt
        return bool(np.all(gap_m + leader - s >= standstill_gap_m + t_safe_s * v))

    if keeps(0.0):
        return 0.0
    if not keeps(NEED_CAP_MPS2):
        return NEED_CAP_MPS2
    lo, hi = 0.0, NEED_CAP_MPS2
    while hi - lo > 1e-3:
        mid = 0.5 * (lo + hi)
        lo, hi = (lo, mid) if keeps(mid) else (mid, hi)
    return hi


def entry_s(ego_d_m: float, ego_width_m: float, ego_length_m: float, actor: list[tuple[float, Any]]) -> float | None:
    """How long after the first of ``actor``'s states ((t_s, state) by time, the cut-in's start on)
    its body first overlaps laterally the ego's body at ``ego_d_m`` (the ego along the road; None:
    it never does in the run). The actor's heading comes from its lateral motion between states."""
    half_e = 0.5 * ego_width_m
    for j, (t, state) in enumerate(actor):
        if j + 1 < len(actor):
            (t1, nxt) = actor[j + 1]
            vd = (nxt.d_m - state.d_m) / (t1 - t) if t1 > t else 0.0
        else:
            vd = 0.0
        half_o = half_extent_d_m(state.length_m, state.width_m, heading_rad(state.speed_mps, vd))
        if overlap_laterally(lateral_gap_m(ego_d_m, half_e, state.d_m, half_o)):
            return t - actor[0][0]
    return None


def cut_in_columns(
    events: dict[str, list[Any]], ego: dict[str, list[Any]], vehicle_at: Any, ego_length_m: float, ego_width_m: float = 1.9
) -> tuple[list[Any], list[Any]]:
    """The events' ``cut_in_need_decel_mps2`` and ``cut_in_decel_mps2`` columns (None but on
    ``cut_in_start`` rows): the cut-in's kinematic need from the state at its start, and the
    strongest braking the ego applied from then to the next cut-in's start or the run's end.
    ``vehicle_at(step, vehicle_id)``: the recorded state of a vehicle at a step (None: not there).
    A cut-in from behind the ego, or one whose body never reaches the ego's laterally (into
    another lane than the ego's), needs nothing (0)."""
    n = len(events["kind"])
    need: list[Any] = [None] * n
    braking: list[Any] = [None] * n
    rows = [k for k in range(n) if events["kind"][k] == EventKind.CUT_IN_START]
    if not rows or not ego["step"]:
        return need, braking
    index = {step: k for k, step in enumerate(ego["step"])}
    accel = np.asarray(ego["accel_mps2"], dtype=float)
    starts = [index.get(events["step"][k]) for k in rows]
    for j, k in enumerate(rows):
        at = starts[j]
        vid = events["vehicle_id"][k]
        actor = vehicle_at(events["step"][k], vid)
        if at is None or actor is None:
            continue
        later = [i for i in starts[j + 1 :] if i is not None]
        window = accel[at : later[0] if later else len(accel)]
        braking[k] = float(max(0.0, -window.min())) if window.size else None
        if actor.s_m <= ego["s_m"][at]:
            need[k] = 0.0
            continue
        path = []
        for i in range(at, len(ego["step"])):
            state = vehicle_at(ego["step"][i], vid)
            if state is None:
                break
            path.append((float(ego["t_s"][i]), state))
        enter = entry_s(ego["d_m"][at], ego_width_m, ego_length_m, path)
        if enter is None:
            need[k] = 0.0
            continue
        gap = (actor.s_m - 0.5 * actor.length_m) - (ego["s_m"][at] + 0.5 * ego_length_m)
        need[k] = need_decel_mps2(gap, ego["speed_mps"][at], actor.speed_mps, actor.accel_mps2, enter_s=enter)
    return need, braking


def _first_time(events: dict[str, list[Any]], kind: str, vehicle_id: str | None = None) -> float:
    """Time of the first event of ``kind`` (of ``vehicle_id``, if given); NaN if there is none."""
    for t, k, v in zip(events["t_s"], events["kind"], events["vehicle_id"], strict=True):
        if k == kind and (vehicle_id is None or v == vehicle_id):
            return float(t)
    return math.nan


def _count(events: dict[str, list[Any]], kind: str, vehicle_id: str | None = None) -> int:
    return sum(
        1 for k, v in zip(events["kind"], events["vehicle_id"], strict=True) if k == kind and (vehicle_id is None or v == vehicle_id)
    )


def _count_for_ego(events: dict[str, list[Any]], kind: str) -> int:
    """Events of ``kind`` whose other vehicle is the ego (an emergency braking SUMO made for it)."""
    others = events.get("other_vehicle_id", [None] * len(events["kind"]))
    return sum(1 for k, o in zip(events["kind"], others, strict=True) if k == kind and o == "ego")


def summarise(ego: dict[str, list[Any]], events: dict[str, list[Any]], step_length_s: float) -> dict[str, Any]:
    """The metric columns of the summary contract from a run's ego series and events."""
    t = np.asarray(ego["t_s"], dtype=float)
    v = np.asarray(ego["speed_mps"], dtype=float)
    a = np.asarray(ego["accel_mps2"], dtype=float)
    jerk = np.diff(a) / step_length_s if a.size > 1 else np.zeros(0)
    ttc = np.asarray(ego["ttc_s"], dtype=float)
    thw = np.asarray(ego["thw_s"], dtype=float)
    drac = np.asarray(ego["drac_mps2"], dtype=float)
    braking = np.nonzero(a < -BRAKE_THRESHOLD_MPS2)[0]
    imposed = np.asarray(ego.get("imposed_decel_mps2", []), dtype=float)
    i_imposed = int(np.nanargmax(imposed)) if np.isfinite(imposed).any() else None

    def finite_min(x: np.ndarray) -> float:
        x = x[np.isfinite(x)]
        return float(x.min()) if x.size else math.nan

    cut_ins = [float(tt) for tt, k in zip(events["t_s"], events["kind"], strict=True) if k == EventKind.CUT_IN_START]
    first_lc = _first_time(events, EventKind.LANE_CHANGE_START, "ego")
    return {
        "sim_time_s": float(t[-1]) if t.size else 0.0,
        "collisions": _count(events, EventKind.COLLISION),
        "peak_decel_mps2": float(max(0.0, -a.min())) if a.size else math.nan,
        "peak_jerk_mps3": float(np.abs(jerk).max()) if jerk.size else math.nan,
        "rms_jerk_mps3": float(np.sqrt(np.mean(jerk**2))) if jerk.size else math.nan,
        "min_ttc_s": finite_min(ttc),
        "min_thw_s": finite_min(thw),
        "max_drac_mps2": float(drac[np.isfinite(drac)].max()) if np.isfinite(drac).any() else math.nan,
        "min_pet_s": finite_min(np.asarray(ego.get("pet_s", []), dtype=float)),
        "lane_changes": _count(events, EventKind.LANE_CHANGE_START, "ego"),
        "first_lane_change_t_s": first_lc,
        "first_brake_t_s": float(t[braking[0]]) if braking.size else math.nan,
        "first_cut_in_t_s": cut_ins[0] if cut_ins else math.nan,
        "lane_change_minus_cut_in_s": first_lc - cut_ins[0] if cut_ins else math.nan,
        "mean_speed_mps": float(v.mean()) if v.size else math.nan,
        "speed_loss_mps": float(v[0] - v.min()) if v.size else math.nan,
        "planner_fallbacks": _count(events, EventKind.PLANNER_FALLBACK),
        "interventions": _count(events, EventKind.INJECTION),
        # how long before the (first) cut-in the driver's (first) injection came; NaN without either
        "injection_lead_s": cut_ins[0] - _first_time(events, EventKind.INJECTION) if cut_ins else math.nan,
        "interventions_redundant": sum(
            1 for k, r in zip(events["kind"], events["redundant"], strict=True) if k == EventKind.INJECTION and r
        ),
        # the largest kinematic need of the run's cut-ins, beside peak_decel_mps2; NaN without a cut-in
        "peak_need_decel_mps2": max(needs)
        if (needs := [x for x in events.get("cut_in_need_decel_mps2", ()) if x is not None])
        else math.nan,
        "max_imposed_decel_mps2": float(imposed[i_imposed]) if i_imposed is not None else math.nan,
        "max_imposed_vehicle_id": ego["imposed_vehicle_id"][i_imposed] if i_imposed is not None else None,
        "emergency_brakings": _count(events, EventKind.EMERGENCY_BRAKING),
        "emergency_brakings_for_ego": _count_for_ego(events, EventKind.EMERGENCY_BRAKING),
        "teleports": _count(events, EventKind.TELEPORT),
        "emergency_stops": _count(events, EventKind.EMERGENCY_STOP),
        "selected_cut_in_vehicle": selected_cut_in_vehicle(events),
    }


def selected_cut_in_vehicle(events: dict[str, list[Any]]) -> bool | None:
    """Whether the driver's first selection named the vehicle that cut in first: an outcome counts
    for the paper's claim only then (a press on the truck that moves the ego left before the sports
    car pulls out is luck, not cooperation). None without a cut-in or without a selection."""
    firsts: dict[str, str] = {}
    for k, v in zip(events["kind"], events["vehicle_id"], strict=True):
        if k in (EventKind.CUT_IN_START, EventKind.SELECTION) and k not in firsts:
            firsts[k] = v
    if len(firsts) < 2:
        return None
    return firsts[EventKind.SELECTION] == firsts[EventKind.CUT_IN_START]
