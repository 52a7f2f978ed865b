"""Planning time per controller tick and the real-time factor of an automated s1 run with about 50
vehicles, beside bare SUMO stepping of the same scene, all measured in this one run.

Target: >= 30x real time on one core with Clarabel. Scenes: s1 with background traffic so that
about 50 vehicles are in the simulation (the default), and optionally bg_traffic (about 50 vehicles
within the ego's range, a much larger network population).

    python benchmarks/bench_planning.py [--repeats 3] [--dense]
"""

from __future__ import annotations

import argparse
import statistics
import time

import numpy as np

from coop_sim.cosim.runs import run_mode
from coop_sim.scenario import loader as scenario
from coop_sim.sim.sumo import SumoBackend, libsumo
from coop_sim.sim.traffic import spawn

S1_50 = ["background.density_veh_per_km_lane=6", "background.inflow_veh_per_h=0", "background.clearance_m=40", "duration_s=60"]


def bare(sc: scenario.Scenario) -> tuple[float, int]:
    t0 = time.perf_counter()
    with SumoBackend() as backend:
        corridor = backend.start(sc.network, step_length_s=sc.step_length_s, seed=sc.seed, world_range_m=sc.world_range_m)
        background = spawn(sc, corridor, backend)
        backend.advance()
        n = libsumo.vehicle.getIDCount()
        for _ in range(sc.steps - 1):
            backend.advance()
            background.inflow()
    return time.perf_counter() - t0, n


def measure(label: str, sc: scenario.Scenario, repeats: int) -> None:
    bares, fulls, plan_ms, qps, in_range = [], [], [], [], []
    n_total = 0
    for _ in range(repeats):
        b, n_total = bare(sc)
        bares.append(b)
        t0 = time.perf_counter()
        result = run_mode(sc, "automated")
        fulls.append(time.perf_counter() - t0)
        ego = result.recorder.ego
        ticks = [i for i, st in enumerate(ego["plan_status"]) if st in ("ok", "fallback")]
        plan_ms += [ego["plan_time_ms"][i] for i in ticks]
        qps += [ego["qps_solved"][i] for i in ticks]
        in_range.append(len(result.recorder.vehicles["t_s"]) / max(len(ego["t_s"]), 1))
    sim = sc.duration_s
    b, f = min(bares), min(fulls)
    print(
        f"{label}: {n_total} vehicles in the simulation, {statistics.median(in_range):.0f} within the ego's {sc.world_range_m:.0f} m range"
    )
    print(f"  planning per tick (all candidates x compositions): median {statistics.median(plan_ms):.2f} ms, p95 {np.percentile(plan_ms, 95):.2f} ms, "
          f"{statistics.mean(qps):.2f} QPs per tick")  # fmt: skip
    print(f"  bare SUMO stepping : best {b:.2f} s of {repeats} -> {sim / b:.0f}x real time")
    print(f"  automated run      : best {f:.2f} s of {repeats} -> {sim / f:.1f}x real time (target >= 30x); {f / b:.2f}x the bare stepping")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--dense", action="store_true", help="also bg_traffic (about 50 vehicles around the ego)")
    args = ap.parse_args()
    measure("s1_truck_overtake + background", scenario.load("s1_truck_overtake", overrides=S1_50), args.repeats)
    if args.dense:
        measure("bg_traffic", scenario.load("bg_traffic"), args.repeats)


if __name__ == "__main__":
    main()
