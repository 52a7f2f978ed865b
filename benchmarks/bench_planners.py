"""The two planners side by side: planning time per tick, and the dense run against bare SUMO.

    python benchmarks/bench_planners.py [--repeats 3] [--density 60]

1. Planning ms per planning tick (the controller's ``plan_time_ms``: candidates, QP building and
   solving, the joint planner's lateral QPs and iterations), median and p99, per planner, for
   ``bg_traffic`` at ``--density`` vehicles per km and lane and for s1-s3 (their nominal runs).
2. The dense automated run (``bg_traffic`` at that density) against bare SUMO stepping of the same
   scene (``SumoBackend.advance``, the same vehicles inserted, nothing read), the three alternating
   within one run of this script (machines are shared: noise only adds time, so the best of
   ``--repeats`` each, with the median of the pairwise ratios beside it), and the joint planner's
   run over the longitudinal one's.

The targets (issue 30): p99 under 50 ms with the joint planner (the live service steps at 10 Hz),
the joint run at most 1.3x the longitudinal one, the longitudinal run at x3.45 bare or better.
"""

from __future__ import annotations

import argparse
import statistics
import tempfile
import time
from pathlib import Path

import numpy as np
from bench_tick import bare  # the same bare SUMO stepping (this script runs from benchmarks/)

from coop_sim.control.automated import AutomatedController
from coop_sim.cosim.runs import run_mode
from coop_sim.planning.registry import choose
from coop_sim.results.run_files import RunResult, write_result
from coop_sim.scenario import loader

PLANNERS = ("longitudinal", "joint")
FAMILIES = ("s1_truck_overtake", "s2_sports_car", "s3_ramp_merge")


def run(sc: loader.Scenario, planner: str) -> tuple[RunResult, float]:
    """One automated run with ``planner`` and its files: (the result, wall time in s)."""
    t0 = time.perf_counter()
    result = run_mode(sc, "automated", controller=AutomatedController(planner=choose(planner)))
    with tempfile.TemporaryDirectory() as tmp:
        write_result(result, Path(tmp))
    return result, time.perf_counter() - t0


def plan_ms(result: RunResult) -> np.ndarray:
    """The planning time of every tick that planned (ms)."""
    ego = result.recorder.ego
    return np.array([ms for ms, status in zip(ego["plan_time_ms"], ego["plan_status"], strict=True) if status != "following" and ms])


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--density", type=float, default=60.0, help="bg_traffic's vehicles per km and lane (default 60)")
    args = ap.parse_args()
    dense = loader.load("bg_traffic", overrides=[f"background.density_veh_per_km_lane={args.density}"])
    walls: dict[str, list[float]] = {"bare": [], **{p: [] for p in PLANNERS}}
    times: dict[tuple[str, str], np.ndarray] = {}
    for k in range(args.repeats):
        walls["bare"].append(bare(dense))
        for p in PLANNERS:
            result, wall = run(dense, p)
            walls[p].append(wall)
            if k == 0:
                times[("bg_traffic", p)] = plan_ms(result)
        print(
            f"repeat {k + 1}/{args.repeats}: bare {walls['bare'][-1]:.1f} s, " + ", ".join(f"{p} {walls[p][-1]:.1f} s" for p in PLANNERS),
            flush=True,
        )
    for name in FAMILIES:
        sc = loader.load(name)
        for p in PLANNERS:
            times[(name, p)] = plan_ms(run(sc, p)[0])
    print(f"\nplanning per tick (ms), median / p99 / max, bg_traffic at {args.density:g} veh/km/lane and the nominal runs:")
    print(f"  {'scenario':<20} " + " ".join(f"{p:>26}" for p in PLANNERS))
    for name in ("bg_traffic", *FAMILIES):
        cells = []
        for p in PLANNERS:
            ms = times[(name, p)]
            cells.append(f"{np.median(ms):8.2f} {np.percentile(ms, 99):8.2f} {ms.max():8.2f}")
        print(f"  {name:<20} " + " ".join(f"{c:>26}" for c in cells))
    best = {k: min(v) for k, v in walls.items()}
    pair = {p: statistics.median(f / b for f, b in zip(walls[p], walls["bare"], strict=True)) for p in PLANNERS}
    print(f"\ndense automated run / bare SUMO stepping (best of {args.repeats} each; median pairwise):")
    for p in PLANNERS:
        print(f"  {p:<13} x{best[p] / best['bare']:.2f} (x{pair[p]:.2f})")
    ratio = statistics.median(j / lo for j, lo in zip(walls["joint"], walls["longitudinal"], strict=True))
    print(f"  joint / longitudinal: x{best['joint'] / best['longitudinal']:.2f} best of each (x{ratio:.2f} median pairwise)")
    p99 = max(np.percentile(times[(n, "joint")], 99) for n in ("bg_traffic", *FAMILIES))
    print(f"\njoint planner p99 over these scenes: {p99:.1f} ms (target under 50 ms)")


if __name__ == "__main__":
    main()
