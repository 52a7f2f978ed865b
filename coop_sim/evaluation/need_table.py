"""Peak braking beside the cut-ins' kinematic need, per family and mode, read from a batch dataset.

The need (``cut_in_need_decel_mps2`` of the ``cut_in_start`` events, ``peak_need_decel_mps2`` of the
summary; ``results.metrics``) is the least constant deceleration that keeps the planner's safe gap
from the state at the cut-in's start; the braking is the ego's peak deceleration. It also reads
the lines of issue 23's "Done when" that depend on the planner, as measured, never as targets.

    python -m coop_sim.evaluation.docs need --dataset results/eval --out docs/AUTOMATED_RESULTS.md   (make eval-modes)
"""

from __future__ import annotations

import math
from typing import Any

from coop_sim.contracts.columns import Mode
from coop_sim.evaluation.dataset import Dataset
from coop_sim.evaluation.tables import median_iqr, quartiles

FAMILIES = ("s1_truck_overtake", "s2_sports_car", "s3_ramp_merge")
MODES = (Mode.AUTOMATED, Mode.COOPERATIVE)
BLOCK = "need_table"
#: A run "at the emergency step" peaks at SUMO's emergency deceleration of a car (9 m/s^2), to the
#: recorded acceleration's rounding.
EMERGENCY_MPS2 = 8.95
#: The display threshold: the system's own prediction "fires" at this probability.
FIRE_P = 0.5
#: The indicator's lead before the ego's lateral move (s).
INDICATOR_S = 3.0


def _fmt(x: float | None, digits: int = 2) -> str:
    return "-" if x is None or not math.isfinite(x) else f"{x:.{digits}f}"


def _num(x: float | None) -> float:
    """A value that may not exist (None or NaN) as 0 (a run without a cut-in needs nothing)."""
    return 0.0 if x is None or not math.isfinite(x) else x


def load(ds: Dataset) -> tuple[list[dict[str, Any]], dict[tuple[str, str, int], dict[str, Any]]]:
    """(the families' runs in :data:`MODES`, (scenario, mode, seed) -> what the run's events and
    vehicles say: its emergency ticks, when the system's own prediction of its cut-in vehicle's
    change first reached :data:`FIRE_P`)."""
    rows = [r for r in ds.select(modes=MODES) if r["scenario"] in FAMILIES]
    extra: dict[tuple[str, str, int], dict[str, Any]] = {}
    for r in rows:
        key = (r["scenario"], r["mode"], int(r["seed"]))
        ev = ds.table("events", r, ["kind", "vehicle_id", "t_s", "detail", "direction"])
        info: dict[str, Any] = {
            "emergency_ticks": sum(
                1
                for k, d in zip(ev["kind"], ev["detail"], strict=True)
                if k == "planner_fallback" and d and d.endswith("emergency braking")
            )
        }
        extra[key] = info
        cut = next(
            ((v, d, t) for k, v, t, d in zip(ev["kind"], ev["vehicle_id"], ev["t_s"], ev["direction"], strict=True) if k == "cut_in_start"),
            None,
        )
        if cut is None:
            continue
        veh = ds.table("vehicles", r, ["vehicle_id", "t_s", "p_change_left", "p_change_right"])
        column = veh["p_change_left"] if cut[1] == "left" else veh["p_change_right"]
        fires = [
            t
            for v, t, p in zip(veh["vehicle_id"], veh["t_s"], column, strict=True)
            if v == cut[0] and p is not None and p >= FIRE_P and t <= cut[2]
        ]
        if fires:
            info["fires_t_s"] = float(min(fires))
    return rows, extra


def family_table(rows: list[dict[str, Any]], extra: dict[tuple[str, str, int], dict[str, Any]]) -> str:
    out = [
        "| family | mode | runs | peak braking (m/s^2) | need (m/s^2) | peak - need (m/s^2) | runs at 9 m/s^2 (need >= 9) | "
        "runs with an emergency tick | runs with a planner fallback | lateral move before the cut-in | collisions |",
        "| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |",
    ]
    for fam in FAMILIES:
        for mode in MODES:
            rs = sorted((r for r in rows if r["scenario"] == fam and r["mode"] == mode), key=lambda r: r["seed"])
            if not rs:
                continue
            peak = [r["peak_decel_mps2"] for r in rs]
            need = [r["peak_need_decel_mps2"] for r in rs]
            diff = [p - n for p, n in zip(peak, need, strict=True) if n is not None and math.isfinite(n)]
            at9 = [r for r in rs if r["peak_decel_mps2"] >= EMERGENCY_MPS2]
            at9_needed = sum(1 for r in at9 if _num(r["peak_need_decel_mps2"]) >= 9.0)
            emergency = sum(1 for r in rs if extra.get((fam, mode, r["seed"]), {}).get("emergency_ticks", 0) > 0)
            lc = [r["lane_change_minus_cut_in_s"] for r in rs]
            before = sum(1 for v in lc if v is not None and math.isfinite(v) and v < 0)
            out.append(
                f"| {fam} | {mode} | {len(rs)} | {median_iqr(peak)} | {median_iqr(need)} | {median_iqr(diff)} | {len(at9)} ({at9_needed}) | "
                f"{emergency} | {sum(1 for r in rs if r['planner_fallbacks'])} | {before}/{len(rs)} | {sum(r['collisions'] for r in rs)} |"
            )
    return "\n".join(out)


def _median(values: list[float]) -> float:
    return quartiles(values)[1]


def done_when(rows: list[dict[str, Any]], extra: dict[tuple[str, str, int], dict[str, Any]]) -> str:
    """The issue's lines that depend on the planner, each with what the runs show."""

    def runs(fam: str, mode: str) -> dict[int, dict[str, Any]]:
        return {r["seed"]: r for r in rows if r["scenario"] == fam and r["mode"] == mode}

    lines = ["| line | measured |", "| --- | --- |"]
    s1 = runs("s1_truck_overtake", "automated")
    eligible = []
    for seed, r in s1.items():
        fires = extra.get(("s1_truck_overtake", "automated", seed), {}).get("fires_t_s")
        cut = r["first_cut_in_t_s"]
        if fires is not None and cut is not None and math.isfinite(cut) and cut - fires >= INDICATOR_S:
            eligible.append(seed)
    moved = [s for s in eligible if (v := s1[s]["lane_change_minus_cut_in_s"]) is not None and math.isfinite(v) and v < 0]
    late = sorted(set(eligible) - set(moved))
    lines.append(
        f"| s1 automated: lateral move before the cut-in where the cut-in leaves {INDICATOR_S:g} s of indicator after the prediction first "
        f"fires (P >= {FIRE_P:g}) | {len(moved)} of {len(eligible)} such variants (of {len(s1)})"
        + (f"; not in seeds {late}" if late else "")
        + " |"
    )
    above = sorted(s for s, r in s1.items() if r["peak_decel_mps2"] > 1.0)
    lines.append(
        f"| s1 automated: no braking above 1 m/s^2 | {len(above)} runs above (max {_fmt(max((r['peak_decel_mps2'] for r in s1.values()), default=None))} m/s^2)"
        + (f": seeds {above}" if above else "")
        + " |"
    )
    s2a, s2c = runs("s2_sports_car", "automated"), runs("s2_sports_car", "cooperative")
    at9 = sorted(s for s, r in s2a.items() if r["peak_decel_mps2"] >= EMERGENCY_MPS2)
    unneeded = [s for s in at9 if _num(s2a[s]["peak_need_decel_mps2"]) < 9.0]
    lines.append(f"| s2 automated: median >= 2 m/s^2 | median {_fmt(_median([r['peak_decel_mps2'] for r in s2a.values()]))} m/s^2 |")
    ticks = sorted(s for s in s2a if extra.get(("s2_sports_car", "automated", s), {}).get("emergency_ticks", 0) > 0)
    ticks_unneeded = [s for s in ticks if _num(s2a[s]["peak_need_decel_mps2"]) < 9.0]
    lines.append(
        f"| s2 automated: no run at the 9 m/s^2 step unless the need is that high | {len(at9)} runs at 9 m/s^2, {len(unneeded)} of them with a need "
        f"below 9"
        + (f" (seeds {unneeded})" if unneeded else "")
        + f"; emergency ticks in {len(ticks)} runs, {len(ticks_unneeded)} of them with a "
        "need below 9" + (f" (seeds {ticks_unneeded})" if ticks_unneeded else "") + " |"
    )
    lines.append(f"| s2 cooperative: median <= 0.5 m/s^2 | median {_fmt(_median([r['peak_decel_mps2'] for r in s2c.values()]))} m/s^2 |")
    s3a, s3c = runs("s3_ramp_merge", "automated"), runs("s3_ramp_merge", "cooperative")
    needy = sorted(s for s, r in s3a.items() if _num(r["peak_need_decel_mps2"]) >= 3.0)
    lines.append(
        f"| s3 automated: median >= 3 m/s^2 where the need is >= 3 | {len(needy)} of {len(s3a)} runs need >= 3; their median "
        f"{_fmt(_median([s3a[s]['peak_decel_mps2'] for s in needy]))} m/s^2 (all runs: {_fmt(_median([r['peak_decel_mps2'] for r in s3a.values()]))}) |"
    )
    paired = [s for s in needy if s in s3c]
    halves = [s for s in paired if s3c[s]["peak_decel_mps2"] <= 0.5 * s3a[s]["peak_decel_mps2"]]
    all_paired = [s for s in s3a if s in s3c]
    all_halves = [s for s in all_paired if s3c[s]["peak_decel_mps2"] <= 0.5 * s3a[s]["peak_decel_mps2"]]
    lines.append(
        f"| s3 cooperative: <= half of automated in each paired seed | {len(halves)} of {len(paired)} seeds with need >= 3; "
        f"{len(all_halves)} of {len(all_paired)} seeds in all |"
    )
    return "\n".join(lines)


def seed_table(rows: list[dict[str, Any]], family: str) -> str:
    """Per seed: the need and the peak braking in both modes."""
    by = {(r["mode"], r["seed"]): r for r in rows if r["scenario"] == family}
    seeds = sorted({s for _, s in by})
    out = [
        "| seed | need, automated (m/s^2) | peak braking, automated | need, cooperative | peak braking, cooperative |",
        "| --- | --- | --- | --- | --- |",
    ]
    for s in seeds:
        a, c = by.get(("automated", s)), by.get(("cooperative", s))
        cells = []
        for r in (a, c):
            cells += [_fmt(r["peak_need_decel_mps2"]), _fmt(r["peak_decel_mps2"])] if r else ["-", "-"]
        out.append(f"| {s} | " + " | ".join(cells) + " |")
    return "\n".join(out)


def markdown(ds: Dataset) -> str:
    """The need block: per family and mode, the issue's lines, and per seed for s2 and s3."""
    rows, extra = load(ds)
    return "\n\n".join(
        (
            family_table(rows, extra),
            "Issue 23's lines that depend on the planner, as measured:",
            done_when(rows, extra),
            "Per seed, s2:",
            seed_table(rows, "s2_sports_car"),
            "Per seed, s3:",
            seed_table(rows, "s3_ramp_merge"),
        )
    )
