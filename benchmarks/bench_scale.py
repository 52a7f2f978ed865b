"""Batch scaling and dense traffic, each figure a ratio measured in this one run:

- local pool, 2 workers against 1 worker, on the same batch of 16+ runs (throughput; ideal 2x on 2 cores);
- Ray (a two-node cluster of this machine, one CPU per node, started before the clock runs) against
  the local pool with 2 workers, the same batch (wall time of the whole ``coop-sim batch`` command:
  its start, connecting to Ray, the runs, the combined summary);
- ``bg_traffic`` automated against bare SUMO stepping of the same scene (``bench_tick.measure``).

Both batch figures are measured on 16 runs (``--seeds 8``) and again on a larger batch of 64
(``--large-seeds 32``, ``--large-rounds 2``; 0 seeds skips it): a batch's fixed costs (the command's start, each
worker process's imports, the combined summary: about 0.9 s on this machine with the local pool,
about 1.3 s more with Ray) weigh less on more runs, as in a study's batches (the paper's families
are 189 runs).

    python benchmarks/bench_scale.py [--seeds 8] [--large-seeds 32] [--no-ray] [--no-dense]
"""

from __future__ import annotations

import argparse
import subprocess
import sys
import tempfile
import time
from pathlib import Path

REPO = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(REPO / "benchmarks"))


def batch(out: Path, seeds: int, *extra: str) -> float:
    cmd = [sys.executable, "-m", "coop_sim.apps.cli", "batch", "--scenarios", "s1_truck_overtake,s2_sports_car", "--modes", "automated",
           "--seeds", str(seeds), "--out", str(out), *extra]  # fmt: skip
    t0 = time.perf_counter()
    done = subprocess.run(cmd, capture_output=True, text=True, cwd=REPO)
    if done.returncode != 0:
        raise SystemExit(f"batch failed: {done.stdout}{done.stderr}")
    return time.perf_counter() - t0


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--seeds", type=int, default=8, help="seeds per scenario (2 scenarios, automated): 2 x seeds runs")
    ap.add_argument("--no-ray", action="store_true")
    ap.add_argument("--no-dense", action="store_true")
    ap.add_argument("--repeats", type=int, default=2, help="dense: runs of each (best of)")
    ap.add_argument("--rounds", type=int, default=2, help="batches: rounds of the four batches, alternating (best of)")
    ap.add_argument("--large-seeds", type=int, default=32, help="the larger batch: seeds per scenario (0: skip)")
    ap.add_argument("--large-rounds", type=int, default=2, help="the larger batch: rounds of its three batches, alternating (best of)")
    args = ap.parse_args()
    n, n_large = 2 * args.seeds, 2 * args.large_seeds
    lines = []
    times: dict[str, list[float]] = {"one": [], "two": [], "ray": [], "local": []}
    large: dict[str, list[float]] = {}
    cluster = None
    if not args.no_ray:
        from ray.cluster_utils import Cluster

        cluster = Cluster(initialize_head=True, head_node_args={"num_cpus": 1, "include_dashboard": False})
        cluster.add_node(num_cpus=1)
        cluster.wait_for_nodes()
    try:
        with tempfile.TemporaryDirectory() as tmp:
            for r in range(args.rounds):  # alternating, best of each: a shared machine's noise only adds time
                times["one"].append(batch(Path(tmp) / f"one{r}", args.seeds, "--jobs", "1"))
                times["two"].append(batch(Path(tmp) / f"two{r}", args.seeds, "--jobs", "2"))
                if cluster is not None:
                    times["ray"].append(batch(Path(tmp) / f"ray{r}", args.seeds, "--engine", "ray", "--address", cluster.address))
                    times["local"].append(batch(Path(tmp) / f"local{r}", args.seeds, "--jobs", "2"))
            for r in range(args.large_rounds if args.large_seeds else 0):
                large.setdefault("one", []).append(batch(Path(tmp) / f"large_one{r}", args.large_seeds, "--jobs", "1"))
                large.setdefault("two", []).append(batch(Path(tmp) / f"large_two{r}", args.large_seeds, "--jobs", "2"))
                if cluster is not None:
                    large.setdefault("ray", []).append(
                        batch(Path(tmp) / f"large_ray{r}", args.large_seeds, "--engine", "ray", "--address", cluster.address)
                    )
    finally:
        if cluster is not None:
            cluster.shutdown()
    one, two = min(times["one"]), min(times["two"])
    lines.append(
        f"local pool, {n} automated runs (best of {args.rounds}): 1 worker {one:.1f} s, 2 workers {two:.1f} s -> 2 workers / 1 worker throughput x{one / two:.2f}"
    )
    if cluster is not None:
        on_ray, local = min(times["ray"]), min(times["local"] + times["two"])
        lines.append(
            f"the same {n} runs (best of {args.rounds}): Ray (two nodes, 1 CPU each) {on_ray:.1f} s, local pool (2 workers) {local:.1f} s -> Ray / local pool wall time x{on_ray / local:.2f}"
        )
    if large:
        one, two = min(large["one"]), min(large["two"])
        lines.append(
            f"local pool, {n_large} automated runs (best of {args.large_rounds}): 1 worker {one:.1f} s, 2 workers {two:.1f} s -> 2 workers / 1 worker throughput x{one / two:.2f}"
        )
        if "ray" in large:
            on_ray = min(large["ray"])
            lines.append(
                f"the same {n_large} runs (best of {args.large_rounds}): Ray (two nodes, 1 CPU each) {on_ray:.1f} s, local pool (2 workers) {two:.1f} s -> Ray / local pool wall time x{on_ray / two:.2f}"
            )
    if not args.no_dense:
        from bench_tick import measure

        m = measure("bg_traffic", "automated", args.repeats)
        lines.append(
            f"bg_traffic automated / bare SUMO stepping: x{m['ratio_best']:.2f} (median pairwise x{m['ratio_median']:.2f}); "
            f"automated {m['rtf']:.1f}x real time, bare {m['bare_rtf']:.1f}x"
        )
    print("\n".join(lines))


if __name__ == "__main__":
    main()
