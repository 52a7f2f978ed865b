"""Batch throughput with 1 vs 2 worker processes (target >= 1.8x), measured in this one run.

python benchmarks/bench_batch.py [--runs 8]
"""

from __future__ import annotations

import argparse
import subprocess
import sys
import tempfile
import time
from pathlib import Path

REPO = Path(__file__).resolve().parent.parent


def batch(out: Path, jobs: int, seeds: int) -> float:
    cmd = [sys.executable, "-m", "coop_sim.apps.cli", "batch", "--scenarios", "s1_truck_overtake,s2_sports_car", "--modes", "automated",
           "--seeds", str(seeds), "--jobs", str(jobs), "--out", str(out)]  # fmt: skip
    t0 = time.perf_counter()
    subprocess.run(cmd, check=True, capture_output=True, cwd=REPO)
    return time.perf_counter() - t0


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--seeds", type=int, default=4, help="seeds per scenario (2 scenarios, automated)")
    args = ap.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        one = batch(Path(tmp) / "one", 1, args.seeds)
        two = batch(Path(tmp) / "two", 2, args.seeds)
    n = 2 * args.seeds
    print(f"{n} automated runs: 1 worker {one:.1f} s, 2 workers {two:.1f} s -> throughput x{one / two:.2f} (target >= 1.8x)")


if __name__ == "__main__":
    main()
