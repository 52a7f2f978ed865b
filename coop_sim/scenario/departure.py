"""Depart speeds consistent with each vehicle's leader, so that no one brakes at insertion.

SUMO's Krauss driver (the actors' and the background's model, ``sumo_nets/vtypes.add.xml``) brakes
whenever its gap to the leader is below its *secure gap*: its own braking distance at its ``decel``
plus its ``tau`` of headway, minus the leader's braking distance at the larger of both decels
(SUMO's ``MSCFModel::getSecureGap``, Euler update: ``MSCFModel::brakeGapEuler``). coop-sim inserts
the scenario's vehicles where the scenario puts them (``--insertion-checks collision``: SUMO's own
check of the insertion speed against the leader is off), so a vehicle the scenario starts closer
than that brakes in the run's first steps, at up to its ``decel``, for no reason the scenario
gave: an artefact of the start, not traffic. Its depart speed is therefore the scenario's speed or,
where that is not secure behind its leader, the highest speed that is; the vehicle then closes the
difference with its own acceleration, as the driver it models would have before the clock started.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Sequence
from typing import NamedTuple


class Start(NamedTuple):
    """A vehicle as the scenario starts it (centre ``s_m`` along the corridor)."""

    vehicle_id: str
    lane: int
    s_m: float
    length_m: float
    speed_mps: float
    decel_mps2: float
    tau_s: float
    min_gap_m: float
    sumo_driven: bool
    """False for the ego (our controller moves it): its speed stays the scenario's."""


def brake_gap_m(speed_mps: float, decel_mps2: float, headway_s: float, step_s: float) -> float:
    """SUMO's ``MSCFModel::brakeGapEuler``: the distance to a stop braking ``decel_mps2`` in steps
    of ``step_s``, plus ``headway_s`` at ``speed_mps``."""
    if speed_mps <= 0.0:
        return 0.0
    reduction = decel_mps2 * step_s
    steps = int(speed_mps / reduction)
    return step_s * (steps * speed_mps - reduction * steps * (steps + 1) / 2) + speed_mps * headway_s


def secure_gap_m(follower: Start, speed_mps: float, leader: Start, leader_speed_mps: float, step_s: float) -> float:
    """SUMO's ``MSCFModel::getSecureGap`` (gap beyond the follower's ``minGap``)."""
    leader_brake = brake_gap_m(leader_speed_mps, max(follower.decel_mps2, leader.decel_mps2), 0.0, step_s)
    return max(0.0, brake_gap_m(speed_mps, follower.decel_mps2, follower.tau_s, step_s) - leader_brake)


def depart_speeds_mps(starts: Sequence[Start], step_s: float) -> dict[str, float]:
    """Each vehicle's depart speed: its scenario speed, or for a SUMO-driven vehicle whose gap to the
    next vehicle ahead on its lane is below its secure gap at that speed, the highest speed (to 1 cm/s)
    at which it is not (0 if none). Leaders are handled front to back, so a leader's own reduced
    speed counts for its follower."""
    out = {v.vehicle_id: v.speed_mps for v in starts}
    by_lane: dict[int, list[Start]] = {}
    for v in starts:
        by_lane.setdefault(v.lane, []).append(v)
    for lane_starts in by_lane.values():
        ordered = sorted(lane_starts, key=lambda v: -v.s_m)
        for leader, v in itertools.pairwise(ordered):
            if not v.sumo_driven:
                continue
            gap = leader.s_m - v.s_m - 0.5 * (leader.length_m + v.length_m) - v.min_gap_m
            vl = out[leader.vehicle_id]
            if secure_gap_m(v, out[v.vehicle_id], leader, vl, step_s) <= gap:
                continue
            lo, hi = 0.0, out[v.vehicle_id]
            while hi - lo > 0.01:
                mid = 0.5 * (lo + hi)
                lo, hi = (mid, hi) if secure_gap_m(v, mid, leader, vl, step_s) <= gap else (lo, mid)
            out[v.vehicle_id] = math.floor(lo * 100.0) / 100.0
    return out
