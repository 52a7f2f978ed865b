"""The co-simulation loop: spawn the scenario, step the simulator, run scripts and the controller, observe.

One step: advance the simulator and read the world; detect collisions and lane changes; fire
scripted manoeuvres; drain the driver's input; on controller ticks run the foresight stage
(sensor -> tracks -> prediction, with the driver's presses and scripted injections applied first);
let the controller decide the ego's next move and actuate it; hand the step to the observers
(recorder, HMI, pacing); check termination. Every part is passed in (:func:`run_scenario`);
:mod:`coop_sim.cosim.runs` assembles the usual ones for a mode.
"""

from __future__ import annotations

import dataclasses
import functools
import math
import subprocess
import time
from pathlib import Path
from typing import Any

from coop_sim import __version__
from coop_sim.contracts.direction import BEHAVIOURS, behaviour_of, direction_from_side, label
from coop_sim.control.controllers import Controller
from coop_sim.cosim.observers import Observer
from coop_sim.human.display import Display
from coop_sim.human.input import input_summary
from coop_sim.human.sources import Source
from coop_sim.human.stage import HumanStage
from coop_sim.perception.tracker import Track
from coop_sim.prediction.foresight import Foresight
from coop_sim.results import metrics
from coop_sim.results.recording import RunRecorder
from coop_sim.results.run_files import RunResult
from coop_sim.scenario.model import InjectionSpec, Scenario
from coop_sim.sim.backend import Backend
from coop_sim.sim.lanechange import LaneChangeDetector
from coop_sim.sim.manoeuvres import ScriptRunner
from coop_sim.sim.traffic import check_inserted, spawn
from coop_sim.world.road import Corridor, corridor_to_dict
from coop_sim.world.types import EGO_ID, Event, WorldSnapshot


@functools.cache  # a process's code does not change (a batch worker asked git at every run, 3 ms each)
def _asked_git() -> str:
    out = subprocess.run(
        ["git", "rev-parse", "--short", "HEAD"], cwd=Path(__file__).parent, capture_output=True, text=True, timeout=5, check=True
    )
    return out.stdout.strip()


def git_revision() -> str:
    """The checkout's revision of the code this process runs ("unknown" is not kept: asked again)."""
    try:
        return _asked_git()
    except (OSError, subprocess.SubprocessError):
        return "unknown"


def _scripted_injection(
    spec: InjectionSpec, foresight: Foresight, tracks: dict[str, Track], snapshot: WorldSnapshot, corridor: Corridor, behaviour: str
) -> Event:
    assert snapshot.ego is not None
    track = tracks.get(spec.vehicle)
    if track is None:
        return Event(t_s=snapshot.t_s, kind="injection_rejected", vehicle_id=spec.vehicle, detail="not tracked", reason="not tracked")
    direction = spec.direction or direction_from_side(track.lane, corridor.lane_of_d(snapshot.ego.d_m))
    if direction is None:
        return Event(
            t_s=snapshot.t_s,
            kind="injection_rejected",
            vehicle_id=spec.vehicle,
            detail="in the ego's lane: no lane change to inject",
            reason="same lane",
        )
    return foresight.inject(spec.vehicle, direction, snapshot.t_s, behaviour)


def run_scenario(
    scenario: Scenario,
    mode: str = "reactive",
    *,
    backend: Backend,
    controller: Controller,
    source: Source | None = None,
    observers: tuple[Observer, ...] = (),
    stop_on_collision: bool = True,
    foresight_in_reactive: bool = True,
    display: Display | None = None,
) -> RunResult:
    """Run one scenario to its end on ``backend`` and return what was recorded.

    Every part comes from the caller: the simulator, the ``controller`` that drives the ego, the
    driver's gaze and button ``source`` (None: no driver input) and the ``observers``.
    ``foresight_in_reactive=False`` skips perception and prediction when the simulator drives the
    ego (no beliefs recorded; the loop-overhead benchmark measures both). ``mode`` is the label
    the result carries.
    """
    wall0 = time.perf_counter()
    end_reason = "duration"

    def emit(event: Event) -> None:
        for w in watchers:
            w.on_event(event)

    try:
        corridor = backend.start(
            scenario.network, step_length_s=scenario.step_length_s, seed=scenario.seed, world_range_m=scenario.world_range_m
        )
        recorder = RunRecorder(corridor.lane_width_m)
        watchers: tuple[Observer, ...] = (recorder, *observers)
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
            w.on_start(scenario, mode, corridor)
        if controller.takes_ego:
            backend.take_ego()
        lanes = LaneChangeDetector(corridor, skip=frozenset({EGO_ID}) if controller.reports_lane_changes else frozenset())
        script = ScriptRunner(scenario.manoeuvres, corridor, {a.actor_id: a.desired_speed_mps for a in scenario.actors})
        cut_ins: set[str] = set()
        foresight = Foresight(corridor, scenario.controller_period_s, scenario.sensor, scenario.prediction, scenario.seed)
        pending_injections = sorted(scenario.injections, key=lambda i: i.at_s)
        output = None
        human = HumanStage(corridor, source, display=display, config=scenario.selection) if source is not None else None
        beliefs: dict[str, dict[str, Any]] = {}
        record: dict[str, Any] = {}
        while True:
            if snapshot.ego is None:
                end_reason = "ego_left"
                emit(Event(t_s=snapshot.t_s, kind="ego_left", vehicle_id=EGO_ID, detail="the ego left the network"))
                break
            ego_hit = False
            for collider, victim in snapshot.collisions:
                emit(Event(t_s=snapshot.t_s, kind="collision", vehicle_id=collider, detail=f"with {victim}", other_vehicle_id=victim))
                ego_hit = ego_hit or EGO_ID in (collider, victim)
            for ev in lanes.update(snapshot):
                emit(ev)
                if ev.kind == "lane_change_end" and ev.vehicle_id in cut_ins:
                    cut_ins.discard(ev.vehicle_id)
                    emit(dataclasses.replace(ev, kind="cut_in_end"))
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
                        direction=label(m.direction),
                        reason=m.trigger.kind,
                    )
                )
                if m.cut_in:
                    cut_ins.add(m.actor_id)
                    emit(Event(t_s=snapshot.t_s, kind="cut_in_start", vehicle_id=m.actor_id, detail=m.action, direction=label(m.direction)))
            if human is not None:
                human.drain(snapshot)
                for ev in human.take_events():
                    emit(ev)
            behaviour = record.get("behaviour")
            if behaviour not in BEHAVIOURS:  # a controller without behaviours: what the ego does now
                behaviour = behaviour_of(lanes.direction(EGO_ID))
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
        versions = {"coop_sim": __version__, "sumo": backend.version(), "git": git_revision()}
        for w in watchers:
            w.on_end(end_reason)
    finally:
        backend.close()
    wall = time.perf_counter() - wall0
    summary = metrics.summarise(recorder.ego, recorder.events, scenario.step_length_s)
    summary.update(human.input_summary() if human is not None else input_summary())
    summary["wall_time_s"] = wall
    summary["real_time_factor"] = summary["sim_time_s"] / wall if wall > 0 else math.nan
    return RunResult(
        scenario=scenario, mode=mode, recorder=recorder, summary=summary, versions=versions, end_reason=end_reason, wall_time_s=wall,
        extra_metadata=geometry,
    )  # fmt: skip
