"""The driver's recorded session for a scenario: the committed one, or one the virtual driver makes.

The committed sessions (``gaze/<scenario>.gaze.jsonl``) belong to the nominal scenarios. For a
variant, the virtual driver (:mod:`coop_sim.human.virtual_driver`) records a session from an
``automated`` reference run of that variant: a whole simulation, run here, before the cooperative
run starts (never inside it).
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

from coop_sim.contracts.errors import ScenarioError
from coop_sim.control.automated import AutomatedController
from coop_sim.cosim.loop import run_scenario
from coop_sim.human.display import Display
from coop_sim.human.session import Session, read_session
from coop_sim.human.virtual_driver import make_session
from coop_sim.paths import gaze_dir
from coop_sim.scenario.model import Scenario
from coop_sim.sim.backend import Backend


def session_path(scenario_name: str) -> Path:
    """Where the committed session of a scenario is (it may not exist)."""
    return gaze_dir() / f"{scenario_name}.gaze.jsonl"


def generate_session(scenario: Scenario, backend: Backend) -> Session:
    """The virtual driver's session from an ``automated`` reference run of ``scenario`` on ``backend``."""
    if scenario.driver is None:
        raise ScenarioError(
            f"{scenario.source}: cooperative mode needs a [driver] table (the virtual driver's target) or a recorded session"
        )
    ref = run_scenario(scenario, "automated", backend=backend, controller=AutomatedController())
    rec = ref.recorder
    return make_session(scenario.name, scenario.driver, rec.ego, rec.vehicles, rec.events, Display())


def session_for(scenario: Scenario, make_backend: Callable[[], Backend]) -> Session:
    """The committed session for the nominal scenario as its file has it, else (a variant, or
    ``--set`` overrides) a generated one (a reference run on a backend from ``make_backend``)."""
    path = session_path(scenario.name)
    if scenario.variant == 0 and not scenario.overrides and path.exists():
        return read_session(path)
    return generate_session(scenario, make_backend())
