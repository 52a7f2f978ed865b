"""A batch on a full disk loses no run: a real 200 KiB filesystem (tmpfs, mounted in a mount
namespace of its own, so nothing outside the test sees it or outlives it).

The batch whose results do not fit exits 1 with one clear line and no traceback (no worker dies
recording a failure on the same full disk); once space is back (the filesystem grown to 64 MiB),
the same command completes every run and writes the combined summary. Every other writer (the
driver's session file, Parquet, SUMO's outputs, credentials, docs, the report, videos ...) fails on
a full disk and leaves no file, its temporary one removed (``tests/system/disk_writers.py``)."""

from __future__ import annotations

import json
import shutil
import subprocess
import sys
import textwrap
from pathlib import Path

import pyarrow.parquet as pq
import pytest

from coop_sim.paths import scenarios_dir
from tests.helpers import REPO

SIZE = "200k"
#: What the filler leaves free of the 200 KiB: room for the first files, not for a run.
FREE_KIB = 24


def unshare_works() -> bool:
    if shutil.which("unshare") is None:
        return False
    done = subprocess.run(["unshare", "-rm", "sh", "-c", "mount -t tmpfs -o size=16k tmpfs /mnt 2>/dev/null || mount -t tmpfs -o size=16k tmpfs /tmp"],
                          capture_output=True, timeout=30)  # fmt: skip
    return done.returncode == 0


pytestmark = pytest.mark.skipif(not unshare_works(), reason="needs `unshare -rm` and tmpfs mounts (a mount namespace of its own)")


def short_scenario(tmp_path: Path) -> Path:
    text = (scenarios_dir() / "s1_truck_overtake.toml").read_text().replace("duration_s = 30.0", "duration_s = 3.0")
    path = tmp_path / "short_s1.toml"
    path.write_text(text.replace('name = "s1_truck_overtake"', 'name = "short_s1"'))
    return path


@pytest.mark.timeout(600)
def test_a_batch_on_a_full_disk_exits_1_with_one_line_and_resumes_once_space_is_back(tmp_path) -> None:
    disk, copy = tmp_path / "disk", tmp_path / "copy"
    disk.mkdir()
    out = disk / "out"
    cmd = [sys.executable, "-m", "coop_sim.apps.cli", "batch", "--scenarios", str(short_scenario(tmp_path)), "--modes", "automated",
           "--seeds", "4", "--jobs", "2", "--out", str(out)]  # fmt: skip
    line = " ".join(f"'{c}'" for c in cmd)
    script = textwrap.dedent(f"""
        set -u
        mount -t tmpfs -o size={SIZE} tmpfs '{disk}'
        avail=$(df -k --output=avail '{disk}' | tail -1)
        head -c $(( (avail - {FREE_KIB}) * 1024 )) /dev/zero > '{disk}/filler'
        {line} > '{tmp_path}/full.out' 2> '{tmp_path}/full.err'
        echo "full: $?" > '{tmp_path}/codes'
        rm '{disk}/filler'
        mount -o remount,size=64m '{disk}'
        {line} > '{tmp_path}/again.out' 2> '{tmp_path}/again.err'
        echo "again: $?" >> '{tmp_path}/codes'
        cp -r '{out}' '{copy}'
    """)
    subprocess.run(["unshare", "-rm", "sh", "-c", script], cwd=REPO, timeout=540, check=True)
    codes = dict(ln.split(": ") for ln in (tmp_path / "codes").read_text().split("\n") if ln)
    full_out, full_err = (tmp_path / "full.out").read_text(), (tmp_path / "full.err").read_text()
    assert codes["full"] == "1", (full_out, full_err)
    assert "Traceback" not in full_out + full_err, full_err
    lines = [ln for ln in full_err.splitlines() if ln.strip()]
    assert len(lines) == 1 and "No space left on device" in lines[0] and "run the same command again" in lines[0], full_err
    assert "FAILED" in full_out, full_out  # the runs that did not fit, each on its progress line
    again_out, again_err = (tmp_path / "again.out").read_text(), (tmp_path / "again.err").read_text()
    assert codes["again"] == "0", (again_out, again_err)
    rows = pq.ParquetFile(copy / "runs.parquet").read().to_pylist()
    assert sorted(r["seed"] for r in rows) == [0, 1, 2, 3] and {r["status"] for r in rows} == {"ok"}, json.dumps(rows, default=str)[:2000]
    assert not [p for p in copy.rglob("*") if p.name.endswith(".tmp")], "nothing half-written is left"


@pytest.mark.timeout(120)
def test_a_run_on_a_full_disk_says_where_and_what_to_do_and_leaves_no_file(tmp_path) -> None:
    """``coop-sim run``: one line naming the disk of --out and the fix, no traceback, no result file."""
    disk = tmp_path / "disk"
    disk.mkdir()
    out = disk / "run"
    cmd = [sys.executable, "-m", "coop_sim.apps.cli", "run", str(short_scenario(tmp_path)), "--out", str(out)]
    line = " ".join(f"'{c}'" for c in cmd)
    script = f"mount -t tmpfs -o size=24k tmpfs '{disk}' && {line} > '{tmp_path}/out' 2> '{tmp_path}/err'; echo $? > '{tmp_path}/code'; ls -A '{out}' > '{tmp_path}/left' 2>&1"
    subprocess.run(["unshare", "-rm", "sh", "-c", script], cwd=REPO, timeout=100, check=True)
    err = (tmp_path / "err").read_text()
    assert (tmp_path / "code").read_text().strip() == "2", err
    assert "Traceback" not in err and len(err.strip().splitlines()) == 1, err
    assert f"no space left on the disk of {out}" in err and "run the same command again" in err, err
    assert (tmp_path / "left").read_text().strip() == "", "no file of the run is left"


@pytest.mark.timeout(300)
def test_a_cooperative_run_on_a_200_kib_disk_leaves_nothing_and_the_next_run_has_the_disk(tmp_path) -> None:
    """The reported case: the run's driver session (269 kB) does not fit on 200 KiB. Its temporary
    file is removed with the error, so the disk is as empty as before and a short run fits after it."""
    disk = tmp_path / "disk"
    disk.mkdir()
    first = [*CLI, "run", "s2_sports_car", "--mode", "cooperative", "--out", str(disk / "run1")]
    second = [*CLI, "run", str(short_scenario(tmp_path)), "--mode", "automated", "--out", str(disk / "run2")]
    script = textwrap.dedent(f"""
        set -u
        mount -t tmpfs -o size={SIZE} tmpfs '{disk}'
        {quoted(first)} > '{tmp_path}/out1' 2> '{tmp_path}/err1'; echo $? > '{tmp_path}/code1'
        find '{disk}' -type f > '{tmp_path}/left'
        {quoted(second)} > '{tmp_path}/out2' 2> '{tmp_path}/err2'; echo $? > '{tmp_path}/code2'
        ls -A '{disk}/run2' > '{tmp_path}/run2'
    """)
    subprocess.run(["unshare", "-rm", "sh", "-c", script], cwd=REPO, timeout=280, check=True)
    err = (tmp_path / "err1").read_text()
    assert (tmp_path / "code1").read_text().strip() == "2", err
    assert "Traceback" not in err and len(err.strip().splitlines()) == 1 and "no space left on the disk of" in err, err
    assert (tmp_path / "left").read_text() == "", "no file (no session.gaze.jsonl.tmp) is left on the disk"
    assert (tmp_path / "code2").read_text().strip() == "0", (tmp_path / "err2").read_text()
    assert "summary.parquet" in (tmp_path / "run2").read_text().split()


CLI = [sys.executable, "-m", "coop_sim.apps.cli"]


def quoted(cmd: list[str]) -> str:
    return " ".join(f"'{c}'" for c in cmd)


@pytest.fixture(scope="module")
def full_disk_writers(tmp_path_factory) -> dict[str, dict]:
    """Every writer of :mod:`tests.system.disk_writers` on a 64 KiB tmpfs filled to the last byte."""
    tmp = tmp_path_factory.mktemp("writers")
    disk, inputs = tmp / "disk", tmp / "inputs"
    disk.mkdir()
    inputs.mkdir()
    script = textwrap.dedent(f"""
        set -u
        mount -t tmpfs -o size=64k tmpfs '{disk}'
        head -c 1M /dev/zero > '{disk}/filler' 2>/dev/null
        {quoted([sys.executable, "-m", "tests.system.disk_writers", str(disk), str(inputs)])} > '{tmp}/results' 2> '{tmp}/err'
        echo $? > '{tmp}/code'
        df -k --output=used '{disk}' | tail -1 > '{tmp}/used_after'
        du -k '{disk}/filler' | cut -f1 > '{tmp}/filler'
    """)
    subprocess.run(["unshare", "-rm", "sh", "-c", script], cwd=REPO, timeout=280, check=True)
    assert (tmp / "code").read_text().strip() == "0", (tmp / "err").read_text()
    used, filler = int((tmp / "used_after").read_text()), int((tmp / "filler").read_text())
    assert used == filler, f"the writers left {used - filler} KiB on the disk"
    return json.loads((tmp / "results").read_text())


@pytest.mark.timeout(300)
@pytest.mark.parametrize("writer", ["session", "parquet", "sumo_outputs", "lane_changes", "credentials", "markdown_block",
                                    "contracts_js", "network", "export_sumocfg", "video"])  # fmt: skip
def test_each_writer_on_a_full_disk_fails_and_leaves_no_file(full_disk_writers, writer) -> None:
    got = full_disk_writers[writer]
    assert got["error"] is not None, f"{writer} wrote on a full disk?"
    assert got["left"] == [], f"{writer} left {got['left']} ({got['error']})"


@pytest.mark.timeout(300)
def test_the_report_on_a_full_disk_is_one_line_and_leaves_no_file(tmp_path) -> None:
    """``coop-sim report``: its page, figures and CSVs (DATASET/report/, here a full 64 KiB tmpfs)."""
    data = tmp_path / "data"
    cmd = [*CLI, "batch", "--scenarios", str(short_scenario(tmp_path)), "--modes", "automated", "--seeds", "1", "--out", str(data)]
    subprocess.run(cmd, cwd=REPO, timeout=200, check=True, capture_output=True)
    report = data / "report"
    report.mkdir()
    script = textwrap.dedent(f"""
        set -u
        mount -t tmpfs -o size=64k tmpfs '{report}'
        head -c 1M /dev/zero > '{report}/filler' 2>/dev/null
        {quoted([*CLI, "report", str(data)])} > '{tmp_path}/out' 2> '{tmp_path}/err'; echo $? > '{tmp_path}/code'
        find '{report}' -type f ! -name filler > '{tmp_path}/left'
    """)
    subprocess.run(["unshare", "-rm", "sh", "-c", script], cwd=REPO, timeout=100, check=True)
    err = (tmp_path / "err").read_text()
    assert (tmp_path / "code").read_text().strip() == "2", err
    assert "Traceback" not in err and len(err.strip().splitlines()) == 1 and "no space left" in err, err
    assert (tmp_path / "left").read_text() == "", "no file of the report is left"
