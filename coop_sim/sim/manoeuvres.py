"""Scripted actor manoeuvres: triggers evaluated on the ground truth each step (pure logic).

A trigger fires once (and not before ``not_before_s``): ``time`` when the simulation time reaches
``at_s``; the others the first step their measure is at or below the threshold. ``ttc_to_leader``
is the gap to the leader over the closing speed the actor *wants* (its desired speed minus the
leader's speed): SUMO's following model slows a vehicle as it approaches its leader, so its actual
time to collision grows and would never fall below a threshold. ``gap_acceptable`` fires once the
actor's time gaps in its target lane (ahead and behind, the ego included) are at least
``min_gap_s``: the actor then depends on what the ego does. The loop commands the lane change.
"""

from __future__ import annotations

import math

from coop_sim.scenario.model import ManoeuvreSpec
from coop_sim.world.road import Corridor
from coop_sim.world.ssm import leader_of
from coop_sim.world.types import VehicleState, WorldSnapshot


def trigger_measure(
    m: ManoeuvreSpec, actor: VehicleState, snapshot: WorldSnapshot, corridor: Corridor, desired_speed_mps: float | None = None
) -> float:
    """The value compared with the trigger's threshold (inf when it does not exist now)."""
    kind = m.trigger.kind
    if kind == "time":
        return snapshot.t_s
    if kind == "gap_to_ego":
        if snapshot.ego is None:
            return math.inf
        gap = actor.rear_s_m - snapshot.ego.front_s_m
        return gap if gap >= 0.0 else math.inf
    if kind in ("ttc_to_leader", "distance_to_leader"):
        everyone = (*snapshot.others, *([snapshot.ego] if snapshot.ego else []))
        leader = leader_of(actor, everyone, corridor.lane_width_m)
        if leader is None:
            return math.inf
        if kind == "distance_to_leader":
            return leader.gap_m
        lead = snapshot.by_id()[leader.leader_id]
        wanted = max(actor.speed_mps, desired_speed_mps if desired_speed_mps is not None else actor.speed_mps)
        closing = wanted - lead.speed_mps
        return leader.gap_m / closing if closing > 1e-6 else math.inf
    if kind == "distance_to_lane_end":
        end = corridor.lane_end_s_m.get(actor.lane)
        return math.inf if end is None else end - actor.front_s_m
    if kind == "gap_acceptable":
        return target_lane_gap_s(actor, m.direction, snapshot, corridor)
    raise ValueError(f"unknown trigger kind {kind!r}")


def target_lane_gap_s(actor: VehicleState, direction: int, snapshot: WorldSnapshot, corridor: Corridor) -> float:
    """The smaller of the time gaps the actor would have in the target lane: to the vehicle ahead
    there (at the actor's speed) and to the one behind (at that one's speed); the ego counts like
    any vehicle, so the ego decides whether the gap is there. inf: nobody there."""
    lane = actor.lane + direction
    everyone = (*snapshot.others, *([snapshot.ego] if snapshot.ego else []))
    ahead = leader_of(actor, everyone, corridor.lane_width_m, lane=lane)
    gap_ahead = ahead.gap_m / max(actor.speed_mps, 1.0) if ahead is not None else math.inf
    centre = corridor.lane_centre_d(lane)
    behind = [
        v for v in everyone
        if v.vehicle_id != actor.vehicle_id and v.s_m <= actor.s_m and abs(v.d_m - centre) < 0.5 * (corridor.lane_width_m + v.width_m) - 0.3
    ]  # fmt: skip
    if not behind:
        return gap_ahead
    lag = max(behind, key=lambda v: v.s_m)
    gap_behind = max(actor.rear_s_m - lag.front_s_m, 0.0) / max(lag.speed_mps, 1.0)
    return min(gap_ahead, gap_behind)


class ScriptRunner:
    """Which manoeuvres fire at this step; each fires at most once."""

    def __init__(
        self, manoeuvres: tuple[ManoeuvreSpec, ...], corridor: Corridor, desired_speeds_mps: dict[str, float] | None = None
    ) -> None:
        """``desired_speeds_mps``: each actor's desired speed (the ``ttc_to_leader`` measure uses it;
        a manoeuvre that sets a new one updates it)."""
        self._pending = list(manoeuvres)
        self._corridor = corridor
        self._desired = dict(desired_speeds_mps or {})

    def due(self, snapshot: WorldSnapshot) -> list[ManoeuvreSpec]:
        vehicles = snapshot.by_id()
        fired = []
        for m in self._pending:
            actor = vehicles.get(m.actor_id)
            if actor is None or actor.on_ramp or snapshot.t_s < m.trigger.not_before_s:
                continue
            if m.trigger.fires(trigger_measure(m, actor, snapshot, self._corridor, self._desired.get(m.actor_id))):
                fired.append(m)
        for m in fired:
            self._pending.remove(m)
            if m.desired_speed_mps is not None:
                self._desired[m.actor_id] = m.desired_speed_mps
        return fired
