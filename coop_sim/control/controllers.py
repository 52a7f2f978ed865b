"""Ego controllers: the exchangeable part of the loop that decides what the ego does.

A controller that ``takes_ego`` returns an :class:`EgoCommand` every step and the loop actuates it
(SUMO's own driver models are off for the ego). The ``reactive`` controller does not take the ego:
SUMO's car-following and lane-change models drive it, the baseline without foresight.
"""

from __future__ import annotations

from typing import Protocol

from coop_sim.contracts.columns import MODES, Mode
from coop_sim.planning.registry import PlannerChoice
from coop_sim.prediction.foresight import ForesightOutput
from coop_sim.scenario.model import Scenario
from coop_sim.world.road import Corridor
from coop_sim.world.types import ControlRecord, EgoCommand, Event, WorldSnapshot

#: The record of a controller that does not plan.
NO_RECORD = ControlRecord()


class Controller(Protocol):
    name: str
    takes_ego: bool
    reports_lane_changes: bool
    """True if the controller emits the ego's lane_change_start/end events itself (else the loop
    detects them from the ego's lateral position)."""
    planner_choice: PlannerChoice | None
    """The planner it drives with (a run records its name and parameters); None: it does not plan."""

    def setup(self, scenario: Scenario, corridor: Corridor) -> None: ...

    def step(self, snapshot: WorldSnapshot, foresight: ForesightOutput | None) -> EgoCommand | None:
        """Called every sim step after the world is read; the command is applied for the next step.

        ``foresight`` is the latest perception and prediction (updated on controller ticks).
        """
        ...

    def record(self) -> ControlRecord:
        """What it reports of this step: the plan columns of ``ego.parquet`` (behaviour, plan status, ...)."""
        ...

    def drain_events(self) -> list[Event]:
        """Events since the last call (indicator_on, planner_fallback, ...)."""
        ...


class ReactiveController:
    """SUMO drives the ego (IDM car following, LC2013 lane changes): no prediction, no plan."""

    name = "reactive"
    takes_ego = False
    reports_lane_changes = False
    planner_choice: PlannerChoice | None = None

    def setup(self, scenario: Scenario, corridor: Corridor) -> None:
        pass

    def step(self, snapshot: WorldSnapshot, foresight: ForesightOutput | None) -> EgoCommand | None:
        return None

    def record(self) -> ControlRecord:
        return NO_RECORD

    def drain_events(self) -> list[Event]:
        return []


def make_controller(mode: str, planner: PlannerChoice | None = None) -> Controller:
    """The controller of ``mode``; ``planner``: the planner it drives with (None: the scenario's,
    when it is set up). A reactive run has no planner."""
    if mode == Mode.REACTIVE:
        return ReactiveController()
    if mode in (Mode.AUTOMATED, Mode.COOPERATIVE):
        from coop_sim.control.automated import AutomatedController

        ctrl = AutomatedController(planner=planner)
        ctrl.name = mode  # the same system; cooperative adds the driver's input in the loop
        return ctrl
    raise ValueError(f"unknown mode {mode!r}: use one of {', '.join(MODES)}")
