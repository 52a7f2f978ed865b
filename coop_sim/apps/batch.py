"""``coop-sim batch``: scenarios x modes x seeds in worker processes (one libsumo each), resumable.

Results: one hive-partitioned dataset per table, ``OUT/summary/``, ``OUT/ego/``, ``OUT/vehicles/``,
``OUT/events/`` (each ``scenario=/mode=/seed=/<table>.parquet``), SUMO's own outputs in
``OUT/sumo/`` if asked, the combined summary ``OUT/runs.parquet`` (:mod:`coop_sim.results.run_files`).

A run is done when its summary (written last) says "ok" and it ran the same scenario file (same
hash) with the same planner and parameters; done runs are skipped, failed ones retried. The local engine's workers are processes the
batch owns (:mod:`coop_sim.apps.pool`): a worker that dies has its run recorded as failed and a
fresh one goes on; Ctrl-C (SIGINT) or SIGTERM stops the batch at once, finished runs kept, a run in
progress leaving no visible file (redone next time). A run whose failure cannot be written either
(a full disk) is held in memory and goes into the combined summary if that can be written; the
batch goes on, ends with one line saying what was not recorded and exits 1, and the next batch
redoes those runs (they have no summary).

``--engine ray`` runs the same runs as Ray tasks instead (:mod:`coop_sim.apps.ray_engine`); what is
to do and the combined summary are decided here for both engines. Each run is a
:class:`~coop_sim.apps.runner.RunSpec` whose outputs name the batch (a sweep's: with its point's
overrides and summary columns); every engine's worker executes it with
:func:`coop_sim.apps.jobs.run_job`.
"""

from __future__ import annotations

import sys
import time
from collections.abc import Sequence
from pathlib import Path

from coop_sim import __version__
from coop_sim.apps.jobs import Outcome, is_done
from coop_sim.apps.pool import Pool, run_local
from coop_sim.apps.runner import Outputs, RunSpec, refuse_planner_without_planning
from coop_sim.contracts.columns import COMBINED_SUMMARY, MODES
from coop_sim.contracts.errors import ScenarioError
from coop_sim.results.run_files import BatchLayout, RunKey
from coop_sim.scenario import loader


def plan(scenarios: list[str], modes: list[str], seeds: int, jobs: int, overrides: Sequence[str] = ()) -> list[tuple[str, str, str]]:
    """Check the arguments and load each scenario once (with ``overrides``): (source, name, sha256) per scenario."""
    if seeds < 1:
        raise ScenarioError(f"--seeds {seeds}: give at least 1 (seeds 0..N-1; 0 is the nominal scenario)")
    if jobs < 1:
        raise ScenarioError(f"--jobs {jobs}: give at least 1 worker process")
    if not scenarios:
        raise ScenarioError("--scenarios: no scenario given; e.g. --scenarios s1_truck_overtake,s2_sports_car")
    if not modes:
        raise ScenarioError(f"--modes: no mode given; use any of {', '.join(MODES)}")
    for m in modes:
        if m not in MODES:
            raise ScenarioError(f"--modes: unknown mode {m!r}; use any of {', '.join(MODES)}")
    refuse_planner_without_planning(modes, overrides)
    # fail early on a bad scenario, before any worker starts; a scenario is known by its name
    # (given by name or by path, it is one partition value)
    out: list[tuple[str, str, str]] = []
    for s in scenarios:
        sc = loader.load(s, overrides=list(overrides))
        if any(name == sc.name for _, name, _ in out):
            raise ScenarioError(f"--scenarios: {s!r} is scenario {sc.name!r} again; give each scenario once")
        out.append((s, sc.name, sc.file_sha256))
    return out


ENGINES = ("local", "ray")


class Progress:
    """One line per finished run (either engine), with the elapsed time and an estimate of what is left."""

    def __init__(self, total: int) -> None:
        self.total = total
        self.finished = self.failed = 0
        self.unrecorded: dict[RunKey, str] = {}
        """Runs whose failure could not be written either (a full disk), with their errors."""
        self.t0 = time.perf_counter()

    def __call__(self, outcome: Outcome) -> None:
        status, key, peak, error = outcome
        self.finished += 1
        self.failed += status != "ok"
        if status == "unrecorded":
            self.unrecorded[key] = error
        elapsed = time.perf_counter() - self.t0
        eta = elapsed / self.finished * (self.total - self.finished)
        what = f"peak decel {peak:.2f} m/s^2" if status == "ok" and peak is not None else f"FAILED: {error}"
        print(
            f"[{self.finished}/{self.total}] {key.scenario} {key.mode} seed {key.seed}: {what} ({elapsed:.0f} s elapsed, ~{eta:.0f} s left)",
            flush=True,
        )


def batch_specs(
    scenarios: list[str],
    modes: list[str],
    seeds: int,
    jobs: int,
    out: Path,
    sumo_outputs: tuple[str, ...] = (),
    overrides: tuple[str, ...] = (),
) -> list[RunSpec]:
    """scenarios x modes x seeds as runs into the batch at ``out``, each with ``overrides`` (``--planner``,
    ``--set``; checked as :func:`plan` checks them)."""
    root = out.resolve()  # the workers (Ray: on other nodes) write here
    return [
        RunSpec(source, m, seed, overrides, outputs=Outputs(batch=root, name=name, sumo=sumo_outputs, scenario_sha256=sha))
        for source, name, sha in plan(scenarios, modes, seeds, jobs, overrides)
        for m in modes
        for seed in range(seeds)
    ]


def run_batch(
    scenarios: list[str],
    modes: list[str],
    seeds: int,
    out: Path,
    jobs: int,
    force: bool = False,
    sumo_outputs: tuple[str, ...] = (),
    engine: str = "local",
    address: str | None = None,
    pool: Pool | None = None,
    overrides: tuple[str, ...] = (),
) -> int:
    specs = batch_specs(scenarios, modes, seeds, jobs, out, sumo_outputs, overrides)
    return run_specs(specs, out, jobs, force, engine=engine, address=address, pool=pool)


def run_specs(
    all_runs: Sequence[RunSpec],
    out: Path,
    jobs: int,
    force: bool = False,
    *,
    engine: str = "local",
    address: str | None = None,
    what: str = "batch",
    pool: Pool | None = None,
) -> int:
    """Run what is not done yet on an engine, then the combined summary; the exit code (0 ok, 1 a
    run failed, 130 interrupted). Every run is one of the batch at ``out``. ``pool``: the local
    engine's workers, started early (:meth:`Pool.prestarted`; at most ``pool.size`` run at once),
    stopped here once the runs have started (the caller's ``with`` stops it on an error before)."""
    if engine not in ENGINES:
        raise ScenarioError(f"--engine {engine!r}: use one of {', '.join(ENGINES)}")
    if jobs < 1:
        raise ScenarioError(f"--jobs {jobs}: give at least 1 worker process")
    out = out.resolve()
    if pool is not None and engine != "local":
        raise ValueError(f"a local pool cannot run a {engine} batch")
    stray = [s.key.label() for s in all_runs if s.outputs.batch != out]
    if stray:
        raise ValueError(f"runs {', '.join(stray[:3])} do not go into the batch {out}")
    layout = BatchLayout(out)
    todo = [s for s in all_runs if force or not is_done(s)]  # resumable: a completed run is not redone (a failed or stale one is)
    skipped = len(all_runs) - len(todo)
    progress = Progress(len(todo))
    rows = 0
    unwritten = ""  # why the combined summary could not be written

    def finish() -> None:  # the combined summary, while the engine lets its workers go
        nonlocal rows, unwritten
        meta = {"coop_sim.batch": f"{len(todo)} runs to do, {skipped} already done", "coop_sim.version": __version__}
        try:
            rows = layout.finish(meta, progress.unrecorded)
        except OSError as exc:  # a full disk: the runs' own files say what is done, the next batch redoes the rest
            unwritten = f"{type(exc).__name__}: {exc}"

    if engine == "ray":
        try:
            from coop_sim.apps.ray_engine import run_on_ray
        except ImportError as exc:
            raise ScenarioError(f"--engine ray needs Ray ({exc}): pip install 'coop-sim[ray]'") from exc

        print(
            f"{what}: {len(todo)} runs to do, {skipped} already done, Ray tasks on {address or 'a local Ray instance'} -> {out}/",
            flush=True,
        )
        interrupted = run_on_ray(todo, progress, address=address, max_workers=jobs if address is None else None, after_runs=finish)
    else:
        jobs = min(jobs, max(len(todo), 1))
        print(f"{what}: {len(todo)} runs to do, {skipped} already done, {jobs} worker process(es) -> {out}/", flush=True)
        pool = pool or Pool(jobs)
        interrupted = run_local(todo, pool, progress)
        try:  # each worker was told to stop when it ran out of runs: they exit meanwhile
            finish()
        finally:
            pool.stop(now=False)
    if interrupted:
        print(
            f"{what}: interrupted; {progress.finished} finished runs are kept ({rows} in {layout.combined}), run the same command again to resume",
            file=sys.stderr,
            flush=True,
        )
        return 130
    if progress.unrecorded or unwritten:
        print(lost_line(what, out, progress.unrecorded, unwritten), file=sys.stderr, flush=True)
        return 1
    print(
        f"results: {out}/summary/, ego/, vehicles/, events/ (hive-partitioned scenario=/mode=/seed=), {rows} runs in {layout.combined}, {progress.failed} failed"
    )
    return 1 if progress.failed else 0


def lost_line(what: str, out: Path, unrecorded: dict[RunKey, str], unwritten: str) -> str:
    """The one line of a batch that could not write everything (a full disk): what is lost, why, what to do."""
    parts = []
    if unrecorded:
        key, error = next(iter(unrecorded.items()))
        parts.append(f"{len(unrecorded)} run(s) could not be recorded (e.g. {key.label()}: {error})")
    if unwritten:
        parts.append(f"the combined summary {COMBINED_SUMMARY} could not be written ({unwritten})")
    return f"{what}: in {out}, {' and '.join(parts)}; free space there and run the same command again: it redoes every run not recorded"
