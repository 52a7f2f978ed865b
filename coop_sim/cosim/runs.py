"""A run assembled from its scenario and mode: the one place that puts a run's parts together.

:func:`run_mode` takes the scenario (which names its planner, ``Scenario.planner``) and the mode
and assembles the usual parts: the mode's controller driving with the scenario's planner
(:func:`coop_sim.control.controllers.make_controller`), a SUMO backend (libsumo is imported only
when a run starts) and, for ``cooperative`` without a given source, the scenario's driver in
process (:mod:`coop_sim.cosim.sessions`: the committed session of the nominal scenario, else the
scenario's virtual participant taking part in the run, which then also watches it as an observer:
:func:`watchers_of`). Every run goes through it: the command line, batches and sweeps
(:func:`coop_sim.apps.runner.execute`, which adds the loading and the files), the live service, the
screenshots, the recording of a participant's session (:func:`record_session`), the benchmarks and
the tests, which may hand in parts of their own (observers, a source, a controller, a backend).
"""

from __future__ import annotations

from collections.abc import Callable

from coop_sim.contracts.columns import Mode
from coop_sim.control.controllers import Controller, make_controller
from coop_sim.cosim.loop import run_scenario
from coop_sim.cosim.observers import Observer
from coop_sim.cosim.sessions import committed_session, driver_source, participant_source
from coop_sim.human.display import Display
from coop_sim.human.session import Session
from coop_sim.human.sources import ParticipantSource, Source
from coop_sim.results.run_files import RunResult
from coop_sim.scenario.model import Scenario
from coop_sim.sim.backend import Backend


def sumo_backend() -> Backend:
    """A fresh libsumo backend (one simulation per process at a time)."""
    from coop_sim.sim.sumo import SumoBackend

    return SumoBackend()


def watchers_of(source: Source | None) -> tuple[Observer, ...]:
    """The observers a source needs: a virtual participant watches the run it takes part in."""
    return (source,) if isinstance(source, ParticipantSource) else ()


def run_mode(
    scenario: Scenario,
    mode: str = Mode.REACTIVE,
    *,
    source: Source | None = None,
    observers: tuple[Observer, ...] = (),
    controller: Controller | None = None,
    make_backend: Callable[[], Backend] = sumo_backend,
    stop_on_collision: bool = True,
    foresight_in_reactive: bool = True,
    display: Display | None = None,
) -> RunResult:
    """Run ``scenario`` in ``mode`` (reactive, automated, cooperative) and return what was recorded.

    ``controller`` None: the mode's, with the scenario's planner; ``source`` None in cooperative
    mode: the scenario's driver in process; ``display``: the driver's set-up the selection casts
    its rays through (None: the paper's)."""
    controller = controller or make_controller(mode)  # the automated one drives with the scenario's planner
    if mode == Mode.COOPERATIVE and source is None:
        source = driver_source(scenario)
    return run_scenario(
        scenario, mode, backend=make_backend(), controller=controller, source=source,
        observers=(*observers, *watchers_of(source)), stop_on_collision=stop_on_collision, foresight_in_reactive=foresight_in_reactive,
        display=display,
    )  # fmt: skip


def record_session(scenario: Scenario, make_backend: Callable[[], Backend] = sumo_backend) -> Session:
    """The virtual participant's session from a cooperative run of ``scenario`` (its planner included)."""
    source = participant_source(scenario)
    run_mode(scenario, Mode.COOPERATIVE, source=source, make_backend=make_backend)
    return source.session()


def session_for(scenario: Scenario, make_backend: Callable[[], Backend] = sumo_backend) -> Session:
    """A session file's content for the run: the committed one, else the participant's recorded
    in a cooperative run of the same scenario in process (on a backend from ``make_backend``)."""
    session = committed_session(scenario)
    return session if session is not None else record_session(scenario, make_backend)
