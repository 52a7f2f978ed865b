"""The two planners side by side: the paper's claims, the lateral profile, braking against the need.

Reads the sweep ``sweeps/evaluations/planners.toml`` (``make eval-planners``: s1-s3, the nominal
scenario and 20 variants each, automated and cooperative, once per planner) from a batch dataset
and tabulates, per family and planner:

* the paper's claims (:func:`coop_sim.evaluation.claims_tables.claims_table`: braking, the lane
  change before the cut-in, the selection) and cooperative against automated seed by seed;
* the ego's lane changes as an outcome: the indicator's lead (lane-change start less the indicator
  going on), the lateral move's duration (start to end), its peak lateral acceleration and jerk
  (finite differences of the recorded lateral position at the 0.1 s step);
* the emergency ticks with the kinematic need their event gives beside the physical limit, and the
  peak braking over the run's largest need.

    python -m coop_sim.evaluation.docs planners --dataset results/eval --out docs/PLANNERS.md   (make eval-planners)
"""

from __future__ import annotations

import math
import re
from typing import Any

import numpy as np

from coop_sim.contracts.columns import Mode
from coop_sim.evaluation.claims_runs import measures as claims_measures
from coop_sim.evaluation.claims_tables import claims_table, num, paired_table
from coop_sim.evaluation.dataset import Dataset
from coop_sim.evaluation.tables import median_iqr

BLOCK = "planners"
SWEEP = "planners"
GAP_SWEEP = "planners_gap"
#: How far (m) the ego's centre is off its lane's centre when the lateral move counts as visible.
VISIBLE_M = 0.05
FAMILIES = ("s1_truck_overtake", "s2_sports_car", "s3_ramp_merge")
PLANNERS = ("longitudinal", "joint")
MODES = (Mode.AUTOMATED, Mode.COOPERATIVE)
#: The vehicle's physical braking limit (m/s^2): the least-risk plan's (``LeastRiskLimits.decel_mps2``).
PHYSICAL_LIMIT_MPS2 = 9.0
#: The ratio of peak braking to the run's largest kinematic need that issue 30 holds s3 to.
PEAK_OVER_NEED = 1.5
_NEED = re.compile(r"need (\d+(?:\.\d+)?) m/s\^2")


def lane_changes(ds: Dataset, row: dict[str, Any]) -> list[dict[str, float]]:
    """The ego's completed lane changes: indicator lead (s), duration (s), peak |lateral
    acceleration| (m/s^2) and |lateral jerk| (m/s^3) over the move."""
    ev = ds.table("events", row, ["t_s", "kind", "vehicle_id"])
    mine = [(t, k) for t, k, v in zip(ev["t_s"], ev["kind"], ev["vehicle_id"], strict=True) if v == "ego"]
    ego = ds.table("ego", row, ["t_s", "d_m"])
    t, d = np.asarray(ego["t_s"], dtype=float), np.asarray(ego["d_m"], dtype=float)
    dt = float(np.median(np.diff(t))) if len(t) > 1 else math.nan
    out = []
    indicator, start = math.nan, None
    for tk, kind in mine:
        if kind == "indicator_on":
            indicator = tk
        elif kind == "lane_change_start":
            start = tk
        elif kind == "lane_change_abort":
            start = None
        elif kind == "lane_change_end" and start is not None:
            inside = (t >= start - 1e-9) & (t <= tk + 1e-9)
            seg = d[inside]
            acc = np.diff(seg, 2) / dt**2 if len(seg) > 2 else np.zeros(0)
            jerk = np.diff(seg, 3) / dt**3 if len(seg) > 3 else np.zeros(0)
            out.append({
                "lead_s": start - indicator, "duration_s": tk - start,
                "accel_mps2": float(np.abs(acc).max(initial=0.0)), "jerk_mps3": float(np.abs(jerk).max(initial=0.0)),
            })  # fmt: skip
            start = None
    return out


def emergency_needs(ds: Dataset, row: dict[str, Any]) -> list[float]:
    """The kinematic need (m/s^2) each emergency tick's event gives (nan where it gives none)."""
    ev = ds.table("events", row, ["kind", "detail"])
    out = []
    for kind, detail in zip(ev["kind"], ev["detail"], strict=True):
        if kind == "planner_fallback" and detail and detail.endswith("emergency braking"):
            m = _NEED.search(detail)
            out.append(float(m.group(1)) if m else math.nan)
    return out


def rows_of(ds: Dataset) -> list[dict[str, Any]]:
    rows = []
    for row in ds.select(sweep=SWEEP):
        if row.get("sweep_scenario") not in FAMILIES or row["mode"] not in MODES or row.get("planner") not in PLANNERS:
            continue
        rows.append({
            **row, **claims_measures(ds, row),
            "family": row["sweep_scenario"], "seed": int(row["seed"]), "planner": row["planner"],
            "group": f"{row['mode']}, {row['planner']}",
            "lane_changes": lane_changes(ds, row), "emergency_needs": emergency_needs(ds, row),
        })  # fmt: skip
    return rows


def lateral_table(rows: list[dict[str, Any]]) -> str:
    out = [
        "| family | planner | lane changes (runs) | indicator lead (s) | lateral move (s) | peak lateral acceleration (m/s^2) | "
        "peak lateral jerk (m/s^3) |",
        "| --- | --- | --- | --- | --- | --- | --- |",
    ]
    for family in FAMILIES:
        for planner in PLANNERS:
            rs = [r for r in rows if r["family"] == family and r["planner"] == planner]
            lcs = [lc for r in rs for lc in r["lane_changes"]]
            if not rs:
                continue
            cells = [median_iqr([lc[k] for lc in lcs]) for k in ("lead_s", "duration_s", "accel_mps2", "jerk_mps3")]
            out.append(
                f"| {family} | {planner} | {len(lcs)} ({sum(1 for r in rs if r['lane_changes'])} of {len(rs)}) | "
                + " | ".join(cells)
                + " |"
            )
    return "\n".join(out)


def braking_table(rows: list[dict[str, Any]]) -> str:
    out = [
        "| family | mode | planner | runs | runs with an emergency tick | emergency ticks with a need below 9 m/s^2 (seeds) | "
        "peak / largest need, median [IQR] | runs with peak within 1.5x the need (of those with a need) | collisions |",
        "| --- | --- | --- | --- | --- | --- | --- | --- | --- |",
    ]
    for family in FAMILIES:
        for mode in MODES:
            for planner in PLANNERS:
                rs = [r for r in rows if r["family"] == family and r["mode"] == mode and r["planner"] == planner]
                if not rs:
                    continue
                below = sorted({r["seed"] for r in rs for n in r["emergency_needs"] if n < PHYSICAL_LIMIT_MPS2})
                n_below = sum(1 for r in rs for n in r["emergency_needs"] if n < PHYSICAL_LIMIT_MPS2)
                needy = [r for r in rs if num(r.get("peak_need_decel_mps2")) > 0.0]
                ratios = [num(r["peak_decel_mps2"]) / num(r["peak_need_decel_mps2"]) for r in needy]
                within = sum(1 for x in ratios if x <= PEAK_OVER_NEED)
                out.append(
                    f"| {family} | {mode} | {planner} | {len(rs)} | {sum(1 for r in rs if r['emergency_needs'])} | "
                    f"{n_below}{f' ({below})' if below else ''} | {median_iqr(ratios)} | {within}/{len(needy)} | "
                    f"{sum(int(r['collisions']) for r in rs)} |"
                )
    return "\n".join(out)


def over_need(rows: list[dict[str, Any]], family: str = "s3_ramp_merge") -> str:
    """The automated runs of ``family`` whose peak braking is above 1.5x their need, per planner."""
    lines = []
    for planner in PLANNERS:
        rs = [r for r in rows if r["family"] == family and r["mode"] == Mode.AUTOMATED and r["planner"] == planner]
        bad = [
            (r["seed"], num(r["peak_decel_mps2"]), num(r["peak_need_decel_mps2"]))
            for r in sorted(rs, key=lambda r: r["seed"])
            if num(r.get("peak_need_decel_mps2")) > 0.0 and num(r["peak_decel_mps2"]) > PEAK_OVER_NEED * num(r["peak_need_decel_mps2"])
        ]
        none = sum(1 for r in rs if not num(r.get("peak_need_decel_mps2")) > 0.0)
        listed = ", ".join(f"seed {s}: {p:.2f} against {n:.2f}" for s, p, n in bad) or "none"
        lines.append(
            f"- {family} automated, {planner}: above 1.5x the need in {len(bad)} of {len(rs) - none} runs with a need ({listed}); {none} runs without one."
        )
    return "\n".join(lines)


def _first(t: np.ndarray, cond: np.ndarray) -> str:
    """The first time ``cond`` holds, as text ("-": never)."""
    idx = np.flatnonzero(cond)
    return f"{t[idx[0]]:.1f}" if len(idx) else "-"


def gap_scene(ds: Dataset) -> str:
    """The gap scene (``sweeps/evaluations/planners_gap.toml``): when the ego's indicator goes on,
    when its move shows (5 cm), when it crosses the line and ends, with and without the passing car."""
    rows = sorted(ds.select(sweep=GAP_SWEEP), key=lambda r: (str(r.get("planner")), -float(r.get("param_actors_passing_rel_s_m") or 0.0)))
    if not rows:
        return "No runs of the gap scene in the dataset (`make eval-planners` makes them)."
    out = [
        "| planner | passing car starts at (m from the ego) | indicator on (s) | centre 5 cm off (s) | "
        "centre on the line (s) | lane change ends (s) | peak braking (m/s^2) |",
        "| --- | --- | --- | --- | --- | --- | --- |",
    ]
    for row in rows:
        ev = ds.table("events", row, ["t_s", "kind", "vehicle_id"])
        mine = [(t, k) for t, k, v in zip(ev["t_s"], ev["kind"], ev["vehicle_id"], strict=True) if v == "ego"]
        on = next((t for t, k in mine if k == "indicator_on"), math.nan)
        end = next((t for t, k in mine if k == "lane_change_end"), math.nan)
        ego = ds.table("ego", row, ["t_s", "d_m"])
        t, d = np.asarray(ego["t_s"], dtype=float), np.asarray(ego["d_m"], dtype=float)
        off = np.abs(d - d[0])
        corridor = ds.metadata("ego", row).get("coop_sim.corridor")
        half = 0.5 * float(corridor["lane_width_m"]) if isinstance(corridor, dict) else 1.75
        passing = num(row.get("param_actors_passing_rel_s_m"))
        out.append(
            f"| {row['planner']} | {passing:g} | {on:.1f} | {_first(t, off >= VISIBLE_M)} | {_first(t, off >= half)} | {end:.1f} | "
            f"{num(row['peak_decel_mps2']):.2f} |"
        )
    return "\n".join(out)


def markdown(ds: Dataset) -> str:
    rows = rows_of(ds)
    if not rows:
        return "No runs of the planners sweep in the dataset (`make eval-planners` makes them)."
    groups = [f"{m}, {p}" for m in MODES for p in PLANNERS]
    parts = ["**The paper's claims, per family, mode and planner**", "", claims_table(rows, FAMILIES, groups), ""]
    parts += ["**Cooperative against automated, seed by seed, per planner**", ""]
    for planner in PLANNERS:
        coop = [{**r, "group": f"cooperative, {planner}"} for r in rows if r["planner"] == planner and r["mode"] == Mode.COOPERATIVE]
        base = [r for r in rows if r["planner"] == planner and r["mode"] == Mode.AUTOMATED]
        parts += [paired_table(coop, base, FAMILIES, [f"cooperative, {planner}"]), ""]
    parts += ["**The lateral profile: the ego's lane changes, automated and cooperative runs**", "", lateral_table(rows), ""]
    parts += ["**Braking against the need**", "", braking_table(rows), "", over_need(rows), ""]
    parts += ["**The gap scene: a passing car in the target lane moves the lane change**", "", gap_scene(ds)]
    return "\n".join(parts)
