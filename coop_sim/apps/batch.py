"""``coop-sim batch``: scenarios x modes x seeds in worker processes (one libsumo each), resumable.

Results form a hive-partitioned dataset ``OUT/scenario=/mode=/seed=/`` with a combined
``OUT/summary.parquet``. A run already done (status "ok") is not redone; a failed one is recorded
with its error and retried next time.
"""

from __future__ import annotations

import sys
import time
from concurrent.futures import ProcessPoolExecutor, as_completed
from pathlib import Path
from typing import Any

from coop_sim.contracts.columns import MODES
from coop_sim.contracts.errors import ScenarioError
from coop_sim.results import parquet_io
from coop_sim.results.run_files import write_failed
from coop_sim.scenario import loader


def batch_job(job: tuple[str, str, str, int, str]) -> tuple[str, str, int, str, dict[str, Any] | None, str]:
    """One run of a batch, in a worker process (one libsumo per process)."""
    from coop_sim.apps.runner import run_one

    source, name, mode, seed, out = job
    try:
        return name, mode, seed, "ok", run_one(source, mode, Path(out), seed, []), ""
    except Exception as exc:  # a failed run is recorded and the batch goes on
        error = f"{type(exc).__name__}: {exc}"
        write_failed(Path(out), name, mode, seed, error)
        return name, mode, seed, "failed", None, error


def run_batch(scenarios: list[str], modes: list[str], seeds: int, out: Path, jobs: int, force: bool = False) -> int:
    for m in modes:
        if m not in MODES:
            raise ScenarioError(f"--modes: unknown mode {m!r}; use any of {', '.join(MODES)}")
    # fail early on a bad scenario, before any worker starts; a scenario is known by its name
    # (given by name or by path, it is one partition value)
    names: dict[str, str] = {}
    for s in scenarios:
        name = loader.load(s).name
        if name in names.values():
            raise ScenarioError(f"--scenarios: {s!r} is scenario {name!r} again; give each scenario once")
        names[s] = name
    todo, skipped = [], 0
    for s, name in names.items():
        for m in modes:
            for seed in range(seeds):
                run_dir = out / f"scenario={name}" / f"mode={m}" / f"seed={seed}"
                done = run_dir / "summary.parquet"
                if done.exists() and not force and parquet_io.first_value(done, "status") == "ok":
                    skipped += 1  # resumable: a completed run is not redone (a failed one is retried)
                    continue
                todo.append((s, name, m, seed, str(run_dir)))
    print(f"batch: {len(todo)} runs to do, {skipped} already done, {jobs} worker process(es) -> {out}/", flush=True)
    t0 = time.perf_counter()
    failed = 0
    pool: ProcessPoolExecutor | None = None
    try:
        pool = ProcessPoolExecutor(max_workers=jobs)
        futures = [pool.submit(batch_job, job) for job in todo]
        for i, fut in enumerate(as_completed(futures), 1):
            name, mode, seed, status, summary, error = fut.result()
            elapsed = time.perf_counter() - t0
            eta = elapsed / i * (len(todo) - i)
            what = f"peak decel {summary['peak_decel_mps2']:.2f} m/s^2" if summary else f"FAILED: {error}"
            failed += status == "failed"
            print(f"[{i}/{len(todo)}] {name} {mode} seed {seed}: {what} ({elapsed:.0f} s elapsed, ~{eta:.0f} s left)", flush=True)
    except KeyboardInterrupt:
        print("batch: interrupted; finished runs are kept, run the same command again to resume", file=sys.stderr, flush=True)
        if pool is not None:
            pool.shutdown(wait=False, cancel_futures=True)
        return 130
    finally:
        if pool is not None:
            pool.shutdown(wait=True, cancel_futures=True)
    rows = parquet_io.combine(sorted(out.glob("scenario=*/mode=*/seed=*/summary.parquet")), out / "summary.parquet")
    print(f"results: {out}/ (hive-partitioned scenario=/mode=/seed=), {rows} runs in {out}/summary.parquet, {failed} failed")
    return 1 if failed else 0
