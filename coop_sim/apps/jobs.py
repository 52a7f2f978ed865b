"""A run of a batch or sweep in any engine's worker: when it is done, and where its failure is recorded.

A batch's runs are :class:`~coop_sim.apps.runner.RunSpec` values whose outputs name the batch
(``Outputs.batch``); :func:`run_job` is what a worker of either engine calls for one, and the one
place a failed run is recorded (:func:`record_failure`: a run that raised, a worker that died).
"""

from __future__ import annotations

from typing import Any, NamedTuple

from coop_sim.apps.runner import RunSpec, execute
from coop_sim.contracts.columns import Mode
from coop_sim.results import parquet_io
from coop_sim.results.run_files import RunKey, variant_parameters
from coop_sim.scenario import loader


class Outcome(NamedTuple):
    """What travels back from a worker: the status ("ok", "failed", "unrecorded": failed and not
    written), the run, its peak deceleration, the error."""

    status: str
    key: RunKey
    peak_decel_mps2: float | None
    error: str


def _params(spec: RunSpec) -> dict[str, Any]:
    try:
        params = variant_parameters(loader.load(spec.scenario, seed=spec.seed, overrides=list(spec.overrides)))
    except Exception:
        params = {}
    return {**params, **dict(spec.outputs.columns)}


def _planner_columns(spec: RunSpec) -> dict[str, Any]:
    """The planner columns the run's summary must have: its scenario's planner (none in reactive mode)."""
    if spec.mode == Mode.REACTIVE:
        return {"planner": None, "planner_params": None}
    planner = loader.load(spec.scenario, seed=spec.seed, overrides=list(spec.overrides)).planner
    return {"planner": planner.name, "planner_params": planner.params_json}


def is_done(spec: RunSpec) -> bool:
    """Done as :meth:`BatchLayout.done` says, with the planner and parameters the spec names and the
    columns it expects (a run of another planner, or a sweep file whose point now has other values,
    is run again)."""
    layout = spec.layout()
    if not layout.done(spec.key, spec.outputs.scenario_sha256 or None):
        return False
    try:
        expected = {**_planner_columns(spec), **dict(spec.outputs.columns)}
        have = parquet_io.read_columns(layout.path("summary", spec.key), list(expected))
    except Exception:  # a scenario that no longer loads, or a summary without the columns: not done
        return False
    return all(have.get(c, [None])[0] == v for c, v in expected.items())


def prepare_worker() -> None:
    """What a worker process (the local pool's, or Ray's for a task) imports for its runs (numpy,
    scipy, pyarrow, libsumo, the loop), done before its first job; pyarrow spared its import of
    pandas. Cheap once done."""
    import coop_sim.control.controllers
    import coop_sim.cosim.loop
    import coop_sim.cosim.runs
    import coop_sim.sim.sumo  # noqa: F401  (libsumo)

    parquet_io.skip_pandas()


def record_failure(spec: RunSpec, error: str) -> Outcome:
    """A run that failed (it raised, or its worker died): its summary row says so, nothing else is
    kept. If even that cannot be written (a full disk), the outcome is "unrecorded": the batch holds
    it in memory, and the next batch redoes the run (it has no summary)."""
    why = spec.layout().write_failed(spec.key, error, _params(spec))
    if why is None:
        return Outcome("failed", spec.key, None, error)
    return Outcome("unrecorded", spec.key, None, f"{error} (not recorded either)" if why == error else f"{error} (not recorded: {why})")


def run_job(spec: RunSpec) -> Outcome:
    """Run one spec into its batch (any engine's worker calls this): its files appear complete, the
    summary last; a run that raises is recorded as failed and the batch goes on."""
    spec.layout().clear(spec.key)  # what an interrupted attempt left
    try:
        result = execute(spec)
        return Outcome("ok", spec.key, float(result.summary["peak_decel_mps2"]), "")
    except Exception as exc:  # a failed run is recorded and the batch goes on
        return record_failure(spec, f"{type(exc).__name__}: {exc}")
