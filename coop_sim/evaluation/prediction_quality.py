"""Prediction quality: lead time of the cut-in prediction over the paper's variant families, and
false alarms on background traffic.

For each run (reactive mode: the prediction is recorded in every mode) and each scripted cut-in:
``t_pred`` is the first time the actor's predicted probability of that lane change reaches the
display threshold (0.5); the *lead time* is ``t_cut - t_pred`` before the actor's ``cut_in_start``
and ``t_cross - t_pred`` before it crosses the lane line (its lane changes). NaN: never predicted.

A *false alarm* on background traffic: a vehicle's predicted lane change reaching the threshold
(a rising edge) without that vehicle starting a lane change in that direction within
``FALSE_ALARM_WINDOW_S``.

    python -m coop_sim.evaluation.prediction_quality [--variants 20] [--out docs/PREDICTION_QUALITY.md]
"""

from __future__ import annotations

import argparse
import math
import sys
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from coop_sim.cosim.runs import run_mode
from coop_sim.evaluation.tables import median_iqr, update_markdown_block
from coop_sim.scenario import loader as scenario

FALSE_ALARM_WINDOW_S = 5.0
ACTORS = {"s1_truck_overtake": "car", "s2_sports_car": "sports_car", "s3_ramp_merge": "van"}


@dataclass(frozen=True, slots=True)
class LeadTime:
    family: str
    seed: int
    t_cut_s: float
    t_cross_s: float
    t_pred_s: float

    @property
    def before_cut_in_s(self) -> float:
        return self.t_cut_s - self.t_pred_s

    @property
    def before_crossing_s(self) -> float:
        return self.t_cross_s - self.t_pred_s


def lead_time(family: str, seed: int, overrides: list[str], threshold: float) -> LeadTime:
    sc = scenario.load(family, seed=seed, overrides=overrides)
    result = run_mode(sc)
    ev, veh = result.recorder.events, result.recorder.vehicles
    actor = ACTORS[family]
    t_cut = next(t for t, k, v in zip(ev["t_s"], ev["kind"], ev["vehicle_id"], strict=True) if k == "cut_in_start" and v == actor)
    direction = next(m.direction for m in sc.manoeuvres if m.actor_id == actor)
    key = "p_change_left" if direction == 1 else "p_change_right"
    start_lane = sc.actor(actor).lane
    t_pred = t_cross = math.nan
    for t, vid, lane, p in zip(veh["t_s"], veh["vehicle_id"], veh["lane"], veh[key], strict=True):
        if vid != actor:
            continue
        if math.isnan(t_pred) and p is not None and p >= threshold:
            t_pred = t
        if math.isnan(t_cross) and lane != start_lane:
            t_cross = t
    return LeadTime(family, seed, t_cut, t_cross, t_pred)


def false_alarms(seed: int) -> tuple[int, int, float, float]:
    """(false alarms, predicted lane changes, tracked vehicle-minutes, driven minutes) of one bg_traffic run."""
    sc = scenario.load("bg_traffic", seed=seed)
    result = run_mode(sc)
    ev, veh = result.recorder.events, result.recorder.vehicles
    starts: dict[tuple[str, int], list[float]] = {}
    for t, k, v, d in zip(ev["t_s"], ev["kind"], ev["vehicle_id"], ev["detail"], strict=True):
        if k == "lane_change_start":
            starts.setdefault((v, 1 if d.startswith("left") else -1), []).append(t)
    above: dict[tuple[str, int], bool] = {}
    alarms = hits = 0
    tracked_steps = 0
    for t, vid, pl, pr in zip(veh["t_s"], veh["vehicle_id"], veh["p_change_left"], veh["p_change_right"], strict=True):
        if pl is None:
            continue
        tracked_steps += 1
        for direction, p in ((1, pl), (-1, pr)):
            key = (vid, direction)
            now = p >= sc.prediction.display_threshold
            if now and not above.get(key, False):
                # a rising edge: was it followed (or just preceded, for the lateral cue) by a lane change?
                if any(-FALSE_ALARM_WINDOW_S <= s - t <= FALSE_ALARM_WINDOW_S for s in starts.get(key, [])):
                    hits += 1
                else:
                    alarms += 1
            above[key] = now
    return alarms, hits, tracked_steps * sc.step_length_s / 60.0, result.summary["sim_time_s"] / 60.0


def _stats(values: list[float]) -> str:
    finite = sorted(v for v in values if math.isfinite(v))
    if not finite:
        return "never predicted"
    return f"{median_iqr(finite)} (min {finite[0]:.2f}, max {finite[-1]:.2f})"


def evaluate(variants: int, bg_seeds: int, progress: bool = True) -> dict[str, Any]:
    rows: dict[str, list[LeadTime]] = {}
    configs = [
        ("s1_truck_overtake", "s1_truck_overtake", []),
        ("s2_sports_car", "s2_sports_car", []),
        ("s3_ramp_merge", "s3_ramp_merge", []),
        ("s3_ramp_merge + merge-end motif", "s3_ramp_merge", ["prediction.merge_end_motif=true"]),
    ]
    t0 = time.perf_counter()
    for label, family, overrides in configs:
        rows[label] = []
        for seed in range(variants + 1):  # seed 0 is the nominal scenario
            rows[label].append(lead_time(family, seed, overrides, 0.5))
        if progress:
            print(f"  {label}: {variants + 1} runs ({time.perf_counter() - t0:.0f} s)", file=sys.stderr, flush=True)
    fa = [false_alarms(seed) for seed in range(bg_seeds)]
    if progress:
        print(f"  bg_traffic: {bg_seeds} runs ({time.perf_counter() - t0:.0f} s)", file=sys.stderr, flush=True)
    return {"lead": rows, "false_alarms": fa}


def report(results: dict[str, Any]) -> str:
    lines = [
        "| family | runs | predicted before `cut_in_start` | lead before `cut_in_start` (s): median [IQR] | predicted before crossing the line | lead before crossing (s): median [IQR] |",
        "| --- | --- | --- | --- | --- | --- |",
    ]
    for label, rows in results["lead"].items():
        before_cut = sum(1 for r in rows if r.before_cut_in_s > 0)
        before_cross = sum(1 for r in rows if r.before_crossing_s > 0)
        lines.append(
            f"| {label} | {len(rows)} | {before_cut}/{len(rows)} | {_stats([r.before_cut_in_s for r in rows])} | "
            f"{before_cross}/{len(rows)} | {_stats([r.before_crossing_s for r in rows])} |"
        )
    fa = results["false_alarms"]
    alarms, hits = sum(r[0] for r in fa), sum(r[1] for r in fa)
    minutes, driven = sum(r[2] for r in fa), sum(r[3] for r in fa)
    lines += [
        "",
        f"Background traffic (`bg_traffic`, {len(fa)} seeds, {driven:.0f} min driven, {minutes:.0f} tracked vehicle-minutes): "
        f"{alarms} false alarms, {alarms / driven:.2f} per minute driven ({alarms / minutes:.3f} per tracked vehicle-minute); "
        f"{hits} predicted lane changes that happened (within {FALSE_ALARM_WINDOW_S:g} s).",
    ]
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--variants", type=int, default=20, help="variants per family (plus the nominal run)")
    ap.add_argument("--bg-seeds", type=int, default=5)
    ap.add_argument("--out", type=Path, default=None, help="write the table into this Markdown file")
    args = ap.parse_args(argv)
    table = report(evaluate(args.variants, args.bg_seeds))
    print(table)
    if args.out is not None:
        update_markdown_block(args.out, "eval_prediction", table)
    return 0


if __name__ == "__main__":
    sys.exit(main())
