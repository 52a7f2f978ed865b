"""Outcomes per scenario family and mode: the deceleration analysis over the variant families.

Runs every family (nominal + variants) in the given modes in parallel worker processes (one libsumo
per process) and tabulates, per family and mode: peak deceleration, peak and RMS jerk, minimum TTC
and time headway, the ego's first lane change relative to the actor's ``cut_in_start``, collisions
and planner fallbacks.

    python -m coop_sim.evaluation.modes --modes reactive,automated --variants 20 --out docs/AUTOMATED_RESULTS.md
"""

from __future__ import annotations

import argparse
import math
import sys
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path
from typing import Any

from coop_sim.evaluation.tables import median_iqr, update_markdown_block

FAMILIES = ("s1_truck_overtake", "s2_sports_car", "s3_ramp_merge")


def run_one(job: tuple[str, str, int]) -> dict[str, Any]:
    from coop_sim.cosim.runs import run_mode
    from coop_sim.scenario import loader as scenario

    family, mode, seed = job
    result = run_mode(scenario.load(family, seed=seed), mode)
    return {"family": family, "mode": mode, "seed": seed, **result.summary}


def table(rows: list[dict[str, Any]], modes: list[str]) -> str:
    out = [
        "| family | mode | runs | peak decel (m/s^2) | peak jerk (m/s^3) | RMS jerk (m/s^3) | min TTC (s) | min THW (s) | "
        "lane change - cut_in_start (s) | lane change before cut-in | nominal run: peak decel, LC - cut-in | collisions | fallbacks |",
        "| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |",
    ]
    for fam in FAMILIES:
        for mode in modes:
            rs = [r for r in rows if r["family"] == fam and r["mode"] == mode]
            if not rs:
                continue
            lc = [r["lane_change_minus_cut_in_s"] for r in rs]
            before = sum(1 for v in lc if math.isfinite(v) and v < 0)
            nominal = next((r for r in rs if r["seed"] == 0), None)
            nom = f"{nominal['peak_decel_mps2']:.2f}, {nominal['lane_change_minus_cut_in_s']:.1f}" if nominal else "-"
            out.append(
                f"| {fam} | {mode} | {len(rs)} | {median_iqr([r['peak_decel_mps2'] for r in rs])} | {median_iqr([r['peak_jerk_mps3'] for r in rs])} | "
                f"{median_iqr([r['rms_jerk_mps3'] for r in rs])} | {median_iqr([r['min_ttc_s'] for r in rs])} | {median_iqr([r['min_thw_s'] for r in rs])} | "
                f"{median_iqr(lc)} | {before}/{len(rs)} | {nom} | {sum(r['collisions'] for r in rs)} | {sum(r.get('planner_fallbacks', 0) for r in rs)} |"
            )
    return "\n".join(out)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--modes", default="reactive,automated")
    ap.add_argument("--variants", type=int, default=20)
    ap.add_argument("--jobs", type=int, default=2)
    ap.add_argument("--out", type=Path, default=None)
    args = ap.parse_args(argv)
    modes = args.modes.split(",")
    jobs = [(f, m, s) for f in FAMILIES for m in modes for s in range(args.variants + 1)]
    rows = []
    t0 = time.perf_counter()
    with ProcessPoolExecutor(max_workers=args.jobs) as pool:
        for i, row in enumerate(pool.map(run_one, jobs), 1):
            rows.append(row)
            if i % 10 == 0 or i == len(jobs):
                print(f"  {i}/{len(jobs)} runs ({time.perf_counter() - t0:.0f} s)", file=sys.stderr, flush=True)
    text = table(rows, modes)
    print(text)
    if args.out is not None:
        update_markdown_block(args.out, "eval_modes", text)
    return 0


if __name__ == "__main__":
    sys.exit(main())
