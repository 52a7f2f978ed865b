"""A 1,000-run sweep on a two-node Ray cluster of this machine, its driver killed and resumed.

    python benchmarks/sweep_1000.py [--sweep sweeps/noise_and_speed_1000.toml] [--out DIR] [--kill-after 300]

Starts the cluster (``ray.cluster_utils.Cluster``, one CPU per node), runs ``coop-sim sweep FILE
--engine ray --address ...``, kills that driver process with SIGKILL once ``--kill-after`` runs have
finished (read from its progress lines), runs the same command again and checks it resumes (the
finished runs are not redone), then writes the report. Prints the counts and the wall times.
"""

from __future__ import annotations

import argparse
import os
import re
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import pyarrow.parquet as pq

REPO = Path(__file__).resolve().parent.parent
CLI = [sys.executable, "-m", "coop_sim.apps.cli"]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--sweep", default=str(REPO / "sweeps" / "noise_and_speed_1000.toml"))
    ap.add_argument("--out", default=None, help="default: a temporary directory")
    ap.add_argument("--kill-after", type=int, default=300, help="kill the driver once this many runs have finished")
    args = ap.parse_args()
    from ray.cluster_utils import Cluster

    out = Path(args.out or tempfile.mkdtemp(prefix="sweep1000-"))
    cluster = Cluster(initialize_head=True, head_node_args={"num_cpus": 1, "include_dashboard": False})
    cluster.add_node(num_cpus=1)
    cluster.wait_for_nodes()
    cmd = [*CLI, "sweep", args.sweep, "--out", str(out), "--engine", "ray", "--address", cluster.address]
    try:
        t0 = time.perf_counter()
        proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, text=True, cwd=REPO)
        assert proc.stdout is not None
        total = None
        for line in proc.stdout:
            if m := re.search(r"(\d+) runs to do, (\d+) already done", line):
                total = int(m[1]) + int(m[2])
            if (m := re.match(r"\[(\d+)/", line)) and int(m[1]) >= args.kill_after:
                os.kill(proc.pid, signal.SIGKILL)
                break
        proc.wait()
        first = time.perf_counter() - t0
        done_at_kill = len(list((out / "summary").glob("*/*/*/summary.parquet")))
        print(
            f"first driver: killed (SIGKILL) after {args.kill_after} runs reported, {first:.0f} s; {done_at_kill} of {total} runs on disk"
        )
        t1 = time.perf_counter()
        again = subprocess.run(cmd, capture_output=True, text=True, cwd=REPO)
        second = time.perf_counter() - t1
        m = re.search(r"(\d+) runs to do, (\d+) already done", again.stdout)
        print(f"second driver: exit {again.returncode}, {m[0] if m else '?'}, {second:.0f} s")
        if again.returncode != 0:
            print(again.stdout[-3000:], again.stderr[-3000:])
    finally:
        cluster.shutdown()
    rows = pq.ParquetFile(out / "runs.parquet").read()
    status = rows.column("status").to_pylist()
    print(f"{out}/runs.parquet: {rows.num_rows} runs, {status.count('ok')} ok, {rows.num_rows - status.count('ok')} failed")
    rep = subprocess.run([*CLI, "report", str(out)], capture_output=True, text=True, cwd=REPO)
    print(rep.stdout.strip() or rep.stderr[-2000:])


if __name__ == "__main__":
    main()
