"""A job of a batch or sweep (one run), when it is done, and how any engine's worker runs it."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

from coop_sim.results import parquet_io
from coop_sim.results.run_files import BatchLayout, RunKey, variant_parameters
from coop_sim.scenario import loader


@dataclass(frozen=True, slots=True)
class Job:
    """One run of a batch or sweep: what to load (scenario, overrides), where it goes (key), and the
    columns its summary gets beside the run's own (a sweep's name, point and axis values)."""

    source: str
    key: RunKey
    scenario_sha256: str = ""
    overrides: tuple[str, ...] = ()
    columns: tuple[tuple[str, Any], ...] = field(default=())


def _params(job: Job) -> dict[str, Any]:
    try:
        params = variant_parameters(loader.load(job.source, seed=job.key.seed, overrides=list(job.overrides)))
    except Exception:
        params = {}
    return {**params, **dict(job.columns)}


def is_done(layout: BatchLayout, job: Job) -> bool:
    """Done as :meth:`BatchLayout.done` says, and with the columns the job expects (a sweep file
    whose point now has other values is run again)."""
    if not layout.done(job.key, job.scenario_sha256 or None):
        return False
    if not job.columns:
        return True
    try:
        have = parquet_io.read_columns(layout.path("summary", job.key), [c for c, _ in job.columns])
    except Exception:
        return False
    return all(have.get(c, [None])[0] == v for c, v in job.columns)


def prepare_worker() -> None:
    """What a worker process (the local pool's, or Ray's for a task) imports for its runs (numpy,
    scipy, pyarrow, libsumo, the loop), done before its first job; pyarrow spared its import of
    pandas. Cheap once done."""
    import coop_sim.apps.runner
    import coop_sim.sim.sumo  # noqa: F401  (libsumo)

    parquet_io.skip_pandas()


def execute_job(job: Job, layout: BatchLayout, sumo_outputs: tuple[str, ...]) -> tuple[str, RunKey, float | None, str]:
    """Run one job into the batch (any engine's worker calls this): its files appear complete, the
    summary last; a run that raises is recorded as failed. Returns (status, key, peak decel, error)."""
    from coop_sim.apps.runner import run_in_batch

    layout.clear(job.key)  # what an interrupted attempt left
    try:
        summary = run_in_batch(job.source, job.key, layout, sumo_outputs, overrides=job.overrides, columns=dict(job.columns))
        return ("ok", job.key, float(summary["peak_decel_mps2"]), "")
    except Exception as exc:  # a failed run is recorded and the batch goes on
        error = f"{type(exc).__name__}: {exc}"
        layout.write_failed(job.key, error, _params(job))
        return ("failed", job.key, None, error)
