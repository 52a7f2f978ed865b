"""``coop-sim batch --engine ray`` on a real Ray cluster of two nodes on this machine: the same
dataset as the local pool (timing columns aside), resumable the same way, and a worker killed in
the middle of a run is retried by Ray and leaves no partial run.

No sleeps race a process: the kill waits (with a deadline) for a worker process whose title says it
is running a run, and the batch is waited for to its end.
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
from collections.abc import Callable
from pathlib import Path

import pyarrow as pa
import pyarrow.parquet as pq
import pytest

from coop_sim.contracts.columns import TIMING_COLUMNS
from tests.helpers import wait_until
from tests.system.test_batch import HeldScenario, long_scenario

ray = pytest.importorskip("ray")
from ray.cluster_utils import Cluster  # noqa: E402

REPO = Path(__file__).resolve().parents[2]
CLI = [sys.executable, "-m", "coop_sim.apps.cli"]
TABLES = ("summary", "ego", "vehicles", "events")


@pytest.fixture(scope="module")
def cluster():
    """A head node and a worker node, one CPU each (two raylets: tasks are spread over both).

    Ray starts its workers at nice 15 (``RAY_worker_niceness``): beside two busy loops at nice 0 a
    worker got a few percent of a core, and a retried long run outlasted any deadline. The test's
    raylets inherit nice 0, as the batch's own processes have."""
    with pytest.MonkeyPatch.context() as mp:
        mp.setenv("RAY_worker_niceness", "0")
        c = Cluster(initialize_head=True, head_node_args={"num_cpus": 1, "include_dashboard": False})
        c.add_node(num_cpus=1)
        c.wait_for_nodes()
        try:
            yield c
        finally:
            c.shutdown()


def batch(out: Path, *extra: str) -> subprocess.CompletedProcess:
    cmd = [*CLI, "batch", "--out", str(out), *extra]
    return subprocess.run(cmd, capture_output=True, text=True, cwd=REPO, timeout=600)


def dataset(out: Path) -> dict[str, list[tuple]]:
    """Every file of every run, its rows sorted, the timing columns left out."""
    found: dict[str, list[tuple]] = {}
    for table in TABLES:
        for p in sorted((out / table).glob("scenario=*/mode=*/seed=*/*.parquet")):
            tab = pq.ParquetFile(p).read()
            tab = tab.drop_columns([c for c in tab.column_names if c in TIMING_COLUMNS])
            found[p.relative_to(out).as_posix()] = sorted(tuple(r.values()) for r in tab.to_pylist())
    return found


def same(a: list[tuple], b: list[tuple]) -> bool:
    return pa.array([repr(r) for r in a]).equals(pa.array([repr(r) for r in b]))


def test_ray_engine_writes_the_local_pools_dataset_and_resumes(cluster, tmp_path) -> None:
    args = ("--scenarios", "s2_sports_car", "--modes", "reactive,automated", "--seeds", "2")
    local = batch(tmp_path / "local", *args, "--jobs", "2")
    assert local.returncode == 0, local.stdout + local.stderr
    on_ray = batch(tmp_path / "ray", *args, "--engine", "ray", "--address", cluster.address)
    assert on_ray.returncode == 0, on_ray.stdout + on_ray.stderr
    assert "4 runs to do, 0 already done" in on_ray.stdout
    assert on_ray.stdout.count("peak decel") == 4, "progress: one line per finished run"
    a, b = dataset(tmp_path / "local"), dataset(tmp_path / "ray")
    assert sorted(a) == sorted(b) and len(a) == 16
    differ = [k for k in a if not same(a[k], b[k])]
    assert not differ, f"files that differ between the engines: {differ}"
    rows = pq.ParquetFile(tmp_path / "ray" / "runs.parquet").read()
    assert rows.num_rows == 4 and set(rows.column("status").to_pylist()) == {"ok"}
    # resumable exactly as the local pool: done runs are skipped, one more seed is run
    again = batch(tmp_path / "ray", "--scenarios", "s2_sports_car", "--modes", "reactive,automated", "--seeds", "3", "--engine", "ray",
                  "--address", cluster.address)  # fmt: skip
    assert again.returncode == 0, again.stdout + again.stderr
    assert "2 runs to do, 4 already done" in again.stdout


def _running_task_pids() -> list[int]:
    """Ray worker processes that are running a run now (Ray titles them ``ray::<function>``)."""
    out = []
    for entry in os.listdir("/proc"):
        if entry.isdigit():
            try:
                cmd = Path(f"/proc/{entry}/cmdline").read_bytes()
            except OSError:
                continue
            if cmd.startswith(b"ray::_run_task"):
                out.append(int(entry))
    return out


def _long_ray_batch(
    cluster, tmp_path: Path, out: Path, act: Callable[[subprocess.Popen, list[int]], None], held: bool = False
) -> tuple[int, str, str]:
    """A Ray batch of one long run (many seconds of wall time; ``held``: one that cannot end, held
    reading its scenario); ``act(batch, task pids)`` once a Ray worker is running it; (exit code,
    stdout, stderr) when the batch has ended."""
    scenario = HeldScenario(tmp_path, "long_s2") if held else None
    path = scenario.path if scenario is not None else long_scenario(tmp_path)
    cmd = [*CLI, "batch", "--out", str(out), "--scenarios", str(path), "--modes", "automated", "--engine", "ray",
           "--address", cluster.address]  # fmt: skip
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, cwd=REPO)
    try:
        first = ""
        if scenario is not None:
            assert proc.stdout is not None
            first = proc.stdout.readline()  # planned: the batch has read the scenario
            assert "1 runs to do" in first, first
            scenario.wait_held(_running_task_pids, 1)
        act(proc, wait_until(_running_task_pids, timeout_s=120, what="a Ray worker running the run"))
        # a deadline, not a pace: Ray's retry of a killed task is a new worker, then the whole long
        # run again (beside two busy loops, before the workers ran at nice 0, more than 300 s)
        stdout, stderr = proc.communicate(timeout=900)
    finally:
        if scenario is not None:
            scenario.close()
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    return proc.returncode, first + stdout, stderr


@pytest.mark.timeout(1500)  # the batch's deadline of 900 s after the worker's start (120 s)
def test_a_worker_killed_mid_run_is_retried_and_leaves_no_partial_run(cluster, tmp_path) -> None:
    out = tmp_path / "killed"
    code, stdout, stderr = _long_ray_batch(cluster, tmp_path, out, lambda batch, pids: os.kill(pids[0], signal.SIGKILL))
    assert code == 0, stdout + stderr
    assert "[1/1] long_s2 automated seed 0: peak decel" in stdout, stdout
    rows = pq.ParquetFile(out / "runs.parquet").read().to_pylist()
    assert [r["status"] for r in rows] == ["ok"], "Ray ran the task again and it finished"
    assert not list(out.rglob("*.tmp")), "the killed attempt left no temporary file"
    assert sorted(p.name for p in out.rglob("*.parquet") if p.name != "runs.parquet") == [
        "ego.parquet",
        "events.parquet",
        "summary.parquet",
        "vehicles.parquet",
    ]


def test_sigterm_stops_a_ray_batch_as_ctrl_c_does(cluster, tmp_path) -> None:
    """ray.init puts in its own SIGTERM handler (an exit); the batch's is put back: SIGTERM cancels
    the tasks, keeps what finished, leaves no partial run and exits 130, as Ctrl-C does."""
    out = tmp_path / "terminated"
    code, stdout, stderr = _long_ray_batch(cluster, tmp_path, out, lambda batch, pids: batch.send_signal(signal.SIGTERM), held=True)
    assert code == 130, stdout + stderr
    assert "interrupted; 0 finished runs are kept" in stderr, stderr
    wait_until(lambda: not _running_task_pids(), timeout_s=60, what="the cancelled task's worker gone")
    assert not list(out.rglob("*.tmp")), "the cancelled run left no temporary file"
    assert not list(out.rglob("summary.parquet")), "no run of it counts as done"
