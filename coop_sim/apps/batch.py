"""``coop-sim batch``: scenarios x modes x seeds in worker processes (one libsumo each), resumable.

Results: one hive-partitioned dataset per table, ``OUT/summary/``, ``OUT/ego/``, ``OUT/vehicles/``,
``OUT/events/`` (each ``scenario=/mode=/seed=/<table>.parquet``), SUMO's own outputs in
``OUT/sumo/`` if asked, the combined summary ``OUT/runs.parquet`` (:mod:`coop_sim.results.run_files`).

A run is done when its summary (written last) says "ok" and it ran the same scenario file (same
hash); done runs are skipped, failed ones retried. The workers are processes the batch owns:

- a worker that dies (a crash in SUMO, SIGSEGV, the OOM killer) records its run as failed with the
  reason; a fresh worker takes the next run;
- Ctrl-C (SIGINT) or SIGTERM stops the batch at once: the workers are killed, finished runs are
  kept, a run in progress leaves no visible file (and is redone next time);
- a worker dies with the batch process, even when that is killed with SIGKILL (Linux
  ``PR_SET_PDEATHSIG``), and never waits on a pipe nobody writes.

``--engine ray`` runs the same jobs as Ray tasks instead (:mod:`coop_sim.apps.ray_engine`); what is
to do, a run's files and the combined summary are decided here for both engines. A job is one run:
a scenario (with ``--set``-style overrides for a sweep's point), a mode and a seed, and the extra
summary columns a sweep gives it (:class:`Job`).
"""

from __future__ import annotations

import ctypes
import multiprocessing as mp
import os
import signal
import sys
import time
from collections import deque
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from multiprocessing import resource_tracker
from multiprocessing.connection import Connection, wait
from pathlib import Path
from typing import Any

from coop_sim import __version__
from coop_sim.apps.jobs import Job, _params, execute_job, is_done
from coop_sim.contracts.columns import MODES
from coop_sim.contracts.errors import ScenarioError
from coop_sim.results.run_files import BatchLayout, RunKey
from coop_sim.scenario import loader

_PR_SET_PDEATHSIG = 1


def _die_with(parent_pid: int) -> None:
    """Have the kernel kill this process when its parent dies (Linux); exit now if it already has."""
    try:
        libc = ctypes.CDLL(None, use_errno=True)
        libc.prctl(_PR_SET_PDEATHSIG, signal.SIGKILL, 0, 0, 0)
    except (OSError, AttributeError):
        pass  # not Linux: the pipe's EOF still ends an idle worker
    if os.getppid() != parent_pid:
        os._exit(1)


def worker_main(conn: Connection, parent_pid: int, root: str, sumo_outputs: tuple[str, ...]) -> None:
    """A worker process: runs the jobs it receives until told to stop (None) or the pipe closes."""
    _die_with(parent_pid)
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # the batch decides what a Ctrl-C does
    signal.pthread_sigmask(signal.SIG_UNBLOCK, {signal.SIGINT})
    layout = BatchLayout(Path(root))
    while True:
        try:
            job = conn.recv()
        except (EOFError, OSError):
            return
        if job is None:
            return
        conn.send(execute_job(job, layout, sumo_outputs))


@dataclass
class _Worker:
    proc: Any
    conn: Connection
    job: Job | None = None
    released: bool = False
    """Told to stop (None sent): it exits on its own."""

    def release(self) -> None:
        if not self.released:
            self.released = True
            try:
                self.conn.send(None)
            except OSError:
                self.proc.kill()


def _death_reason(exitcode: int | None) -> str:
    if exitcode is not None and exitcode < 0:
        try:
            name = signal.Signals(-exitcode).name
        except ValueError:
            name = f"signal {-exitcode}"
        return f"WorkerDied: the worker process was killed by {name} during this run; a fresh worker went on with the batch"
    return f"WorkerDied: the worker process exited with code {exitcode} during this run; a fresh worker went on with the batch"


class _Pool:
    """Worker processes started with ``spawn`` (no inherited pipes), one job at a time each."""

    def __init__(self, size: int, root: Path, sumo_outputs: tuple[str, ...]) -> None:
        self.ctx = mp.get_context("spawn")
        self.size = size
        self.args = (os.getpid(), str(root), sumo_outputs)
        self.workers: list[_Worker] = []

    def start(self) -> _Worker:
        # spawn makes sure multiprocessing's resource tracker runs, and starting it unblocks SIGINT
        # in this thread: start it first, so that the block below holds for the worker's spawn
        resource_tracker.ensure_running()
        # A Ctrl-C while spawn hands the worker its start-up data must not cut that short (the
        # worker would die reading it, with a traceback): blocking SIGINT in this thread is not
        # enough (another thread of the process can take the signal and Python still raises here),
        # so the handler only notes it, and it is raised once the worker has started
        interrupted: list[int] = []
        handler = signal.signal(signal.SIGINT, lambda signum, frame: interrupted.append(signum))
        try:
            w = self._spawn()
        finally:
            signal.signal(signal.SIGINT, handler)
        if interrupted:
            raise KeyboardInterrupt
        return w

    def _spawn(self) -> _Worker:
        for attempt in range(3):
            parent_end, child_end = self.ctx.Pipe()
            proc = self.ctx.Process(target=worker_main, args=(child_end, *self.args), daemon=True, name="coop-sim batch worker")
            # the child starts with SIGINT blocked (inherited mask): a Ctrl-C during its start-up
            # cannot interrupt it half-way; the batch alone reacts and stops the workers
            old = signal.pthread_sigmask(signal.SIG_BLOCK, {signal.SIGINT})
            try:
                proc.start()
            except OSError:
                # killed while spawn handed it its start-up data (a broken pipe): it never ran
                # a job; start another
                parent_end.close()
                child_end.close()
                if attempt == 2:
                    raise
                continue
            finally:
                signal.pthread_sigmask(signal.SIG_SETMASK, old)
            child_end.close()
            w = _Worker(proc, parent_end)
            self.workers.append(w)
            return w
        raise AssertionError("unreachable")

    def stop(self, now: bool) -> None:
        for w in self.workers:
            if now:
                w.proc.kill()
            else:
                w.release()
        for w in self.workers:
            w.proc.join(timeout=10)
            if w.proc.is_alive():
                w.proc.kill()
                w.proc.join()
            w.conn.close()
        self.workers = []


def plan(scenarios: list[str], modes: list[str], seeds: int, jobs: int) -> list[tuple[str, str, str]]:
    """Check the arguments and load each scenario once: (source, name, sha256) per scenario."""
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
    # fail early on a bad scenario, before any worker starts; a scenario is known by its name
    # (given by name or by path, it is one partition value)
    out: list[tuple[str, str, str]] = []
    for s in scenarios:
        sc = loader.load(s)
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
        self.t0 = time.perf_counter()

    def __call__(self, key: RunKey, status: str, peak: float | None, error: str) -> None:
        self.finished += 1
        self.failed += status != "ok"
        elapsed = time.perf_counter() - self.t0
        eta = elapsed / self.finished * (self.total - self.finished)
        what = f"peak decel {peak:.2f} m/s^2" if status == "ok" and peak is not None else f"FAILED: {error}"
        print(
            f"[{self.finished}/{self.total}] {key.scenario} {key.mode} seed {key.seed}: {what} ({elapsed:.0f} s elapsed, ~{eta:.0f} s left)",
            flush=True,
        )


def batch_jobs(scenarios: list[str], modes: list[str], seeds: int, jobs: int) -> list[Job]:
    """scenarios x modes x seeds as jobs (checked as :func:`plan` checks them)."""
    return [
        Job(source, RunKey(name, m, seed), sha)
        for source, name, sha in plan(scenarios, modes, seeds, jobs)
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
) -> int:
    return run_jobs(batch_jobs(scenarios, modes, seeds, jobs), out, jobs, force, sumo_outputs, engine=engine, address=address)


def run_jobs(
    all_jobs: Sequence[Job],
    out: Path,
    jobs: int,
    force: bool = False,
    sumo_outputs: tuple[str, ...] = (),
    *,
    engine: str = "local",
    address: str | None = None,
    what: str = "batch",
) -> int:
    """Run what is not done yet on an engine, then the combined summary; the exit code (0 ok, 1 a
    run failed, 130 interrupted)."""
    if engine not in ENGINES:
        raise ScenarioError(f"--engine {engine!r}: use one of {', '.join(ENGINES)}")
    if jobs < 1:
        raise ScenarioError(f"--jobs {jobs}: give at least 1 worker process")
    out = out.resolve()  # the workers (Ray: on other nodes) write here
    layout = BatchLayout(out)
    todo = [j for j in all_jobs if force or not is_done(layout, j)]  # resumable: a completed run is not redone (a failed or stale one is)
    skipped = len(all_jobs) - len(todo)
    progress = Progress(len(todo))
    rows = 0

    def finish() -> None:  # the combined summary, while the engine lets its workers go
        nonlocal rows
        rows = layout.finish({"coop_sim.batch": f"{len(todo)} runs to do, {skipped} already done", "coop_sim.version": __version__})

    if engine == "ray":
        try:
            from coop_sim.apps.ray_engine import run_on_ray
        except ImportError as exc:
            raise ScenarioError(f"--engine ray needs Ray ({exc}): pip install 'coop-sim[ray]'") from exc

        print(
            f"{what}: {len(todo)} runs to do, {skipped} already done, Ray tasks on {address or 'a local Ray instance'} -> {out}/",
            flush=True,
        )
        interrupted = run_on_ray(
            todo, out, sumo_outputs, progress, address=address, max_workers=jobs if address is None else None, after_runs=finish
        )
    else:
        jobs = min(jobs, max(len(todo), 1))
        print(f"{what}: {len(todo)} runs to do, {skipped} already done, {jobs} worker process(es) -> {out}/", flush=True)
        pool = _Pool(jobs, out, sumo_outputs)
        interrupted = _run_local(todo, pool, layout, progress)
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
    print(
        f"results: {out}/summary/, ego/, vehicles/, events/ (hive-partitioned scenario=/mode=/seed=), {rows} runs in {layout.combined}, {progress.failed} failed"
    )
    return 1 if progress.failed else 0


def _run_local(
    todo: Sequence[Job],
    pool: _Pool,
    layout: BatchLayout,
    report: Callable[[RunKey, str, float | None, str], None],
) -> bool:
    """The jobs on the pool's worker processes; True if interrupted (Ctrl-C, SIGTERM), when the
    workers have been killed. Otherwise each worker has been told to stop as it ran out of runs
    (the caller joins them: :meth:`_Pool.stop`)."""
    queue = deque(todo)
    jobs = pool.size

    def assign(w: _Worker) -> None:
        w.job = queue.popleft() if queue else None
        if w.job is None:
            w.release()  # nothing left for it: it exits while the others finish
            return
        try:
            w.conn.send(w.job)
        except OSError:
            pass  # the worker died before it got the job: its sentinel reports the run failed

    interrupted = False
    try:
        for _ in range(jobs if todo else 0):
            assign(pool.start())
        while any(w.job is not None for w in pool.workers):
            for w in pool.workers:
                if w.released:
                    w.proc.join(timeout=0)  # reaped once it has exited (no zombie until the batch ends)
            busy = [w for w in pool.workers if w.job is not None]
            ready = set(wait([w.conn for w in busy] + [w.proc.sentinel for w in busy]))
            for w in busy:
                if w.conn in ready or w.conn.poll():
                    try:
                        status, key, peak, error = w.conn.recv()
                    except (EOFError, OSError):
                        pass  # the worker died: its sentinel says how, below
                    else:
                        report(key, status, peak, error)
                        assign(w)
                        continue
                if w.proc.sentinel in ready or not w.proc.is_alive():
                    w.proc.join()
                    assert w.job is not None
                    error = _death_reason(w.proc.exitcode)
                    layout.write_failed(w.job.key, error, _params(w.job))
                    report(w.job.key, "failed", None, error)
                    w.conn.close()
                    pool.workers.remove(w)
                    if queue:
                        assign(pool.start())
    except KeyboardInterrupt:
        interrupted = True
    except BaseException:
        pool.stop(now=True)
        raise
    if interrupted:
        pool.stop(now=True)
    return interrupted
