"""A run: one :class:`RunSpec`, made once, executed by :func:`execute`.

``coop-sim run``, ``coop-sim batch`` and ``coop-sim sweep`` (on the local pool or on Ray) all
describe each run as a :class:`RunSpec` (scenario, mode, seed, overrides, where its results go)
and hand it to :func:`execute`, which loads the scenario (its planner included: ``[planner]``,
``--planner`` and ``--set planner.*`` are overrides like any other), chooses the driver's input
and SUMO's output files, hands the run to :func:`coop_sim.cosim.runs.run_mode` (the one function
that assembles a run's parts) and writes the files. Code that holds a scenario object and its own
parts (tests, the live service, benchmarks) calls :func:`coop_sim.cosim.runs.run_mode` directly.
"""

from __future__ import annotations

import json
import shutil
import tempfile
from collections.abc import Callable, Iterator, Sequence
from contextlib import ExitStack, contextmanager
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

from coop_sim.contracts.columns import Mode
from coop_sim.contracts.errors import ScenarioError
from coop_sim.human.session import SESSION_FILE
from coop_sim.results.run_files import BatchLayout, RunKey, RunResult, move_sumo_outputs, param_column, value_at, write_result

if TYPE_CHECKING:
    from coop_sim.human.session import Session
    from coop_sim.human.sources import Source
    from coop_sim.scenario.model import Scenario

TRANSPORTS = ("inprocess", "zenoh")
#: Scenario tables only one mode uses: the driver's is the cooperative runs' alone.
MODE_ONLY = {"driver": Mode.COOPERATIVE}


def param_applies(column: str, mode: str) -> bool:
    """Whether a ``param_*`` column's parameter takes part in a run in ``mode`` (a sweep writes
    null where it does not: an automated run has no driver, whatever its press time says)."""
    return all(mode == only or not column.startswith(param_column(table) + "_") for table, only in MODE_ONLY.items())


def planner_overrides(planner: str | None, sets: Sequence[str] | None) -> tuple[str, ...]:
    """``--planner NAME`` and ``--set KEY=VALUE`` as one tuple of scenario overrides (the planner
    first: a ``--set planner.name=...`` after it wins, as a later ``--set`` always does)."""
    return (*((f"planner.name={json.dumps(planner)}",) if planner else ()), *(sets or ()))


def refuse_planner_without_planning(modes: Sequence[str], overrides: Sequence[str]) -> None:
    """A planner chosen for runs that have none is refused: a reactive run's ego is SUMO's."""
    if modes and all(m == Mode.REACTIVE for m in modes) and any(o.strip().startswith("planner.") for o in overrides):
        raise ScenarioError(
            "--planner/--set planner.*: a reactive run has no planner (SUMO's driver models drive the ego); use mode automated or cooperative"
        )


@dataclass(frozen=True, slots=True)
class Outputs:
    """Where a run's results go: only the returned result (no ``directory``, no ``batch``), one
    directory (``coop-sim run --out``: ``DIR/<table>.parquet``), or a run of a batch dataset
    (``batch``: its root; ``name``: the run's scenario partition, a sweep point's ``S~SWEEP~p03``)."""

    directory: Path | None = None
    batch: Path | None = None
    name: str = ""
    sumo: tuple[str, ...] = ()
    """SUMO's own outputs (fcd, ssm, lanechange) into the run's ``sumo/`` folder."""
    columns: tuple[tuple[str, Any], ...] = ()
    """Summary columns beside the run's own (a sweep's name, point and axis values)."""
    scenario_sha256: str = ""
    """In a batch: the scenario file's hash a finished run must have to count as done (an edited file is run again)."""


@dataclass(frozen=True, slots=True)
class RunSpec:
    """One run: what to load (``scenario`` by name or path, ``seed``, ``--set``-style ``overrides``),
    the ``mode`` it runs in, and where its results go. ``transport="zenoh"``: a cooperative run's
    driver replayed by the bridge process over Zenoh (``zenoh_port`` None: a free loopback port)."""

    scenario: str
    mode: str = Mode.REACTIVE
    seed: int | None = None
    overrides: tuple[str, ...] = ()
    outputs: Outputs = Outputs()
    transport: str = "inprocess"
    zenoh_port: int | None = None

    @property
    def key(self) -> RunKey:
        """The run's place in a batch (``outputs.name``, the mode, the seed)."""
        return RunKey(self.outputs.name or self.scenario, self.mode, self.seed or 0)

    def layout(self) -> BatchLayout:
        if self.outputs.batch is None:
            raise ValueError(f"{self.scenario} {self.mode} seed {self.seed}: not a run of a batch")
        return BatchLayout(self.outputs.batch)


@contextmanager
def _sumo_output_files(names: Sequence[str], near: Path | None) -> Iterator[dict[str, Path]]:
    """Temporary files for SUMO's outputs (moved into the run by the writer,
    :func:`~coop_sim.results.run_files.move_sumo_outputs`; removed if the run fails)."""
    from coop_sim.sim.sumo_files import SUMO_OUTPUTS

    if not names:
        yield {}
        return
    if near is None:
        raise ValueError("SUMO's outputs need a directory or a batch to go to")
    near.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(prefix=".sumo-", dir=near))
    try:
        yield {n: tmp / SUMO_OUTPUTS[n] for n in names}
    finally:
        shutil.rmtree(tmp, ignore_errors=True)


def _driver(spec: RunSpec, sc: Scenario, stack: ExitStack) -> tuple[Source | None, Callable[[], Session | None]]:
    """The driver's input of a cooperative run and (after the run) the session it used. In process:
    the committed session, or the scenario's virtual participant taking part in the run (its
    recording). Over Zenoh the bridge process replays a file: the committed session, else the
    participant recorded in the same run made in process first (never writing SUMO outputs)."""
    from coop_sim.cosim.runs import session_for
    from coop_sim.cosim.sessions import committed_session, participant_source
    from coop_sim.human.session import write_session
    from coop_sim.human.sources import ReplaySource

    if spec.mode != Mode.COOPERATIVE:
        return None, lambda: None
    if spec.transport == "zenoh":
        from coop_sim.apps.bridge import bridged_source

        session = session_for(sc)
        file = Path(stack.enter_context(tempfile.TemporaryDirectory())) / f"{sc.name}.gaze.jsonl"
        write_session(file, session)
        return stack.enter_context(bridged_source(file, f"{sc.name}-{sc.seed}", spec.zenoh_port)).source, lambda: session
    committed = committed_session(sc)
    if committed is not None:
        return ReplaySource(committed), lambda: committed
    participant = participant_source(sc)
    return participant, participant.session


def _keep_session(session: Session | None, path: Path) -> None:
    """The driver's input a cooperative run used, kept beside its tables (the driver view's replay
    shows its gaze point and presses)."""
    from coop_sim.human.session import write_session

    if session is not None:
        path.parent.mkdir(parents=True, exist_ok=True)
        write_session(path, session)


def _axis_values(result: RunResult, columns: dict[str, Any]) -> dict[str, Any]:
    """A sweep's axes (``sweep_axes``): the value this run used of each, where its columns do not
    say (a baseline's); null where the parameter does not apply to the run's mode."""
    out = dict(columns)
    for axis in str(out.get("sweep_axes") or "").replace("+", ",").split(","):
        if axis:
            value: Any = value_at(result.scenario.resolved, axis) if param_applies(param_column(axis), result.mode) else None
            if isinstance(value, int | float) and not isinstance(value, bool):
                value = float(value)
            out.setdefault(param_column(axis), value if value is None or isinstance(value, float) else str(value))
    return out


def execute(spec: RunSpec) -> RunResult:
    """Load, run and write one run as ``spec`` says: the files appear complete, the summary last.
    The simulator and the loop are imported here, when a run starts (a batch's own process never does)."""
    from coop_sim.scenario import loader

    if spec.transport not in TRANSPORTS:
        raise ValueError(f"transport {spec.transport!r}: use one of {', '.join(TRANSPORTS)}")
    out = spec.outputs
    sc = loader.load(spec.scenario, seed=spec.seed, overrides=list(spec.overrides))  # a bad file fails before SUMO loads
    from coop_sim.cosim.runs import run_mode
    from coop_sim.sim.sumo import SumoBackend

    near = out.batch / "sumo" if out.batch is not None else out.directory
    with _sumo_output_files(out.sumo, near) as files, ExitStack() as stack:
        source, used_session = _driver(spec, sc, stack)
        result = run_mode(sc, spec.mode, source=source, make_backend=lambda: SumoBackend(outputs=files))
        session = used_session()
        stack.close()  # the bridge process stopped before the files are written
        if out.batch is not None:
            result.summary.update(_axis_values(result, dict(out.columns)))
            layout = BatchLayout(out.batch)
            _keep_session(session, layout.session_path(spec.key))  # before the summary, which marks the run done
            layout.write(result, spec.key, files)
        elif out.directory is not None:
            move_sumo_outputs(files, out.directory / "sumo")
            _keep_session(session, out.directory / SESSION_FILE)
            write_result(result, out.directory)
    return result
