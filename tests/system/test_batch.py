"""coop-sim batch as a process: parallel workers, resumable, failed runs recorded, the combined
summary; and batches that survive their workers (Ctrl-C, a crashed worker, a killed batch, a
half-written run, one scenario by path and by name).

The fault tests never race a signal against a run's end: they signal while runs are held (each
blocked reading its scenario, a named pipe the test writes nothing more to), and wait on conditions
with deadlines.
"""

from __future__ import annotations

import ast
import os
import signal
import subprocess
import sys
import textwrap
import threading
from collections.abc import Callable
from pathlib import Path

import pyarrow.dataset as ds
import pyarrow.parquet as pq
import pytest

from tests.helpers import wait_until

REPO = Path(__file__).resolve().parents[2]
CLI = [sys.executable, "-m", "coop_sim.apps.cli"]


def batch(out: Path, *extra: str) -> subprocess.CompletedProcess:
    cmd = [*CLI, "batch", "--out", str(out), "--jobs", "2", *extra]
    return subprocess.run(cmd, capture_output=True, text=True, cwd=REPO, timeout=600)


def runs(out: Path) -> list[dict]:
    return pq.ParquetFile(out / "runs.parquet").read().to_pylist()


def long_scenario(tmp_path: Path, name: str = "long_s2") -> Path:
    """s2 with 600 s of simulation and an ego at 4 m/s (it stays on the 3 km road): a run takes
    many seconds of wall time (about 3 s alone on a free core). A test whose signal must land mid-run holds it instead (HeldScenario)."""
    path = tmp_path / f"{name}.toml"
    text = (REPO / "scenarios" / "s2_sports_car.toml").read_text()
    ego = "[ego]\nlane = 1\ns_m = 300.0\nspeed_mps = 30.0\ndesired_speed_mps = 30.0\n"
    assert ego in text
    text = text.replace(ego, ego.replace("30.0", "4.0")).replace('name = "s2_sports_car"', f'name = "{name}"')
    path.write_text(text.replace("duration_s = 30.0", "duration_s = 600.0"))
    assert "duration_s = 600.0" in path.read_text()
    return path


class HeldScenario:
    """s2 as a named pipe (FIFO): the batch reads it once as it plans, then each worker's run
    blocks reading it, held until the test lets go (:meth:`close`). A signal sent while
    a run is held lands before that run can end, however loaded the machine."""

    def __init__(self, tmp_path: Path, name: str = "held_s2") -> None:
        self.path = tmp_path / f"{name}.toml"
        self.text = (REPO / "scenarios" / "s2_sports_car.toml").read_text().replace('name = "s2_sports_car"', f'name = "{name}"')
        os.mkfifo(self.path)
        self.writer: int | None = None
        self.feeder = threading.Thread(target=self.path.write_text, args=(self.text,), daemon=True)
        self.feeder.start()  # blocks until the batch opens the file to plan

    def wait_held(self, pids: Callable[[], list[int]], count: int) -> None:
        """Once the batch has planned (its first line printed): wait until ``count`` of ``pids()``
        have the scenario open, each blocked reading it (a run started and held)."""
        self.feeder.join(timeout=60)
        assert not self.feeder.is_alive(), "the batch never read the scenario"

        def open_writer() -> bool:  # opens once a reader waits (no data is ever written)
            try:
                self.writer = os.open(self.path, os.O_WRONLY | os.O_NONBLOCK)  # may be fd 0 under pytest
            except OSError:
                return False
            return True

        wait_until(open_writer, 120, "a worker reading the scenario")
        wait_until(lambda: len([p for p in pids() if self.reading(p)]) >= count, 120, f"{count} runs held reading the scenario")

    def reading(self, pid: int) -> bool:
        try:
            return any(os.readlink(f"/proc/{pid}/fd/{fd}") == str(self.path) for fd in os.listdir(f"/proc/{pid}/fd"))
        except OSError:
            return False

    def serve(self) -> None:
        """Let go: the held runs read nothing more (end of file), and every later reader (the batch
        recording a failed run's parameters reads the scenario again) gets the whole text, until
        :meth:`close`."""
        if self.writer is not None:
            os.close(self.writer)
            self.writer = None
        self.serving = True

        def feed() -> None:
            while self.serving:
                try:
                    self.path.write_text(self.text)  # blocks until a reader opens the pipe
                except BrokenPipeError:
                    continue  # that reader went away mid-read (the killed worker's open pipe): serve the next

        self.server = threading.Thread(target=feed, daemon=True)
        self.server.start()

    def close(self) -> None:
        if self.writer is not None:
            os.close(self.writer)
            self.writer = None
        if getattr(self, "serving", False):
            self.serving = False
            reader = os.open(self.path, os.O_RDONLY | os.O_NONBLOCK)  # unblocks a feeder waiting for a reader
            self.server.join(timeout=10)
            os.close(reader)


def workers(pid: int) -> list[int]:
    """The batch's worker processes (not multiprocessing's resource tracker)."""
    out = []
    for child in children(pid):
        try:
            if b"spawn_main" in Path(f"/proc/{child}/cmdline").read_bytes():
                out.append(child)
        except OSError:
            pass
    return out


def children(pid: int) -> list[int]:
    """The live child processes of ``pid`` (Linux /proc)."""
    out = []
    for entry in os.listdir("/proc"):
        if entry.isdigit():
            try:
                stat = Path(f"/proc/{entry}/stat").read_text()
            except OSError:
                continue
            fields = stat.rsplit(")", 1)[1].split()
            if int(fields[1]) == pid and fields[0] != "Z":
                out.append(int(entry))
    return out


def alive(pid: int) -> bool:
    try:
        stat = Path(f"/proc/{pid}/stat").read_text()
    except OSError:
        return False
    return stat.rsplit(")", 1)[1].split()[0] != "Z"


def start(out: Path, *args: str, jobs: str = "2") -> subprocess.Popen:
    cmd = [*CLI, "batch", "--out", str(out), "--jobs", jobs, *args]
    return subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, cwd=REPO, start_new_session=True)


def test_batch_runs_resumes_and_reports(tmp_path) -> None:
    """Four runs, then the same batch with one more seed: the finished runs are skipped. (A failed
    run, recorded and retried, is tested with a worker killed mid-run below and in
    tests/integration/test_unrecorded_runs.py: every scenario now runs in every mode, a scenario
    without a [driver] table gets the default virtual participant.)"""
    out = tmp_path / "b"
    done = batch(out, "--scenarios", "s2_sports_car,bg_traffic", "--modes", "automated,cooperative", "--seeds", "1")
    assert done.returncode == 0, done.stdout + done.stderr
    assert "4 runs to do, 0 already done" in done.stdout
    assert "0 failed" in done.stdout
    status = {(r["scenario"], r["mode"]): r["status"] for r in runs(out)}
    assert status == {(s, m): "ok" for s in ("s2_sports_car", "bg_traffic") for m in ("automated", "cooperative")}
    assert not list(out.rglob("*.tmp")), "no temporary file left behind"
    # the summary dataset: one schema for both scenarios' parameters
    summary = ds.dataset(out / "summary", format="parquet", partitioning="hive").to_table()
    assert summary.num_rows == 4 and "param_background_density_veh_per_km_lane" in summary.column_names
    # resume with one more seed: the 4 completed runs are skipped
    again = batch(out, "--scenarios", "s2_sports_car,bg_traffic", "--modes", "automated,cooperative", "--seeds", "2")
    assert "4 runs to do, 4 already done" in again.stdout, again.stdout
    assert len(runs(out)) == 8
    # the report: the measured scenarios and the plots, from the dataset
    rep = subprocess.run([*CLI, "report", str(out)], capture_output=True, text=True, cwd=REPO, timeout=300)
    assert rep.returncode == 0, rep.stderr
    page = (out / "report" / "index.html").read_text()
    assert "The paper's scenarios, measured" in page and "s2_sports_car" in page
    assert "peak decel cooperative" in page and "LC before cut-in cooperative" in page
    for png in ("peak_decel.png", "s2_sports_car.png", "bg_traffic.png"):
        assert (out / "report" / png).read_bytes()[:4] == b"\x89PNG"


def test_report_of_a_missing_dataset_is_a_clear_error(tmp_path) -> None:
    rep = subprocess.run([*CLI, "report", str(tmp_path / "nothing")], capture_output=True, text=True, cwd=REPO, timeout=60)
    assert rep.returncode == 2 and "no runs.parquet" in rep.stderr


def test_bad_batch_arguments_are_one_line(tmp_path) -> None:
    for args, words in (
        (["--seeds", "-1"], "argument --seeds: '-1': give a whole number >= 1"),
        (["--seeds", "1", "--jobs", "0"], "argument --jobs: '0': give a whole number >= 1"),
        (["--seeds", "1", "--modes", "manual"], "unknown mode 'manual'"),
        (["--seeds", "1", "--sumo-output", "fcd,tripinfo"], "unknown output tripinfo; use any of fcd,ssm,lanechange"),
    ):
        done = batch(tmp_path / "x", "--scenarios", "s2_sports_car", *args)
        assert done.returncode == 2, (args, done.stdout, done.stderr)
        lines = done.stderr.strip().splitlines()
        assert len(lines) == 1 and words in lines[0], (args, done.stderr)
    assert not (tmp_path / "x").exists() or not list((tmp_path / "x").rglob("*.parquet"))


def test_ctrl_c_stops_promptly_and_the_batch_resumes(tmp_path) -> None:
    """Ctrl-C while the first runs are in progress (held: they cannot end before it lands): the
    batch exits with 130 without waiting for them (it does not run the rest), leaves no
    half-written run, and the same command resumes."""
    scenario = HeldScenario(tmp_path)
    out = tmp_path / "c"
    proc = start(out, "--scenarios", str(scenario.path), "--modes", "automated", "--seeds", "4")
    try:
        assert proc.stdout is not None
        first = proc.stdout.readline()
        assert "4 runs to do" in first, first
        scenario.wait_held(lambda: workers(proc.pid), 2)
        pids = children(proc.pid)
        os.killpg(proc.pid, signal.SIGINT)  # like Ctrl-C in a terminal: the whole process group
        _, err = proc.communicate(timeout=60)
    finally:
        scenario.close()
    assert proc.returncode == 130, err
    assert "interrupted" in err and "Traceback" not in err, err
    wait_until(lambda: not any(alive(p) for p in pids), 10, "the workers to be gone")
    assert not list((out / "summary").rglob("*.parquet")), "no run could have finished"
    for table in ("ego", "vehicles", "events"):
        assert not list((out / table).rglob("*.parquet")) if (out / table).exists() else True
    again = batch(out, "--scenarios", "s2_sports_car", "--modes", "automated", "--seeds", "1")
    assert again.returncode == 0, again.stdout + again.stderr


def test_a_crashed_worker_fails_its_run_and_a_fresh_worker_goes_on(tmp_path) -> None:
    """One worker, two runs: the worker is killed with SIGSEGV during the first (held reading its
    scenario: it has its job and cannot have finished); that run is recorded as failed with the
    reason, a fresh worker does the second."""
    scenario = HeldScenario(tmp_path, "crash_s2")
    quick = tmp_path / "quick_s2.toml"
    quick.write_text((REPO / "scenarios" / "s2_sports_car.toml").read_text().replace('name = "s2_sports_car"', 'name = "quick_s2"'))
    out = tmp_path / "s"
    proc = start(out, "--scenarios", f"{scenario.path},{quick}", "--modes", "automated", "--seeds", "1", jobs="1")
    try:
        assert proc.stdout is not None
        assert "2 runs to do" in proc.stdout.readline()
        # the worker is started before the batch plans: killed then, it would be replaced with no run
        # blamed; held reading the scenario, it is running the first run
        scenario.wait_held(lambda: workers(proc.pid), 1)
        (worker,) = [p for p in workers(proc.pid) if scenario.reading(p)]
        os.kill(worker, signal.SIGSEGV)
        scenario.serve()
        stdout, err = proc.communicate(timeout=300)
    finally:
        scenario.close()
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    assert proc.returncode == 1, stdout + err
    rows = {r["scenario"]: r for r in runs(out)}
    assert rows["crash_s2"]["status"] == "failed"
    assert "killed by SIGSEGV" in rows["crash_s2"]["error"]
    assert rows["quick_s2"]["status"] == "ok", "the batch went on with a fresh worker"
    assert not (out / "ego" / "scenario=crash_s2").exists()
    assert "1 failed" in stdout


def test_killing_the_batch_kills_its_workers_and_a_half_written_run_is_redone(tmp_path) -> None:
    scenario = HeldScenario(tmp_path)
    out = tmp_path / "k"
    proc = start(out, "--scenarios", str(scenario.path), "--modes", "automated", "--seeds", "2")
    try:
        assert proc.stdout is not None
        assert "2 runs to do" in proc.stdout.readline()
        scenario.wait_held(lambda: workers(proc.pid), 2)
        pids = children(proc.pid)  # the workers and multiprocessing's resource tracker
        os.kill(proc.pid, signal.SIGKILL)
        proc.communicate(timeout=30)
    finally:
        scenario.close()
    wait_until(lambda: not any(alive(p) for p in pids), 10, "the workers to die with the batch")
    # what a kill between the renames leaves: a run's ego, vehicles and events files, no summary
    # (the summary is renamed last), and a hidden temporary file: not done, redone
    src = tmp_path / "src"
    done = batch(src, "--scenarios", "s2_sports_car", "--modes", "automated", "--seeds", "1")
    assert done.returncode == 0, done.stderr
    half = tmp_path / "half"
    part = "scenario=s2_sports_car/mode=automated/seed=0"
    for table in ("ego", "vehicles", "events"):
        (half / table / part).mkdir(parents=True)
        (half / table / part / f"{table}.parquet").write_bytes((src / table / part / f"{table}.parquet").read_bytes())
    (half / "summary" / part).mkdir(parents=True)
    (half / "summary" / part / ".summary.parquet.tmp").write_bytes(b"half")
    again = batch(half, "--scenarios", "s2_sports_car", "--modes", "automated", "--seeds", "1")
    assert "1 runs to do, 0 already done" in again.stdout, again.stdout
    assert not list(half.rglob("*.tmp"))
    assert [r["status"] for r in runs(half)] == ["ok"]


def test_a_scenario_by_path_and_by_name_is_one_scenario(tmp_path) -> None:
    out = tmp_path / "p"
    by_path = batch(out, "--scenarios", str(REPO / "scenarios" / "s2_sports_car.toml"), "--modes", "automated", "--seeds", "1")
    assert by_path.returncode == 0, by_path.stderr
    by_name = batch(out, "--scenarios", "s2_sports_car", "--modes", "automated", "--seeds", "1")
    assert "0 runs to do, 1 already done" in by_name.stdout, by_name.stdout
    assert [p.name for p in (out / "summary").iterdir()] == ["scenario=s2_sports_car"]
    both = batch(out, "--scenarios", f"s2_sports_car,{REPO / 'scenarios' / 's2_sports_car.toml'}", "--seeds", "1")
    assert both.returncode == 2 and "is scenario 's2_sports_car' again" in both.stderr


def test_every_worker_starts_with_ctrl_c_blocked_even_the_first(tmp_path) -> None:
    """A worker is spawned with SIGINT blocked (a Ctrl-C during its start-up must not kill it half
    way with a traceback: the batch alone reacts). multiprocessing starts its resource tracker on
    the first spawn and unblocks SIGINT in the parent while doing so; the pool starts the tracker
    before it blocks, so the first worker's spawn, too, happens with SIGINT blocked. Checked in a
    fresh process (no tracker running yet) by the signal mask at each spawn."""
    probe = textwrap.dedent(
        """
        import signal, sys
        from multiprocessing import util
        from pathlib import Path
        masks = []
        original = util.spawnv_passfds
        def spy(path, args, passfds):
            masks.append(signal.SIGINT in signal.pthread_sigmask(signal.SIG_BLOCK, []))
            return original(path, args, passfds)
        util.spawnv_passfds = spy
        from coop_sim.apps.pool import Pool
        pool = Pool(2)
        pool.start()
        pool.start()
        pool.stop(now=True)
        print(masks)
        """
    )
    done = subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True, timeout=120, cwd=REPO)
    assert done.returncode == 0, done.stderr
    masks = ast.literal_eval(done.stdout.strip().splitlines()[-1])
    assert len(masks) == 3, f"the tracker and two workers: {masks}"
    assert masks[1:] == [True, True], f"SIGINT blocked at each worker's spawn: {masks}"


@pytest.mark.parametrize("signame", ["SIGINT", "SIGTERM"])
def test_a_ctrl_c_while_a_worker_is_handed_its_start_up_data_waits_until_it_has_it(tmp_path, signame) -> None:
    """In a fresh process with a second thread (which, not blocking SIGINT, takes the signal, as
    libraries' threads do in a batch), a Ctrl-C (or a SIGTERM, which the batch command makes an
    interrupt) arrives while spawn writes the worker's start-up data: the start completes, the
    worker gets all of it (it starts and stops cleanly, exit 0, no traceback), and the interrupt is
    raised after."""
    probe = textwrap.dedent(
        f"""
        import os, signal, threading, time
        from multiprocessing import reduction
        from pathlib import Path
        signal.signal(signal.SIGTERM, signal.default_int_handler)  # as the batch command does
        threading.Thread(target=time.sleep, args=(60,), daemon=True).start()
        original = reduction.dump
        def dump(obj, file, protocol=None):
            os.kill(os.getpid(), signal.{signame})  # while the start-up data is written
            time.sleep(0.2)
            return original(obj, file, protocol)
        reduction.dump = dump
        from coop_sim.apps.pool import Pool
        pool = Pool(1)
        try:
            pool.start()
            print("not interrupted")
        except KeyboardInterrupt:
            reduction.dump = original
            w = pool.workers[0]
            w.conn.send(None)
            w.proc.join(60)
            print("interrupted after the start; worker exit", w.proc.exitcode)
        """
    )
    done = subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True, timeout=120, cwd=REPO)
    assert done.returncode == 0, done.stderr
    assert done.stdout.strip().splitlines()[-1] == "interrupted after the start; worker exit 0", done.stdout + done.stderr
    assert "Traceback" not in done.stderr, done.stderr


def test_workers_started_early_are_stopped_when_not_needed_or_when_the_batch_fails_first(tmp_path) -> None:
    """The batch command starts its workers before it knows what is to do (they import meanwhile):
    one batch of one run on a pool of two uses one worker (the other, never given a job, is killed
    at once, not waited for); a batch that fails before its runs (an unknown scenario) stops both."""
    from coop_sim.apps.batch import run_batch
    from coop_sim.apps.pool import Pool
    from coop_sim.contracts.errors import ScenarioError

    out = (tmp_path / "one").resolve()
    with Pool.prestarted(2) as pool:
        procs = [w.proc for w in pool.workers]
        assert len(procs) == 2 and all(p.is_alive() for p in procs)
        assert run_batch(["s1_truck_overtake"], ["automated"], 1, out, 2, pool=pool) == 0
        assert sorted(p.exitcode for p in procs) == [-signal.SIGKILL, 0], "one ran the run and stopped, one was never needed"
    assert [(r["scenario"], r["status"]) for r in runs(out)] == [("s1_truck_overtake", "ok")]
    with Pool.prestarted(2) as pool:  # resumed: nothing to do
        procs = [w.proc for w in pool.workers]
        assert run_batch(["s1_truck_overtake"], ["automated"], 1, out, 2, pool=pool) == 0
        assert [p.exitcode for p in procs] == [-signal.SIGKILL, -signal.SIGKILL], "neither was needed"

    with Pool.prestarted(2) as pool:
        procs = [w.proc for w in pool.workers]
        try:
            run_batch(["no_such_scenario"], ["automated"], 1, tmp_path / "bad", 2, pool=pool)
        except ScenarioError:
            pass
        else:
            raise AssertionError("an unknown scenario is an error")
    assert all(p.exitcode is not None for p in procs), "both stopped when the batch failed"
    assert not (tmp_path / "bad").exists()


def test_a_worker_that_died_starting_up_is_replaced_and_no_run_is_blamed(tmp_path) -> None:
    """A worker started early that dies before its first job (here SIGKILL; in life the OOM
    killer while all import at once) is replaced: every run is done, none recorded as failed."""
    from coop_sim.apps.batch import run_batch
    from coop_sim.apps.pool import Pool

    out = tmp_path.resolve()
    with Pool.prestarted(2) as pool:
        dead = pool.workers[0].proc
        dead.kill()
        wait_until(lambda: not dead.is_alive(), timeout_s=30, what="the killed worker gone")
        assert run_batch(["s1_truck_overtake"], ["automated"], 2, out, 2, pool=pool) == 0
    assert sorted((r["seed"], r["status"]) for r in runs(out)) == [(0, "ok"), (1, "ok")]
