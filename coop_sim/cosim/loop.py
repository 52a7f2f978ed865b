"""The co-simulation loop as a pipeline: set up, step until the run ends, finish.

One step (:meth:`Simulation.step`): read what the world did (collisions, the simulator's warnings,
lane changes), fire
scripted manoeuvres, drain the driver's input; on controller ticks sense and track, take the
driver's intents (select, inject, cancel) and the scripted injections, and predict with them
applied as data; let the controller decide the ego's next move and actuate it; hand the step and
the controller's record to the observers (recorder, HMI, pacing). Each stage takes typed values and
returns typed values; none calls back into the loop. Every part is passed in (:func:`run_scenario`);
:mod:`coop_sim.cosim.runs` assembles the usual ones for a mode.
"""

from __future__ import annotations

import math
import time
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

from coop_sim import __version__
from coop_sim.contracts import events
from coop_sim.contracts.direction import BEHAVIOURS, behaviour_of
from coop_sim.contracts.events import Event
from coop_sim.control.controllers import NO_RECORD, Controller
from coop_sim.cosim.observers import Observer
from coop_sim.cosim.stages import Script, ScriptedInjections, WorldEvents, foresee
from coop_sim.human.display import Display
from coop_sim.human.input import input_summary
from coop_sim.human.sources import Source
from coop_sim.human.stage import HumanStage
from coop_sim.prediction.foresight import Foresight, ForesightOutput
from coop_sim.results import metrics
from coop_sim.results.recording import RunRecorder
from coop_sim.results.run_files import RunResult
from coop_sim.revision import revision
from coop_sim.scenario.model import Scenario
from coop_sim.sim.backend import Backend
from coop_sim.sim.traffic import BackgroundTraffic, check_inserted, spawn
from coop_sim.world.road import corridor_to_dict
from coop_sim.world.types import EGO_ID, ControlRecord, WorldSnapshot


def git_revision() -> str:
    """The revision of the code this process runs (:func:`coop_sim.revision.revision`)."""
    return revision()


@dataclass(frozen=True, slots=True, kw_only=True)
class Parts:
    """What a run is made of, all from the caller (see :func:`run_scenario`)."""

    backend: Backend
    controller: Controller
    source: Source | None = None
    observers: tuple[Observer, ...] = ()
    stop_on_collision: bool = True
    foresight_in_reactive: bool = True
    display: Display | None = None


class Simulation:
    """One run: :meth:`setup`, :meth:`step` until it returns an end reason (:meth:`advance` between
    steps), :meth:`end`, and after the simulator closed :meth:`finish`."""

    def __init__(self, scenario: Scenario, mode: str, parts: Parts) -> None:
        self.scenario, self.mode, self.parts = scenario, mode, parts
        self.backend, self.controller = parts.backend, parts.controller
        self.wall0 = time.perf_counter()

    def setup(self) -> WorldSnapshot:
        """Start the simulator, insert the traffic, set up every stage; the first snapshot."""
        sc, backend, controller = self.scenario, self.backend, self.controller
        corridor = backend.start(sc.network, step_length_s=sc.step_length_s, seed=sc.seed, world_range_m=sc.world_range_m)
        self.recorder = RunRecorder(corridor.lane_width_m)
        self.watchers: tuple[Observer, ...] = (self.recorder, *self.parts.observers)
        self.background: BackgroundTraffic = spawn(sc, corridor, backend)
        snapshot = backend.step()
        check_inserted(sc, backend)
        # what a replay of the run needs besides its rows (the HMI: road, ego size, arrow threshold)
        self.geometry: dict[str, Any] = {
            "coop_sim.corridor": corridor_to_dict(corridor),
            "coop_sim.display_threshold": sc.prediction.display_threshold,
        }
        if snapshot.ego is not None:
            self.geometry["coop_sim.ego_size_m"] = {"length_m": snapshot.ego.length_m, "width_m": snapshot.ego.width_m}
        controller.setup(sc, corridor)
        for w in self.parts.observers:
            w.on_start(sc, self.mode, corridor)
        if controller.takes_ego:
            backend.take_ego()
        self.world = WorldEvents(corridor, controller.reports_lane_changes, sc.step_length_s)
        self.script = Script(sc, corridor)
        self.foresight = Foresight(corridor, sc.controller_period_s, sc.sensor, sc.prediction, sc.seed)
        self.injections = ScriptedInjections(sc.injections, corridor)
        source = self.parts.source
        self.human = HumanStage(corridor, source, display=self.parts.display, config=sc.selection) if source is not None else None
        self.output: ForesightOutput | None = None
        self.beliefs: Mapping[str, Mapping[str, Any]] = {}
        self.record: ControlRecord = NO_RECORD
        return snapshot

    def step(self, snapshot: WorldSnapshot) -> str | None:
        """One step of the pipeline on ``snapshot``; the end reason when the run ends with it."""
        if snapshot.ego is None:
            self.emit([events.ego_left(snapshot.t_s, EGO_ID)])
            return "ego_left"
        world_events, ego_hit = self.world.of(snapshot, self.script.awaited)
        self.emit(world_events)
        script_events = self.script.fire(snapshot, self.backend)
        self.world.follow_cut_ins(script_events)
        self.emit(script_events)
        if self.human is not None:
            self.human.drain(snapshot)
            self.emit(self.human.take_events())
        behaviour = self.record.behaviour
        if behaviour not in BEHAVIOURS:  # a controller without behaviours: what the ego does now
            behaviour = behaviour_of(self.world.lanes.direction(EGO_ID))
        if snapshot.step % self.scenario.controller_every_steps == 0 and (self.parts.foresight_in_reactive or self.controller.takes_ego):
            self.output, tick_events = foresee(snapshot, behaviour, self.foresight, self.human, self.injections)
            self.emit(tick_events)
            self.beliefs = self.foresight.vehicle_columns(behaviour)
        command = self.controller.step(snapshot, self.output)
        if command is not None:
            self.backend.actuate_ego(command)
        self.emit(self.controller.drain_events())
        self.record = self.controller.record()
        for w in self.watchers:
            w.on_step(snapshot, self.record, self.beliefs)
        if ego_hit and self.parts.stop_on_collision:
            return "collision"
        return "duration" if snapshot.step >= self.scenario.steps else None

    def advance(self) -> WorldSnapshot:
        self.background.inflow()
        return self.backend.step()

    def emit(self, evs: list[Event]) -> None:
        for ev in evs:
            for w in self.watchers:
                w.on_event(ev)

    def end(self, end_reason: str) -> None:
        """Tell the observers the run ended and note the versions of what ran it (the simulator still open)."""
        self.end_reason = end_reason
        self.emit(self.world.warnings.finish())
        self.versions = {"coop_sim": __version__, "sumo": self.backend.version(), "git": git_revision()}
        for w in self.watchers:
            w.on_end(end_reason)

    def finish(self) -> RunResult:
        """The run's summary and result (after the simulator closed)."""
        wall = time.perf_counter() - self.wall0
        summary = metrics.summarise(self.recorder.ego, self.recorder.events, self.scenario.step_length_s)
        summary.update(self.human.input_summary() if self.human is not None else input_summary())
        # the system under test: which planner drove the ego, with which parameters (none: SUMO drove it)
        choice = getattr(self.controller, "planner_choice", None) if self.controller.takes_ego else None
        summary["planner"] = choice.name if choice is not None else None
        summary["planner_params"] = choice.params_json() if choice is not None else None
        summary["wall_time_s"] = wall
        summary["real_time_factor"] = summary["sim_time_s"] / wall if wall > 0 else math.nan
        return RunResult(
            scenario=self.scenario, mode=self.mode, recorder=self.recorder, summary=summary, versions=self.versions, end_reason=self.end_reason,
            wall_time_s=wall, extra_metadata=self.geometry,
        )  # fmt: skip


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
    parts = Parts(
        backend=backend, controller=controller, source=source, observers=observers, stop_on_collision=stop_on_collision,
        foresight_in_reactive=foresight_in_reactive, display=display,
    )  # fmt: skip
    sim = Simulation(scenario, mode, parts)
    try:
        snapshot = sim.setup()
        while (end_reason := sim.step(snapshot)) is None:
            snapshot = sim.advance()
        sim.end(end_reason)
    finally:
        backend.close()
    return sim.finish()
