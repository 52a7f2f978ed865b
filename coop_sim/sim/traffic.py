"""Putting the scenario's traffic on the road: the ego, the scripted actors and the background.

Background traffic is spread along the corridor at t = 0 (exponential spacing with a minimum, so the
mean matches the density) and flows in at the corridor start (a Poisson stream), all drawn from the
scenario's seed. Every SUMO-driven vehicle departs at a speed secure behind its leader
(:mod:`coop_sim.scenario.departure`), so nothing brakes at insertion.
"""

from __future__ import annotations

import numpy as np

from coop_sim.contracts.errors import BackendError
from coop_sim.scenario.departure import Start, depart_speeds_mps
from coop_sim.scenario.limits import vehicle_limits
from coop_sim.scenario.model import Scenario
from coop_sim.sim.backend import Backend
from coop_sim.world.road import Corridor
from coop_sim.world.types import EGO_ID

#: Free distance an inflow vehicle needs at the corridor start.
INFLOW_GAP_M = 40.0


class BackgroundTraffic:
    """Background traffic: vehicles spread along the corridor at t = 0 and an inflow at its start."""

    def __init__(self, scenario: Scenario, corridor: Corridor, backend: Backend) -> None:
        self.spec = scenario.background
        self.rng = np.random.default_rng([scenario.seed, 0xB6])
        self.backend = backend
        self.corridor = corridor
        self.count = 0
        self.dt = scenario.step_length_s
        self.initial: list[tuple[str, str, int, float, float]] = []
        """(id, type, lane, s_m, speed_mps) of the vehicles ``spawn_initial`` places (``spawn`` inserts them)."""

    def _draw(self) -> tuple[str, float]:
        assert self.spec is not None
        lo, hi = self.spec.speed_range_mps
        vtype = "truck" if self.rng.random() < self.spec.truck_share else "car"
        speed = float(self.rng.uniform(lo, hi))
        return vtype, min(speed, 24.0) if vtype == "truck" else speed

    def spawn_initial(self, scenario: Scenario) -> None:
        if self.spec is None or self.spec.density_veh_per_km_lane <= 0:
            return
        keep_out = [(scenario.ego.lane, scenario.ego.s_m)] + [(a.lane, a.s_m) for a in scenario.actors]
        # spacing = a minimum plus an exponential remainder, so the mean matches the density
        min_spacing = 20.0
        extra = max(1000.0 / self.spec.density_veh_per_km_lane - min_spacing, 1.0)
        for lane in range(self.corridor.main_lanes):
            s = 20.0 + float(self.rng.exponential(extra))
            while s < self.corridor.length_m - 150.0:
                vtype, speed = self._draw()
                if vtype == "truck" and lane == self.corridor.main_lanes - 1:
                    vtype, speed = "car", max(speed, self.spec.speed_range_mps[0])
                if all(abs(s - ks) > self.spec.clearance_m for _, ks in keep_out):
                    self.count += 1
                    self.initial.append((f"bg{self.count:04d}", vtype, lane, s, speed))
                s += min_spacing + float(self.rng.exponential(extra))

    def inflow(self) -> None:
        if self.spec is None or self.spec.inflow_veh_per_h <= 0:
            return
        if self.rng.random() < self.spec.inflow_veh_per_h / 3600.0 * self.dt:
            vtype, speed = self._draw()
            lane = int(self.rng.integers(0, self.corridor.main_lanes - (1 if vtype == "truck" else 0)))
            vid = f"bg{self.count + 1:04d}"
            if self.backend.add_inflow_vehicle(vid, vtype, lane=lane, speed_mps=speed, min_gap_m=INFLOW_GAP_M):
                self.count += 1


def spawn(scenario: Scenario, corridor: Corridor, backend: Backend) -> BackgroundTraffic:
    """Insert the ego, the actors and the initial background traffic (they appear at the next step),
    each SUMO-driven vehicle at a depart speed secure behind its leader."""
    ego = scenario.ego
    background = BackgroundTraffic(scenario, corridor, backend)
    background.spawn_initial(scenario)
    limits = vehicle_limits()

    def start(vid: str, vtype: str, lane: int, s_m: float, speed: float, min_gap: float | None, driven: bool) -> Start:
        lim = limits[vtype]
        return Start(vid, lane, s_m, lim.length_m, speed, lim.decel_mps2, lim.tau_s, lim.min_gap_m if min_gap is None else min_gap, driven)

    starts = [start(EGO_ID, "ego", ego.lane, ego.s_m, ego.speed_mps, None, False)]
    starts += [start(a.actor_id, a.vtype, a.lane, a.s_m, a.speed_mps, a.min_gap_m, True) for a in scenario.actors]
    starts += [start(vid, vtype, lane, s, speed, None, True) for vid, vtype, lane, s, speed in background.initial]
    speed_of = depart_speeds_mps(starts, scenario.step_length_s)
    backend.add_vehicle(EGO_ID, "ego", lane=ego.lane, s_m=ego.s_m, speed_mps=ego.speed_mps, desired_speed_mps=ego.desired_speed_mps)
    for a in scenario.actors:
        backend.add_vehicle(
            a.actor_id, a.vtype, lane=a.lane, s_m=a.s_m, speed_mps=speed_of[a.actor_id],
            desired_speed_mps=a.desired_speed_mps, lane_changes=a.lane_changes, lane_change_model=a.lane_change_model,
            min_gap_m=a.min_gap_m,
        )  # fmt: skip
    for vid, vtype, lane, s, speed in background.initial:
        backend.add_vehicle(vid, vtype, lane=lane, s_m=s, speed_mps=speed_of[vid], desired_speed_mps=speed)
    return background


def check_inserted(scenario: Scenario, backend: Backend) -> None:
    scripted = {EGO_ID, *(a.actor_id for a in scenario.actors)}
    missing = scripted & set(backend.pending_vehicles())
    if missing:
        raise BackendError(
            f"{scenario.source}: SUMO could not insert {', '.join(sorted(missing))} where the scenario puts them "
            "(they overlap another vehicle); move them apart (rel_s_m) or change their lane"
        )
