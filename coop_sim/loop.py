"""The co-simulation loop: spawn the scenario, step SUMO, run scripts and the controller, observe.

One step (DESIGN.md section 2): advance SUMO and read the world; detect collisions and lane
changes; fire scripted manoeuvres; let the controller decide the ego's next move and actuate it;
hand the step to the observers (recorder, HMI, ...); check termination.
"""

from __future__ import annotations

import math
import subprocess
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from coop_sim import __version__, metrics
from coop_sim.controllers import Controller, make_controller
from coop_sim.cooperative import HumanStage, ReplaySource, Source, session_for
from coop_sim.foresight import Foresight, direction_from_side
from coop_sim.frames import Corridor, corridor_to_dict
from coop_sim.lanechange import LaneChangeDetector
from coop_sim.manoeuvres import ScriptRunner
from coop_sim.perception import Track
from coop_sim.prediction import ALTERNATIVES
from coop_sim.recording import COLUMN_KINDS, RunRecorder
from coop_sim.scenario import InjectionSpec, Scenario
from coop_sim.sumo_backend import BackendError, SumoBackend
from coop_sim.types import EGO_ID, Event, WorldSnapshot

#: Free distance an inflow vehicle needs at the corridor start.
INFLOW_GAP_M = 40.0


@dataclass(slots=True, kw_only=True)
class RunResult:
    scenario: Scenario
    mode: str
    recorder: RunRecorder
    summary: dict[str, Any]
    versions: dict[str, str]
    end_reason: str
    wall_time_s: float
    extra_metadata: dict[str, Any] = field(default_factory=dict)


def git_revision() -> str:
    try:
        out = subprocess.run(
            ["git", "rev-parse", "--short", "HEAD"], cwd=Path(__file__).parent, capture_output=True, text=True, timeout=5, check=True
        )
        return out.stdout.strip()
    except (OSError, subprocess.SubprocessError):
        return "unknown"


class _Background:
    """Background traffic: vehicles spread along the corridor at t = 0 and an inflow at its start."""

    def __init__(self, scenario: Scenario, corridor: Corridor, backend: SumoBackend) -> None:
        self.spec = scenario.background
        self.rng = np.random.default_rng([scenario.seed, 0xB6])
        self.backend = backend
        self.corridor = corridor
        self.count = 0
        self.dt = scenario.step_length_s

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
                    self.backend.add_vehicle(f"bg{self.count:04d}", vtype, lane=lane, s_m=s, speed_mps=speed, desired_speed_mps=speed)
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


def _scripted_injection(
    spec: InjectionSpec, foresight: Foresight, tracks: dict[str, Track], snapshot: WorldSnapshot, corridor: Corridor, behaviour: str
) -> Event:
    assert snapshot.ego is not None
    track = tracks.get(spec.vehicle)
    if track is None:
        return Event(t_s=snapshot.t_s, kind="injection_rejected", vehicle_id=spec.vehicle, detail="not tracked")
    direction = spec.direction or direction_from_side(track.lane, corridor.lane_of_d(snapshot.ego.d_m))
    if direction is None:
        return Event(
            t_s=snapshot.t_s, kind="injection_rejected", vehicle_id=spec.vehicle, detail="in the ego's lane: no lane change to inject"
        )
    return foresight.inject(spec.vehicle, direction, snapshot.t_s, behaviour)


def spawn(scenario: Scenario, corridor: Corridor, backend: SumoBackend) -> _Background:
    """Insert the ego, the actors and the initial background traffic (they appear at the next step)."""
    ego = scenario.ego
    backend.add_vehicle(EGO_ID, "ego", lane=ego.lane, s_m=ego.s_m, speed_mps=ego.speed_mps, desired_speed_mps=ego.desired_speed_mps)
    for a in scenario.actors:
        backend.add_vehicle(
            a.actor_id, a.vtype, lane=a.lane, s_m=a.s_m, speed_mps=a.speed_mps,
            desired_speed_mps=a.desired_speed_mps, lane_changes=a.lane_changes,
        )  # fmt: skip
    background = _Background(scenario, corridor, backend)
    background.spawn_initial(scenario)
    return background


def check_inserted(scenario: Scenario, backend: SumoBackend) -> None:
    scripted = {EGO_ID, *(a.actor_id for a in scenario.actors)}
    missing = scripted & set(backend.pending_vehicles())
    if missing:
        raise BackendError(
            f"{scenario.source}: SUMO could not insert {', '.join(sorted(missing))} where the scenario puts them "
            "(they overlap another vehicle); move them apart (rel_s_m) or change their lane"
        )


def run_scenario(
    scenario: Scenario,
    mode: str = "reactive",
    *,
    controller: Controller | None = None,
    observers: tuple[Any, ...] = (),
    stop_on_collision: bool = True,
    source: Source | None = None,
    foresight_in_reactive: bool = True,
) -> RunResult:
    """Run one scenario to its end in this process and return what was recorded.

    ``source``: the driver's gaze and button input (cooperative mode; default: the scenario's
    session replayed in process). ``foresight_in_reactive=False`` skips perception and prediction
    when SUMO drives the ego (no beliefs recorded; the loop-overhead benchmark measures both).
    """
    if mode == "cooperative" and source is None:
        source = ReplaySource(session_for(scenario))
    controller = controller or make_controller(mode)
    backend = SumoBackend()
    wall0 = time.perf_counter()
    end_reason = "duration"

    def emit(event: Event) -> None:
        for w in watchers:
            w.on_event(event)

    with backend:
        corridor = backend.start(
            scenario.network, step_length_s=scenario.step_length_s, seed=scenario.seed, world_range_m=scenario.world_range_m
        )
        recorder = RunRecorder(corridor.lane_width_m)
        watchers = (recorder, *observers)
        background = spawn(scenario, corridor, backend)
        snapshot = backend.step()
        check_inserted(scenario, backend)
        # what a replay of the run needs besides its rows (the HMI: road, ego size, arrow threshold)
        geometry: dict[str, Any] = {
            "coop_sim.corridor": corridor_to_dict(corridor),
            "coop_sim.display_threshold": scenario.prediction.display_threshold,
        }
        if snapshot.ego is not None:
            geometry["coop_sim.ego_size_m"] = {"length_m": snapshot.ego.length_m, "width_m": snapshot.ego.width_m}
        controller.setup(scenario, corridor)
        for w in observers:
            if hasattr(w, "on_start"):
                w.on_start(scenario, mode, corridor)
        if controller.takes_ego:
            backend.take_ego()
        own_events = getattr(controller, "reports_lane_changes", False)
        lanes = LaneChangeDetector(corridor, skip=frozenset({EGO_ID}) if own_events else frozenset())
        script = ScriptRunner(scenario.manoeuvres, corridor)
        cut_ins: set[str] = set()
        foresight = Foresight(corridor, scenario.controller_period_s, scenario.sensor, scenario.prediction, scenario.seed)
        pending_injections = sorted(scenario.injections, key=lambda i: i.at_s)
        output = None
        human = HumanStage(corridor, source) if source is not None else None
        beliefs: dict[str, dict[str, Any]] = {}
        record: dict[str, Any] = {}
        while True:
            if snapshot.ego is None:
                end_reason = "ego_left"
                emit(Event(t_s=snapshot.t_s, kind="ego_left", vehicle_id=EGO_ID, detail="the ego left the network"))
                break
            ego_hit = False
            for collider, victim in snapshot.collisions:
                emit(Event(t_s=snapshot.t_s, kind="collision", vehicle_id=collider, detail=f"with {victim}"))
                ego_hit = ego_hit or EGO_ID in (collider, victim)
            for ev in lanes.update(snapshot):
                emit(ev)
                if ev.kind == "lane_change_end" and ev.vehicle_id in cut_ins:
                    cut_ins.discard(ev.vehicle_id)
                    emit(Event(t_s=ev.t_s, kind="cut_in_end", vehicle_id=ev.vehicle_id, detail=ev.detail))
            for m in script.due(snapshot):
                backend.change_lane(m.actor_id, m.direction)
                if m.desired_speed_mps is not None:
                    backend.set_desired_speed(m.actor_id, m.desired_speed_mps)
                emit(
                    Event(
                        t_s=snapshot.t_s,
                        kind="manoeuvre",
                        vehicle_id=m.actor_id,
                        detail=f"{m.action} on {m.trigger.kind} <= {m.trigger.threshold:g}",
                    )
                )
                if m.cut_in:
                    cut_ins.add(m.actor_id)
                    emit(Event(t_s=snapshot.t_s, kind="cut_in_start", vehicle_id=m.actor_id, detail=m.action))
            if human is not None:
                human.drain(snapshot)
                for ev in human.pending_events:
                    emit(ev)
                human.pending_events.clear()
            behaviour = record.get("behaviour")
            if behaviour not in ALTERNATIVES:  # a controller without behaviours: what the ego does now
                behaviour = {1: "left", -1: "right"}.get(lanes.direction(EGO_ID), "keep")
            if snapshot.step % scenario.controller_every_steps == 0 and (foresight_in_reactive or controller.takes_ego):

                def driver_input(tracks: dict[str, Track], snap: WorldSnapshot = snapshot, behaviour: str = behaviour) -> list[Event]:
                    due = human.presses(snap, tracks, foresight, behaviour) if human is not None else []
                    while pending_injections and pending_injections[0].at_s <= snap.t_s + 1e-9:
                        due.append(_scripted_injection(pending_injections.pop(0), foresight, tracks, snap, corridor, behaviour))
                    return due

                output, tick_events = foresight.tick(snapshot, driver_input)
                for ev in tick_events:
                    emit(ev)
                beliefs = foresight.vehicle_columns(behaviour)
            command = controller.step(snapshot, output)
            if command is not None:
                backend.actuate_ego(command)
            for ev in controller.drain_events():
                emit(ev)
            record = controller.record()
            for w in watchers:
                w.on_step(snapshot, record, beliefs)
            if ego_hit and stop_on_collision:
                end_reason = "collision"
                break
            if snapshot.step >= scenario.steps:
                break
            background.inflow()
            snapshot = backend.step()
        versions = {"coop_sim": __version__, "sumo": backend.sumo_version(), "git": git_revision()}
    wall = time.perf_counter() - wall0
    summary = metrics.summarise(recorder.ego, recorder.events, scenario.step_length_s)
    summary["wall_time_s"] = wall
    summary["real_time_factor"] = summary["sim_time_s"] / wall if wall > 0 else math.nan
    return RunResult(
        scenario=scenario, mode=mode, recorder=recorder, summary=summary, versions=versions, end_reason=end_reason, wall_time_s=wall,
        extra_metadata=geometry,
    )  # fmt: skip


#: Columns that measure the machine, not the simulation (excluded from determinism comparisons).
TIMING_COLUMNS = ("wall_time_s", "real_time_factor", "solve_time_ms", "plan_time_ms")


def write_result(result: RunResult, out_dir: Path) -> dict[str, Path]:
    """Write the four result files of a run (all or nothing)."""
    from coop_sim import parquet_io

    sc = result.scenario
    summary_row = {
        "scenario": sc.name,
        "variant": sc.variant,
        "mode": result.mode,
        "seed": sc.seed,
        "status": "ok",
        "end_reason": result.end_reason,
        **result.summary,
    }
    meta = {
        "coop_sim.scenario": sc.resolved,
        "coop_sim.scenario_file": sc.source,
        "coop_sim.scenario_sha256": sc.file_sha256,
        "coop_sim.variant_values": sc.variant_values,
        "coop_sim.mode": result.mode,
        "coop_sim.versions": {**result.versions, "pyarrow": parquet_io.pyarrow_version()},
        **result.extra_metadata,
    }
    kinds = {**COLUMN_KINDS, "scenario": "str", "mode": "str", "status": "str", "end_reason": "str", "variant": "int", "seed": "int",
             "collisions": "int", "lane_changes": "int", "interventions": "int", "interventions_redundant": "int", "planner_fallbacks": "int"}  # fmt: skip
    rec = result.recorder
    tables = {
        "summary": parquet_io.table({k: [v] for k, v in summary_row.items()}, kinds, meta),
        "ego": parquet_io.table(rec.ego, kinds, meta),
        "vehicles": parquet_io.table(rec.vehicles, kinds, meta),
        "events": parquet_io.table(rec.events, kinds, meta),
    }
    return parquet_io.write_tables(out_dir, tables)


def write_failed(out_dir: Path, scenario_name: str, mode: str, seed: int, error: str) -> None:
    """A run that failed: its summary row with status "failed" and the error, nothing else."""
    from coop_sim import parquet_io

    row = {"scenario": scenario_name, "variant": seed, "mode": mode, "seed": seed, "status": "failed", "error": error}
    kinds = {"scenario": "str", "mode": "str", "status": "str", "error": "str", "variant": "int", "seed": "int"}
    parquet_io.write_tables(out_dir, {"summary": parquet_io.table({k: [v] for k, v in row.items()}, kinds, {"coop_sim.mode": mode})})
