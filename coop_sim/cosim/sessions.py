"""The driver of a cooperative run: the committed session, or a virtual participant in the run.

The committed sessions (``gaze/<scenario>.gaze.jsonl``) belong to the nominal scenarios: recorded
from a virtual participant (:mod:`coop_sim.human.virtual_driver`, the scenario's ``[driver]``)
taking part in that run (``coop-sim make-gaze``). For a variant, or with overrides, the participant
takes part in the run itself (:func:`participant_source`): it decides from what it has seen up to
now, so no other run is needed. Where the input must come from a file (the eye-tracker bridge
over Zenoh), :func:`coop_sim.cosim.runs.session_for` records the participant in the same run made
in process first.
"""

from __future__ import annotations

from pathlib import Path

from coop_sim.human.session import Session, read_session
from coop_sim.human.sources import ParticipantSource, ReplaySource, Source
from coop_sim.human.virtual_driver import VirtualDriver
from coop_sim.paths import gaze_dir
from coop_sim.scenario.model import Scenario


def session_path(scenario_name: str) -> Path:
    """Where the committed session of a scenario is (it may not exist)."""
    return gaze_dir() / f"{scenario_name}.gaze.jsonl"


def committed_session(scenario: Scenario) -> Session | None:
    """The committed session of the nominal scenario as its file has it (None: a variant,
    overrides, or no file)."""
    path = session_path(scenario.name)
    if scenario.variant == 0 and not scenario.overrides and path.exists():
        return read_session(path)
    return None


def participant_source(scenario: Scenario) -> ParticipantSource:
    """The scenario's virtual participant, to take part in one run (a source and an observer)."""
    driver = VirtualDriver(scenario.driver, scenario.name, scenario.seed, frame_s=scenario.step_length_s)
    return ParticipantSource(driver, scenario.name)


def driver_source(scenario: Scenario) -> Source:
    """The driver of a cooperative run in process: the committed session, else the participant."""
    session = committed_session(scenario)
    return ReplaySource(session) if session is not None else participant_source(scenario)
