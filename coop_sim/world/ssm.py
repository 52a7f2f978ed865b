"""Leaders and surrogate safety measures (the definitions of SUMO's SSM device).

TTC = gap / closing speed and DRAC = 0.5 dv^2 / gap while closing, THW = gap / follower speed;
a measure that does not exist (not closing, standing) is None, never an infinity.

:func:`leader_of` is the nearest vehicle ahead in a corridor lane (what an actor's trigger asks
about). The ego's recorded measures are those of the bodies, not of lanes
(:mod:`coop_sim.results.conflicts`).
"""

from __future__ import annotations

import math
from collections.abc import Iterable

from coop_sim.world.types import LeaderInfo, VehicleState

#: A vehicle counts as in a lane when its body reaches this far into the lane (a vehicle changing
#: lanes occupies both, as SUMO's shadow lanes do).
LANE_OVERLAP_M = 0.3


def occupies(other: VehicleState, lane_centre_d_m: float, lane_width_m: float) -> bool:
    """Whether any part of ``other`` (beyond ``LANE_OVERLAP_M``) is inside the lane."""
    return abs(other.d_m - lane_centre_d_m) < 0.5 * (lane_width_m + other.width_m) - LANE_OVERLAP_M


def measures(follower: VehicleState, leader: VehicleState, gap_m: float) -> LeaderInfo:
    """The SSM device's measures of ``follower`` behind ``leader`` at a bumper-to-bumper ``gap_m`` >= 0."""
    dv = follower.speed_mps - leader.speed_mps
    closing = dv > 1e-6
    return LeaderInfo(
        leader_id=leader.vehicle_id,
        gap_m=gap_m,
        ttc_s=gap_m / dv if closing else None,
        thw_s=gap_m / follower.speed_mps if follower.speed_mps > 1e-6 else None,
        drac_mps2=(0.5 * dv * dv / gap_m if gap_m > 1e-6 else None) if closing else 0.0,
    )


def leader_of(vehicle: VehicleState, others: Iterable[VehicleState], lane_width_m: float, lane: int | None = None) -> LeaderInfo | None:
    """The nearest vehicle ahead of ``vehicle`` occupying corridor ``lane`` (default: its own lane)."""
    lane = vehicle.lane if lane is None else lane
    centre = lane * lane_width_m
    best: VehicleState | None = None
    best_gap = math.inf
    front = vehicle.front_s_m
    for other in others:
        if other.vehicle_id == vehicle.vehicle_id or other.on_ramp or not occupies(other, centre, lane_width_m):
            continue
        gap = other.rear_s_m - front
        if other.s_m > vehicle.s_m and gap < best_gap:
            best, best_gap = other, gap
    if best is None:
        return None
    return measures(vehicle, best, max(best_gap, 0.0))
