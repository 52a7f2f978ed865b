"""Loop overhead: the co-simulation loop with recording vs bare libsumo stepping of the same scene
(and, beside it, the loop with the perception and prediction that every mode records by default).

Both are measured in this one run, alternating, so machine noise hits both alike. The figure is the
ratio of the best of N runs of each (noise on a shared machine only ever adds time), with the median
of the pairwise ratios beside it; target <= 1.5x. Also the reactive run's real-time factor.

    python benchmarks/bench_loop.py [--scenario bg_traffic] [--repeats 3]
"""

from __future__ import annotations

import argparse
import statistics
import time

from coop_sim.cosim.runs import run_mode
from coop_sim.results.run_files import write_result
from coop_sim.scenario import loader as scenario
from coop_sim.sim.sumo import SumoBackend
from coop_sim.sim.traffic import spawn


def bare(sc: scenario.Scenario) -> float:
    """Start SUMO, insert the same vehicles, step the same number of steps; read nothing."""
    t0 = time.perf_counter()
    with SumoBackend() as backend:
        corridor = backend.start(sc.network, step_length_s=sc.step_length_s, seed=sc.seed, world_range_m=sc.world_range_m)
        background = spawn(sc, corridor, backend)
        for _ in range(sc.steps):
            backend.advance()
            background.inflow()
    return time.perf_counter() - t0


def full(sc: scenario.Scenario, out: str, foresight: bool = True) -> tuple[float, dict]:
    t0 = time.perf_counter()
    result = run_mode(sc, "reactive", foresight_in_reactive=foresight)
    write_result(result, __import__("pathlib").Path(out))
    return time.perf_counter() - t0, result.summary


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--scenario", default="bg_traffic")
    ap.add_argument("--repeats", type=int, default=7)
    args = ap.parse_args()
    sc = scenario.load(args.scenario)
    import tempfile

    bares, fulls, plain, rtfs, n_veh = [], [], [], [], 0.0
    with tempfile.TemporaryDirectory() as tmp:
        for i in range(args.repeats):
            bares.append(bare(sc))
            t, summary = full(sc, f"{tmp}/run{i}")
            fulls.append(t)
            rtfs.append(summary["sim_time_s"] / t)
            plain.append(full(sc, f"{tmp}/plain{i}", foresight=False)[0])
        import pyarrow.parquet as pq

        veh = pq.read_table(f"{tmp}/run0/vehicles.parquet", columns=["t_s"]).num_rows
        n_veh = veh / sc.steps
    b, f, p = min(bares), min(fulls), min(plain)
    pairwise = statistics.median(x / y for x, y in zip(plain, bares, strict=True))
    print(f"scenario {sc.name}: {sc.duration_s:g} s simulated, {sc.steps} steps, {n_veh:.0f} vehicles in the ego's range per step")
    print(f"bare libsumo stepping  : best {b:.3f} s of {args.repeats}  ({sc.duration_s / b:.0f}x real time)")
    print(
        f"loop with recording    : best {p:.3f} s of {args.repeats}  ({sc.duration_s / p:.0f}x real time; reading, events, recording, Parquet)"
    )
    print(f"loop / bare            : {p / b:.2f}x best-of-{args.repeats}, {pairwise:.2f}x median pairwise  (target <= 1.5x)")
    print(
        f"with perception and prediction recorded (the default): best {f:.3f} s, {f / b:.2f}x bare, "
        f"{max(rtfs):.0f}x real time (median {statistics.median(rtfs):.0f}x)"
    )


if __name__ == "__main__":
    main()
