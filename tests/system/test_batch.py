"""coop-sim batch: parallel workers, resumable, failed runs recorded, a combined summary."""

import subprocess
import sys
from pathlib import Path

import pyarrow.dataset as ds
import pyarrow.parquet as pq

REPO = Path(__file__).resolve().parents[2]


def batch(out: Path, *extra: str) -> subprocess.CompletedProcess:
    cmd = [sys.executable, "-m", "coop_sim.apps.cli", "batch", "--out", str(out), "--jobs", "2", *extra]
    return subprocess.run(cmd, capture_output=True, text=True, cwd=REPO, timeout=600)


def test_batch_runs_resumes_and_records_failures(tmp_path) -> None:
    out = tmp_path / "b"
    # bg_traffic has no [driver]: its cooperative run fails, is recorded, and the batch goes on
    done = batch(out, "--scenarios", "s2_sports_car,bg_traffic", "--modes", "automated,cooperative", "--seeds", "1")
    assert done.returncode == 1, done.stdout + done.stderr
    assert "4 runs to do, 0 already done" in done.stdout
    assert "1 failed" in done.stdout
    summary = pq.read_table(out / "summary.parquet").to_pylist()
    status = {(r["scenario"], r["mode"]): r["status"] for r in summary}
    assert status == {
        ("s2_sports_car", "automated"): "ok",
        ("s2_sports_car", "cooperative"): "ok",
        ("bg_traffic", "automated"): "ok",
        ("bg_traffic", "cooperative"): "failed",
    }
    failed = next(r for r in summary if r["status"] == "failed")
    assert "[driver]" in failed["error"]
    assert not list(out.rglob("*.tmp")), "no temporary file left behind"
    # the hive-partitioned runs open as one dataset
    ego = ds.dataset(
        sorted(str(p) for p in out.glob("scenario=*/mode=*/seed=*/ego.parquet")),
        format="parquet",
        partitioning=ds.HivePartitioning.discover(),
        partition_base_dir=str(out),
    )
    assert set(ego.to_table(columns=["mode"]).column("mode").to_pylist()) == {"automated", "cooperative"}
    # resume with one more seed: the 3 completed runs are skipped, the failed one is retried
    again = batch(out, "--scenarios", "s2_sports_car,bg_traffic", "--modes", "automated,cooperative", "--seeds", "2")
    assert "5 runs to do, 3 already done" in again.stdout, again.stdout
    assert pq.read_table(out / "summary.parquet").num_rows == 8
    # the report: the paper's table and the plots, from the dataset
    rep = subprocess.run(
        [sys.executable, "-m", "coop_sim.apps.cli", "report", str(out)], capture_output=True, text=True, cwd=REPO, timeout=300
    )
    assert rep.returncode == 0, rep.stderr
    page = (out / "report" / "index.html").read_text()
    assert "The paper's table" in page and "s2_sports_car" in page
    assert "Failed runs" in page and "needs a [driver] table" in page, "failed runs are listed with their error"
    assert "peak decel cooperative" in page and "LC before cut-in cooperative" in page
    for png in ("peak_decel.png", "s2_sports_car.png", "bg_traffic.png"):
        assert (out / "report" / png).read_bytes()[:4] == b"\x89PNG"


def test_report_of_a_missing_dataset_is_a_clear_error(tmp_path) -> None:
    rep = subprocess.run(
        [sys.executable, "-m", "coop_sim.apps.cli", "report", str(tmp_path / "nothing")],
        capture_output=True,
        text=True,
        cwd=REPO,
        timeout=60,
    )
    assert rep.returncode == 2 and "no summary.parquet" in rep.stderr


def test_ctrl_c_stops_cleanly_and_the_batch_resumes(tmp_path) -> None:
    """Ctrl-C while runs are in progress: the batch stops with 130, leaves no half-written run, and
    the same command resumes. The interrupt is sent once the batch says it started, while its first
    runs (60 s of simulation each, seconds of wall time) cannot have finished: no race with the
    batch's own end."""
    import os
    import signal

    scenario = tmp_path / "long_s2.toml"
    text = (REPO / "scenarios" / "s2_sports_car.toml").read_text()
    scenario.write_text(text.replace('name = "s2_sports_car"', 'name = "long_s2"').replace("duration_s = 30.0", "duration_s = 60.0"))
    assert "duration_s = 60.0" in scenario.read_text()
    out = tmp_path / "c"
    args = ["--scenarios", str(scenario), "--modes", "automated", "--seeds", "4"]
    cmd = [sys.executable, "-m", "coop_sim.apps.cli", "batch", "--out", str(out), "--jobs", "2", *args]
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, cwd=REPO, start_new_session=True)
    assert proc.stdout is not None
    first = proc.stdout.readline()
    assert "4 runs to do" in first, first
    os.killpg(proc.pid, signal.SIGINT)  # like Ctrl-C in a terminal: the whole process group
    _, err = proc.communicate(timeout=120)
    assert proc.returncode == 130, err
    assert "interrupted" in err
    assert not list(out.rglob("*.tmp"))
    for run in out.glob("scenario=*/mode=*/seed=*"):  # a run directory is complete or empty, never half written
        names = sorted(p.name for p in run.iterdir())
        assert names in ([], ["ego.parquet", "events.parquet", "summary.parquet", "vehicles.parquet"]), names
    again = batch(out, *args)
    assert again.returncode == 0, again.stdout + again.stderr
    assert pq.read_table(out / "summary.parquet").num_rows == 4
