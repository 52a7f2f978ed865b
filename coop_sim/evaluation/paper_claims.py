"""The paper's scenarios, measured: what each family of variants shows against the paper's claims.

The paper gives no numeric table; it tells what happens in each scenario. This evaluation runs each
family (the nominal scenario and its variants) in the modes that matter and measures the outcomes
the claims are about: lane changes before the cut-in, peak braking, braking before the actor
moves, paired differences per seed, collisions. Each row quotes the paper's qualitative claim.

    python -m coop_sim.evaluation.paper_claims --variants 20 --out docs/PAPER_CLAIMS.md   (make eval-claims)
"""

from __future__ import annotations

import argparse
import math
import sys
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path
from typing import Any

import numpy as np

from coop_sim.evaluation.tables import update_markdown_block

#: (family, modes, the paper's claim)
CLAIMS = (
    ("s1_truck_overtake", ("automated",), "the system predicts the cut-in itself and moves left (or adapts) before it"),
    (
        "s2_sports_car",
        ("automated", "cooperative"),
        "with the driver's injection the ego is already moving left when the sports car starts, and need not brake",
    ),
    (
        "s3_ramp_merge",
        ("automated", "cooperative"),
        "without the human the ego brakes hard when the van cuts in; with the human it slows down smoothly in advance",
    ),
)


#: False injections: the driver says a vehicle that never changes lanes will (family, vehicle).
FALSE_INJECTIONS = (("s1_truck_overtake", "truck"), ("s2_sports_car", "truck"), ("s3_ramp_merge", "blocker"))
FALSE_INJECTION_AT_S = (1.0, 3.0)


def run_one(job: tuple[str, str, int] | tuple[str, str, int, str, float]) -> dict[str, Any]:
    from coop_sim.cosim.runs import run_mode
    from coop_sim.scenario import loader

    family, mode, seed = job[:3]
    overrides = [f'injections=[{{vehicle = "{job[3]}", at_s = {job[4]}}}]'] if len(job) > 3 else []
    sc = loader.load(family, seed=seed, overrides=overrides)
    result = run_mode(sc, mode)
    ego, ev = result.recorder.ego, result.recorder.events
    t, a = np.asarray(ego["t_s"]), np.asarray(ego["accel_mps2"])
    cut = [tt for tt, k in zip(ev["t_s"], ev["kind"], strict=True) if k == "cut_in_start"]
    t_cut = cut[0] if cut else math.inf
    indicator = [tt for tt, k, v in zip(ev["t_s"], ev["kind"], ev["vehicle_id"], strict=True) if k == "indicator_on" and v == "ego"]
    before = a[t < t_cut - 1e-9]
    i_peak = int(np.argmin(a)) if a.size else 0
    return {
        "family": family, "mode": mode, "seed": seed, "false_injection": job[3:] or None, **result.summary,
        "braking_before_cut_in_mps2": float(max(0.0, -before.min())) if before.size else 0.0,
        "peak_t_minus_cut_in_s": float(t[i_peak] - t_cut) if cut else math.nan,
        "indicator_before_cut_in": bool(indicator and indicator[0] < t_cut),
    }  # fmt: skip


def _med(values: list[float]) -> str:
    v = np.asarray([x for x in values if math.isfinite(x)])
    if not v.size:
        return "-"
    q1, q2, q3 = np.quantile(v, [0.25, 0.5, 0.75])  # numpy's linear quantiles
    return f"{q2:.2f} [{q1:.2f}, {q3:.2f}]"


def table(rows: list[dict[str, Any]]) -> str:
    out = [
        "| family | claim (the paper) | mode | runs | peak braking (m/s^2), median [IQR] | max peak braking | braking before the cut-in starts, max (m/s^2) | "
        "runs braking <= 0.3 m/s^2 before the cut-in | lane change decided (indicator on) before the cut-in | "
        "lane change before the cut-in | peak braking - cut-in start (s), median | collisions |",
        "| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |",
    ]
    plain = [r for r in rows if not r.get("false_injection")]
    false = [r for r in rows if r.get("false_injection")]
    rows = plain
    for family, modes, claim in CLAIMS:
        for mode in modes:
            rs = sorted((r for r in rows if r["family"] == family and r["mode"] == mode), key=lambda r: r["seed"])
            if not rs:
                continue
            lc = sum(1 for r in rs if math.isfinite(r["lane_change_minus_cut_in_s"]) and r["lane_change_minus_cut_in_s"] < 0)
            decided = sum(1 for r in rs if r["indicator_before_cut_in"])
            gentle = sum(1 for r in rs if r["braking_before_cut_in_mps2"] <= 0.3)
            out.append(
                f"| {family} | {claim} | {mode} | {len(rs)} | {_med([r['peak_decel_mps2'] for r in rs])} | "
                f"{max(r['peak_decel_mps2'] for r in rs):.2f} | {max(r['braking_before_cut_in_mps2'] for r in rs):.2f} | "
                f"{gentle}/{len(rs)} | {decided}/{len(rs)} | {lc}/{len(rs)} | "
                f"{_med([r['peak_t_minus_cut_in_s'] for r in rs]).split(' ')[0]} | {sum(r['collisions'] for r in rs)} |"
            )
    pairs = []
    for family, modes, _ in CLAIMS:
        if "cooperative" not in modes:
            continue
        auto = {r["seed"]: r["peak_decel_mps2"] for r in rows if r["family"] == family and r["mode"] == "automated"}
        coop = {r["seed"]: r["peak_decel_mps2"] for r in rows if r["family"] == family and r["mode"] == "cooperative"}
        seeds = sorted(set(auto) & set(coop))
        if not seeds:
            continue
        diff = [coop[s] - auto[s] for s in seeds]
        half = sum(1 for s in seeds if coop[s] <= 0.5 * auto[s])
        pairs.append(f"| {family} | {len(seeds)} | {_med(diff)} | {half}/{len(seeds)} |")
    if pairs:
        out += ["", "Paired per seed (cooperative minus automated peak braking):", "",
                "| family | pairs | difference (m/s^2), median [IQR] | cooperative <= half of automated |", "| --- | --- | --- | --- |", *pairs]  # fmt: skip
    if false:
        out += ["", "False injections (automated, a scripted injection on a vehicle that never changes lanes), paired with the run without it:", "",
                "| family | vehicle | at (s) | runs | peak braking (m/s^2), median [IQR] | without | extra peak braking, max (m/s^2) | mean speed lost, median (m/s) | collisions |",
                "| --- | --- | --- | --- | --- | --- | --- | --- | --- |"]  # fmt: skip
        base = {(r["family"], r["seed"]): r for r in rows if r["mode"] == "automated"}
        for family, vehicle in FALSE_INJECTIONS:
            for at in FALSE_INJECTION_AT_S:
                rs = [r for r in false if r["family"] == family and tuple(r["false_injection"]) == (vehicle, at)]
                matched = [(r, base[(family, r["seed"])]) for r in rs if (family, r["seed"]) in base]
                if not matched:
                    continue
                extra = [r["peak_decel_mps2"] - b["peak_decel_mps2"] for r, b in matched]
                lost = [b["mean_speed_mps"] - r["mean_speed_mps"] for r, b in matched]
                out.append(
                    f"| {family} | {vehicle} | {at:g} | {len(matched)} | {_med([r['peak_decel_mps2'] for r, _ in matched])} | "
                    f"{_med([b['peak_decel_mps2'] for _, b in matched])} | {max(extra):.2f} | {_med(lost).split(' ')[0]} | {sum(r['collisions'] for r, _ in matched)} |"
                )
    return "\n".join(out)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--variants", type=int, default=20)
    ap.add_argument("--jobs", type=int, default=2)
    ap.add_argument("--families", default=",".join(f for f, _, _ in CLAIMS))
    ap.add_argument("--out", type=Path, default=None)
    args = ap.parse_args(argv)
    wanted = set(args.families.split(","))
    jobs: list[Any] = [(f, m, s) for f, modes, _ in CLAIMS if f in wanted for m in modes for s in range(args.variants + 1)]
    jobs += [
        (f, "automated", s, v, at)
        for f, v in FALSE_INJECTIONS
        if f in wanted
        for at in FALSE_INJECTION_AT_S
        for s in range(args.variants + 1)
    ]
    rows = []
    t0 = time.perf_counter()
    with ProcessPoolExecutor(max_workers=args.jobs) as pool:
        for i, row in enumerate(pool.map(run_one, jobs), 1):
            rows.append(row)
            if i % 10 == 0 or i == len(jobs):
                print(f"  {i}/{len(jobs)} runs ({time.perf_counter() - t0:.0f} s)", file=sys.stderr, flush=True)
    text = table(rows)
    print(text)
    if args.out is not None:
        update_markdown_block(args.out, "paper_claims", text)
    return 0


if __name__ == "__main__":
    sys.exit(main())
