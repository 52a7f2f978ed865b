"""Conflicts between the vehicles' bodies: the ego's TTC, DRAC and THW, and post-encroachment times.

Two vehicles are in conflict only while their bodies (:mod:`coop_sim.results.footprints`:
oriented rectangles at their lateral positions) overlap laterally, or will on their predicted
paths before they meet: a vehicle centred in the next lane is no conflict however close, a vehicle
moving across into the ego's way is one from the moment its path meets the ego's. The lane a
vehicle is in, or moves to, plays no part.

**Paths.** Along the road both vehicles hold their speeds, the SSM definitions' assumption (SUMO's
SSM device; Hayward 1972, "Near-miss determination through use of a scale of danger", HRR 384).
Across it, the ego follows its plan (its knots ``plan_s_m``, ``plan_d_m``; beyond the last knot,
the last one) and every other vehicle, and the ego without a plan, holds its lateral speed of the
last step until it reaches the centre of the lane it moves towards (SUMO's lane changes end
there), a vehicle moving slower than :data:`LATERAL_MOTION_MPS` keeping its lateral position.

**The ego's conflict at a step** (:func:`ego_conflict`, the ``ego.parquet`` columns ``leader_id``,
``gap_m``, ``lateral_gap_m``, ``ttc_s``, ``thw_s``, ``drac_mps2``): among the vehicles whose centre
is ahead of the ego's, those whose body overlaps the ego's laterally now, or whose path meets the
ego's body on the paths; the nearest of them (bumper-to-bumper gap along the road, 0 while the bodies
overlap along it) is the *leader*. TTC: the time until the bodies on their paths first touch
(None: they never do); THW: gap / ego speed; DRAC: 0.5 dv^2 / gap while closing on a collision
course (0 while not closing, None at gap 0 or when the paths never meet). A step's TTC is thus the
rear-end TTC of the SSM device for a vehicle ahead that stays in the ego's way, and the time to a
side-on contact for one moving across.

**Post-encroachment time** (:func:`post_encroachment_times`; Allen, Shin & Cooper 1978,
"Analysis of traffic conflicts and collisions", TRR 667): for merges and lane changes, each
moment a vehicle's body starts to overlap the ego's laterally (either of them moving across), the
time from then until the one behind reaches with its front the place where the one ahead had its
rear at that moment: the encroachment zone the one ahead has just left. 0 when they overlap along the
road then (a contact); none when the one behind never gets there in the run.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from coop_sim.results.footprints import half_extent_d_m, half_extent_s_m, heading_rad, lateral_gap_m, overlap_laterally
from coop_sim.world.types import VehicleState

#: A vehicle moving sideways slower than this (m/s) keeps its lateral position on its path: SUMO
#: keeps its vehicles on the lane's centre outside lane changes, and a 3.5 m change in 3 s (the
#: runs' ``--lanechange.duration``) moves at about 1.2 m/s, so anything slower is rounding.
LATERAL_MOTION_MPS = 0.05
#: The least closing speed (m/s) of a rear-end collision course: slower, the gap shrinks by less than
#: 1 m in 10 s, which is car-following at the leader's speed (a controller's residual speed error),
#: not a conflict; without the floor a follower settled behind its leader at 1e-4 m/s of difference
#: had a TTC of 48 hours.
CLOSING_MPS = 0.1
#: How far ahead (s) the paths are searched for a side-on contact: a lane change seen now is over
#: within 5 s (highway lane changes last 2.5-5 s: Toledo & Zohar 2007, TRR 1999); a rear-end
#: contact is found at any time.
PATH_HORIZON_S = 5.0
#: The paths' time step (s): a body moving across at 1.2 m/s moves 0.06 m in it.
PATH_STEP_S = 0.05
_TIMES = np.arange(0.0, PATH_HORIZON_S + 1e-9, PATH_STEP_S)


@dataclass(frozen=True, slots=True, kw_only=True)
class Conflict:
    """The ego's leader by bodies and the surrogate safety measures to it (module docstring)."""

    leader_id: str
    gap_m: float
    """Bumper-to-bumper gap along the road (m, >= 0; 0 while the bodies overlap along it)."""
    lateral_gap_m: float
    """Gap across the road between the bodies now (m; negative: they overlap laterally by that much)."""
    ttc_s: float | None
    thw_s: float | None
    drac_mps2: float | None


def path_d_m(d_m: Any, lateral_speed_mps: Any, times: Any, lane_width_m: float) -> np.ndarray:
    """Lateral positions at ``times`` (vehicles x times, or broadcast): the lateral speed held
    until the centre of the lane it moves towards, a vehicle slower than :data:`LATERAL_MOTION_MPS`
    staying where it is."""
    d = np.asarray(d_m, dtype=float)[..., None]
    vd = np.asarray(lateral_speed_mps, dtype=float)[..., None]
    vd = np.where(np.abs(vd) < LATERAL_MOTION_MPS, 0.0, vd)
    w = lane_width_m
    up = np.ceil(d / w + 1e-6) * w
    down = np.floor(d / w - 1e-6) * w
    moved = d + vd * np.asarray(times, dtype=float)
    return np.where(vd > 0, np.minimum(moved, up), np.where(vd < 0, np.maximum(moved, down), d))


@dataclass(frozen=True, slots=True)
class _Scene:
    """The ego and the vehicles ahead of it as arrays (one entry per vehicle), at a step."""

    ego: VehicleState
    ego_d: Any
    """times (s, array) -> the ego's lateral positions on its path."""
    s: np.ndarray
    d: np.ndarray
    length: np.ndarray
    width: np.ndarray
    v: np.ndarray
    vd: np.ndarray
    lane_width_m: float


def _side_on_ttc(sc: _Scene, gap0: np.ndarray, hs_o: np.ndarray, hs_e: float) -> np.ndarray:
    """Per vehicle, the first time on the grid at which the bodies on their paths overlap along the
    road and across it at once (inf: not within :data:`PATH_HORIZON_S`)."""
    ego = sc.ego
    de = np.asarray(sc.ego_d(_TIMES), dtype=float)
    he = heading_rad(ego.speed_mps, np.gradient(de, _TIMES))
    do = path_d_m(sc.d, sc.vd, _TIMES, sc.lane_width_m)
    ho = heading_rad(sc.v[:, None], np.gradient(do, _TIMES, axis=-1))
    lat = lateral_gap_m(de[None, :], half_extent_d_m(ego.length_m, ego.width_m, he)[None, :], do,
                        half_extent_d_m(sc.length[:, None], sc.width[:, None], ho))  # fmt: skip
    gap_t = gap0[:, None] - (ego.speed_mps - sc.v)[:, None] * _TIMES[None, :]
    along = (gap_t <= 0.0) & (gap_t + 2.0 * (hs_o[:, None] + hs_e) > 0.0)
    hit = along & overlap_laterally(lat)
    return np.where(hit.any(axis=1), _TIMES[np.argmax(hit, axis=1)], np.inf)


def _rear_end_ttc(sc: _Scene, gap0: np.ndarray, hd_e: float, ho_now: np.ndarray) -> np.ndarray:
    """Per vehicle, the time t* = gap / closing speed at which the gap closes (at any time, closing at
    :data:`CLOSING_MPS` or more), where the bodies on their paths overlap across then (inf otherwise)."""
    dv = sc.ego.speed_mps - sc.v
    with np.errstate(divide="ignore", invalid="ignore"):
        t_star = np.where((dv >= CLOSING_MPS) & (gap0 > 0.0), gap0 / dv, np.inf)
    finite = np.isfinite(t_star)
    if not finite.any():
        return t_star
    ts = np.where(finite, t_star, 0.0)
    do = path_d_m(sc.d, sc.vd, ts[:, None], sc.lane_width_m)[:, 0]
    de = np.broadcast_to(sc.ego_d(ts), ts.shape)
    # a body still moving across at t* is turned as it is now; one that has arrived, along the road
    arrived = np.abs(do - path_d_m(sc.d, sc.vd, np.array([1e6]), sc.lane_width_m)[:, 0]) < 1e-9
    lat = lateral_gap_m(de, hd_e, do, half_extent_d_m(sc.length, sc.width, np.where(arrived, 0.0, ho_now)))
    return np.where(finite & overlap_laterally(lat), t_star, np.inf)


def ego_conflict(
    ego: VehicleState,
    others: Iterable[VehicleState],
    lane_width_m: float,
    lateral_speeds_mps: Mapping[str, float],
    *,
    plan_s_m: Sequence[float] | None = None,
    plan_d_m: Sequence[float] | None = None,
) -> Conflict | None:
    """The ego's conflict now (module docstring); None without one. ``lateral_speeds_mps``:
    vehicle id -> lateral speed (m/s, +d; the ego's is used when it has no plan, 0 if missing)."""
    cands = [o for o in others if o.vehicle_id != ego.vehicle_id and not o.on_ramp and o.s_m > ego.s_m]
    if not cands:
        return None
    plan = plan_s_m is not None and plan_d_m is not None and len(plan_s_m) >= 2 and len(plan_s_m) == len(plan_d_m)

    def ego_d(times: np.ndarray) -> np.ndarray:
        if plan:
            return np.interp(ego.s_m + ego.speed_mps * times, np.asarray(plan_s_m, dtype=float), np.asarray(plan_d_m, dtype=float))
        return path_d_m(ego.d_m, lateral_speeds_mps.get(ego.vehicle_id, 0.0), times, lane_width_m)

    sc = _Scene(
        ego=ego, ego_d=ego_d, s=np.array([o.s_m for o in cands]), d=np.array([o.d_m for o in cands]),
        length=np.array([o.length_m for o in cands]), width=np.array([o.width_m for o in cands]),
        v=np.array([o.speed_mps for o in cands]), vd=np.array([lateral_speeds_mps.get(o.vehicle_id, 0.0) for o in cands]),
        lane_width_m=lane_width_m,
    )  # fmt: skip
    # the bodies now, turned by their motion (the ego's by its path's slope)
    de = ego_d(_TIMES[:2])
    he = float(heading_rad(ego.speed_mps, (de[1] - de[0]) / (_TIMES[1] - _TIMES[0])))
    ho = heading_rad(sc.v, sc.vd)
    hs_e, hd_e = float(half_extent_s_m(ego.length_m, ego.width_m, he)), float(half_extent_d_m(ego.length_m, ego.width_m, he))
    hs_o = half_extent_s_m(sc.length, sc.width, ho)
    gap0 = (sc.s - hs_o) - (ego.s_m + hs_e)
    lat0 = lateral_gap_m(ego.d_m, hd_e, sc.d, half_extent_d_m(sc.length, sc.width, ho))
    now = overlap_laterally(lat0)
    ttc = np.minimum(_side_on_ttc(sc, gap0, hs_o, hs_e), _rear_end_ttc(sc, gap0, hd_e, ho))
    ttc = np.where(now & (gap0 <= 0.0), 0.0, ttc)
    conflict = now | np.isfinite(ttc)
    if not conflict.any():
        return None
    i = int(np.argmin(np.where(conflict, np.maximum(gap0, 0.0), np.inf)))
    gap, dv = float(max(gap0[i], 0.0)), float(ego.speed_mps - sc.v[i])
    t = float(ttc[i]) if math.isfinite(ttc[i]) else None
    drac = 0.0 if dv <= 1e-6 else (None if t is None or gap <= 1e-6 else 0.5 * dv * dv / gap)
    return Conflict(
        leader_id=cands[i].vehicle_id, gap_m=gap, lateral_gap_m=float(lat0[i]), ttc_s=t,
        thw_s=gap / ego.speed_mps if ego.speed_mps > 1e-6 else None, drac_mps2=drac,
    )  # fmt: skip


@dataclass(frozen=True, slots=True, kw_only=True)
class Encroachment:
    """One moment a vehicle's body starts to overlap the ego's laterally, and its PET."""

    vehicle_id: str
    t_s: float
    """When the bodies start to overlap laterally (s)."""
    ego_first: bool
    """Whether the ego is the one ahead (the other vehicle follows through the zone)."""
    pet_s: float | None
    """Post-encroachment time (s); None when the one behind never reaches the zone in the run."""


def post_encroachment_times(ego: Mapping[str, Sequence[Any]], vehicles: Mapping[str, Sequence[Any]]) -> list[Encroachment]:
    """Every encroachment of a run (module docstring), by time. ``ego``: the ``ego.parquet``
    columns ``step``, ``t_s``, ``s_m``, ``d_m``, ``speed_mps`` and the ego's ``length_m``,
    ``width_m`` (scalars); ``vehicles``: the ``vehicles.parquet`` columns ``step``, ``vehicle_id``,
    ``s_m``, ``d_m``, ``speed_mps``, ``length_m``, ``width_m`` (and optionally ``on_ramp``)."""
    steps = np.asarray(ego["step"], dtype=int)
    if steps.size < 2:
        return []
    t = np.asarray(ego["t_s"], dtype=float)
    es, ed, ev = (np.asarray(ego[c], dtype=float) for c in ("s_m", "d_m", "speed_mps"))
    el, ew = float(ego["length_m"]), float(ego["width_m"])  # type: ignore[arg-type]
    he = heading_rad(ev, np.gradient(ed, t))
    e_hs, e_hd = half_extent_s_m(el, ew, he), half_extent_d_m(el, ew, he)
    index = {int(k): i for i, k in enumerate(steps)}
    by_id: dict[str, list[int]] = {}
    for j, vid in enumerate(vehicles["vehicle_id"]):
        by_id.setdefault(str(vid), []).append(j)
    on_ramp = vehicles.get("on_ramp")
    out: list[Encroachment] = []
    for vid, rows in by_id.items():
        rows = [j for j in rows if int(vehicles["step"][j]) in index and not (on_ramp is not None and on_ramp[j])]
        if len(rows) < 2:
            continue
        k = np.array([index[int(vehicles["step"][j])] for j in rows])
        vs, vdd, vv = (np.array([float(vehicles[c][j]) for j in rows]) for c in ("s_m", "d_m", "speed_mps"))
        vl, vw = float(vehicles["length_m"][rows[0]]), float(vehicles["width_m"][rows[0]])
        tv = t[k]
        hv = heading_rad(vv, np.gradient(vdd, tv))
        v_hs, v_hd = half_extent_s_m(vl, vw, hv), half_extent_d_m(vl, vw, hv)
        lat = lateral_gap_m(ed[k], e_hd[k], vdd, v_hd)
        over = overlap_laterally(lat)
        contiguous = np.diff(k) == 1
        for m in np.nonzero(over[1:] & ~over[:-1] & contiguous)[0] + 1:
            at = int(k[m])
            e_front, e_rear = es[at] + e_hs[at], es[at] - e_hs[at]
            v_front, v_rear = vs[m] + v_hs[m], vs[m] - v_hs[m]
            if v_rear >= e_front:  # the vehicle ahead: the ego's front must reach its rear's place
                pet = _reach(t[at:], es[at:] + e_hs[at:], v_rear)
                out.append(
                    Encroachment(vehicle_id=vid, t_s=float(t[at]), ego_first=False, pet_s=None if pet is None else float(pet - t[at]))
                )
            elif e_rear >= v_front:  # the ego ahead: the vehicle's front must reach the ego's rear's place
                pet = _reach(tv[m:], vs[m:] + v_hs[m:], e_rear)
                out.append(
                    Encroachment(vehicle_id=vid, t_s=float(t[at]), ego_first=True, pet_s=None if pet is None else float(pet - t[at]))
                )
            else:
                out.append(Encroachment(vehicle_id=vid, t_s=float(t[at]), ego_first=e_rear > v_rear, pet_s=0.0))
    return sorted(out, key=lambda e: (e.t_s, e.vehicle_id))


def _reach(t: np.ndarray, front: np.ndarray, place: float) -> float | None:
    """When ``front`` (a position series at ``t``) first reaches ``place``, linearly between steps."""
    past = np.nonzero(front >= place)[0]
    if not past.size:
        return None
    j = int(past[0])
    if j == 0:
        return float(t[0])
    f0, f1 = front[j - 1], front[j]
    return float(t[j - 1] + (t[j] - t[j - 1]) * (place - f0) / (f1 - f0))
