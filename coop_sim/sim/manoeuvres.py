"""Scripted actor manoeuvres: triggers evaluated on the ground truth each step (pure logic).

A trigger fires once, the first step its measure is at or below its threshold (and not before
``not_before_s``). The loop then commands the lane change.
"""

from __future__ import annotations

import math

from coop_sim.scenario.model import ManoeuvreSpec
from coop_sim.world.road import Corridor
from coop_sim.world.ssm import leader_of
from coop_sim.world.types import VehicleState, WorldSnapshot


def trigger_measure(m: ManoeuvreSpec, actor: VehicleState, snapshot: WorldSnapshot, corridor: Corridor) -> float:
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
        return leader.ttc_s if kind == "ttc_to_leader" else leader.gap_m
    if kind == "distance_to_lane_end":
        end = corridor.lane_end_s_m.get(actor.lane)
        return math.inf if end is None else end - actor.front_s_m
    raise ValueError(f"unknown trigger kind {kind!r}")


class ScriptRunner:
    """Which manoeuvres fire at this step; each fires at most once."""

    def __init__(self, manoeuvres: tuple[ManoeuvreSpec, ...], corridor: Corridor) -> None:
        self._pending = list(manoeuvres)
        self._corridor = corridor

    def due(self, snapshot: WorldSnapshot) -> list[ManoeuvreSpec]:
        vehicles = snapshot.by_id()
        fired = []
        for m in self._pending:
            actor = vehicles.get(m.actor_id)
            if actor is None or actor.on_ramp or snapshot.t_s < m.trigger.not_before_s:
                continue
            if trigger_measure(m, actor, snapshot, self._corridor) <= m.trigger.threshold:
                fired.append(m)
        for m in fired:
            self._pending.remove(m)
        return fired
