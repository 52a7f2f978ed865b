"""What an injection costs where leaving the lane is not free: s2 and its costly-left-lane variants.

Reads the runs of ``sweeps/evaluations/false_injection_cost.toml`` (s2_sports_car, s2b_busy_left,
s2c_closing_left, s2d_slow_left; automated, once without an injection, the baseline, and once per
scripted press on the truck, the wrong vehicle, which never changes lanes, or on the sports car,
the right one, at 1, 3 and 5 s) and of ``false_injection_cost_styles.toml`` (the same families,
cooperative, with the ``wrong_vehicle`` and ``early`` virtual participants), and tabulates per
family and injection, each run paired with the baseline of the same scenario and seed:

- **ego lane changes the run without it did not make**: the injected run's lane changes (by
  direction) less those of its pair, as multisets: a change the pair also made, later or earlier,
  is not counted (:func:`unmatched_lane_changes`);
- **time lost**: how much longer the injected run took to cover the distance its pair covered in
  the run (:func:`time_lost_s`), and the mean speed lost (the pair's ``mean_speed_mps`` less its own);
- **braking imposed on others**: ``max_imposed_decel_mps2``, the strongest braking of a vehicle
  whose leader in SUMO's car following was the ego at that step; a run in which no vehicle
  followed the ego imposed none (0 here);
- **least gap to others**: the least bumper-to-bumper gap along the road between the ego's body
  and any other vehicle's while the two overlap laterally, ahead of the ego or behind it
  (:func:`least_gap_m`, the bodies of :mod:`coop_sim.results.footprints`);
- the ego's peak braking, the runs braking at least :data:`MORE_BRAKING_MPS2` more than their pair,
  the planner's emergency ticks, collisions; and when the first press came before the first
  cut-in started (``injection_lead_s``), since the cut-in's time is SUMO's decision, not the sweep's.

Medians as "median [Q1, Q3]" (numpy's linear quantiles, :mod:`coop_sim.evaluation.tables`);
"(n = k)" where fewer runs than the row's have the value. Every figure of the reading below the
table is rendered here from the same rows (:func:`reading`).

    coop-sim sweep sweeps/evaluations/false_injection_cost.toml --jobs 2 --out results/eval-falseinj
    coop-sim sweep sweeps/evaluations/false_injection_cost_styles.toml --jobs 2 --out results/eval-falseinj
    python -m coop_sim.evaluation.docs false_injections --dataset results/eval-falseinj --out docs/FALSE_INJECTIONS.md
"""

from __future__ import annotations

import math
import tomllib
from collections import Counter
from collections.abc import Iterable, Mapping, Sequence
from typing import Any

import numpy as np

from coop_sim.contracts.columns import Mode
from coop_sim.evaluation.claims_tables import GENTLE_MPS2, num, rule
from coop_sim.evaluation.dataset import Dataset
from coop_sim.evaluation.tables import median_iqr
from coop_sim.results.footprints import half_extent_d_m, half_extent_s_m, heading_rad, lateral_gap_m, overlap_laterally
from coop_sim.results.metrics import BRAKE_THRESHOLD_MPS2
from coop_sim.scenario.model import VTYPE_DIMENSIONS_M

BLOCK = "false_injection_cost"
SWEEP = "false_injection_cost"
STYLES_SWEEP = "false_injection_cost_styles"
FAMILIES = ("s2_sports_car", "s2b_busy_left", "s2c_closing_left", "s2d_slow_left")
#: The wrong vehicle (it never changes lanes) and the right one (it cuts in), in every family.
WRONG, RIGHT = "truck", "sports_car"
STYLE_COLUMN = "param_driver_style"
STYLES = ("wrong_vehicle", "early")
#: "Braking more than without": by at least the braking that counts as braking in the summary
#: (``first_brake_t_s``), 1 m/s^2.
MORE_BRAKING_MPS2 = BRAKE_THRESHOLD_MPS2
#: A run's final speed below this (m/s) gives no extrapolated time to cover the rest of a distance.
MIN_SPEED_MPS = 0.1

Row = dict[str, Any]


def unmatched_lane_changes(run: Sequence[str], pair: Sequence[str]) -> int:
    """The lane changes of ``run`` (their directions) that ``pair`` did not make, as multisets."""
    return sum((Counter(run) - Counter(pair)).values())


def time_lost_s(t_s: Sequence[float], s_m: Sequence[float], pair_t_s: Sequence[float], pair_s_m: Sequence[float]) -> float:
    """How much longer (s) the run (``t_s``, the ego's ``s_m``) took than its pair to cover the
    distance the pair covered over its run; past the run's end at its last speed (NaN if it had
    stopped). Negative: it got there first."""
    t, s = np.asarray(t_s, dtype=float), np.asarray(s_m, dtype=float)
    pt, ps = np.asarray(pair_t_s, dtype=float), np.asarray(pair_s_m, dtype=float)
    if t.size < 2 or pt.size < 2:
        return math.nan
    distance, covered = ps[-1] - ps[0], np.maximum.accumulate(s - s[0])
    if covered[-1] >= distance:
        reached = float(np.interp(distance, covered, t))
    else:
        speed = (s[-1] - s[-2]) / (t[-1] - t[-2])
        if speed < MIN_SPEED_MPS:
            return math.nan
        reached = float(t[-1] + (distance - covered[-1]) / speed)
    return (reached - t[0]) - float(pt[-1] - pt[0])


def _lateral_speed(t: np.ndarray, d: np.ndarray) -> np.ndarray:
    """Lateral speed from the previous recorded step (0 at the first), as the recording has it."""
    out = np.zeros_like(d)
    if d.size > 1:
        out[1:] = np.diff(d) / np.maximum(np.diff(t), 1e-9)
    return out


def least_gap_m(
    ego: Mapping[str, Sequence[Any]],
    vehicles: Mapping[str, Sequence[Any]],
    ego_length_m: float = VTYPE_DIMENSIONS_M["ego"][0],
    ego_width_m: float = VTYPE_DIMENSIONS_M["ego"][1],
) -> float:
    """The least bumper-to-bumper gap (m, along the road; 0 while the bodies overlap along it too)
    between the ego and any vehicle while their bodies overlap laterally, ahead or behind; NaN if
    no body ever did. Columns: ``step``, ``t_s``, ``s_m``, ``d_m``, ``speed_mps`` (both) and
    ``vehicle_id``, ``length_m``, ``width_m`` (``vehicles``)."""
    e_step = np.asarray(ego["step"], dtype=int)
    e_t, e_s, e_d, e_v = (np.asarray(ego[c], dtype=float) for c in ("t_s", "s_m", "d_m", "speed_mps"))
    e_head = heading_rad(e_v, _lateral_speed(e_t, e_d))
    at = {int(st): i for i, st in enumerate(e_step)}
    ids = np.asarray(vehicles["vehicle_id"], dtype=object)
    cols = {c: np.asarray(vehicles[c], dtype=float) for c in ("t_s", "s_m", "d_m", "speed_mps", "length_m", "width_m")}
    steps = np.asarray(vehicles["step"], dtype=int)
    best = math.inf
    for vid in dict.fromkeys(ids.tolist()):
        mine = np.nonzero(ids == vid)[0]
        mine = mine[np.argsort(steps[mine], kind="stable")]
        idx = np.array([at.get(int(st), -1) for st in steps[mine]])
        mine, idx = mine[idx >= 0], idx[idx >= 0]
        if not mine.size:
            continue
        t, s, d, v, length, width = (cols[c][mine] for c in ("t_s", "s_m", "d_m", "speed_mps", "length_m", "width_m"))
        head = heading_rad(v, _lateral_speed(t, d))
        lat = lateral_gap_m(e_d[idx], half_extent_d_m(ego_length_m, ego_width_m, e_head[idx]), d, half_extent_d_m(length, width, head))
        lon = np.abs(s - e_s[idx]) - (half_extent_s_m(ego_length_m, ego_width_m, e_head[idx]) + half_extent_s_m(length, width, head))
        inside = overlap_laterally(lat)
        if inside.any():
            best = min(best, float(np.maximum(lon[inside], 0.0).min()))
    return best if math.isfinite(best) else math.nan


def group_of(row: Row) -> tuple[str, ...]:
    """("base",) for the baseline, ("press", vehicle, at_s text) for a scripted injection, ("style", style)."""
    if row.get("sweep") == SWEEP and row.get("sweep_point") == -1:
        return ("base",)
    if row.get("sweep") == STYLES_SWEEP:
        return ("style", str(row.get(STYLE_COLUMN)))
    (injection,) = tomllib.loads(f"v = {row['param_injections']}")["v"]
    return ("press", str(injection["vehicle"]), f"{float(injection['at_s']):g}")


def measures(ds: Dataset, row: Row) -> Row:
    """One run's row: its summary and what its tables say (lane changes, gaps, the ego's track)."""
    ego = ds.table("ego", row, ["step", "t_s", "s_m", "d_m", "speed_mps"])
    vehicles = ds.table("vehicles", row, ["step", "t_s", "vehicle_id", "s_m", "d_m", "speed_mps", "length_m", "width_m"])
    ev = ds.table("events", row, ["t_s", "kind", "vehicle_id", "direction", "detail"])
    events = list(zip(ev["t_s"], ev["kind"], ev["vehicle_id"], ev["direction"], ev["detail"], strict=True))
    pressed = [(t, v) for t, k, v, _, _ in events if k == "injection"]
    return {
        "family": row["sweep_scenario"],
        "seed": int(row["seed"]),
        "group": group_of(row),
        "t_s": list(ego["t_s"]),
        "s_m": list(ego["s_m"]),
        "lane_changes": [str(d) for _, k, v, d, _ in events if k == "lane_change_start" and v == "ego"],
        "least_gap_m": least_gap_m(ego, vehicles),
        "emergency": sum(1 for _, k, _, _, d in events if k == "planner_fallback" and d and d.endswith("emergency braking")),
        "pressed": pressed[0][1] if pressed else None,
        "press_t_s": float(pressed[0][0]) if pressed else math.nan,
        "peak": num(row["peak_decel_mps2"]),
        "imposed": num(row["max_imposed_decel_mps2"]) if math.isfinite(num(row["max_imposed_decel_mps2"])) else 0.0,
        "mean_speed": num(row["mean_speed_mps"]),
        "lead": num(row["injection_lead_s"]),
        "collisions": int(row["collisions"] or 0),
    }


def rows_of(ds: Dataset) -> list[Row]:
    """Every run of the two sweeps (the baseline's automated, the presses' automated, the styles' cooperative)."""
    runs = [r for r in ds.select(sweep=SWEEP, modes=[Mode.AUTOMATED])]
    runs += [r for r in ds.select(sweep=STYLES_SWEEP, modes=[Mode.COOPERATIVE])]
    return [measures(ds, r) for r in runs if r["sweep_scenario"] in FAMILIES]


def _groups(rows: Iterable[Row]) -> list[tuple[str, ...]]:
    """The injections in table order: the wrong vehicle's presses, the right one's, then the styles."""
    present = {r["group"] for r in rows} - {("base",)}
    presses = sorted((g for g in present if g[0] == "press"), key=lambda g: (g[1] != WRONG, g[1] != RIGHT, g[1], float(g[2])))
    styles = [("style", s) for s in STYLES if ("style", s) in present]
    styles += sorted(g for g in present if g[0] == "style" and g not in styles)
    return [*presses, *styles]


def label(group: tuple[str, ...]) -> str:
    if group[0] == "press":
        which = " (wrong)" if group[1] == WRONG else " (right)" if group[1] == RIGHT else ""
        return f"{group[1]}{which} at {group[2]} s"
    return f"style {group[1]}"


def pairs_of(rows: Sequence[Row], family: str, group: tuple[str, ...]) -> list[tuple[Row, Row]]:
    """(run, its baseline) of the family's runs of ``group``, by seed."""
    base = {r["seed"]: r for r in rows if r["family"] == family and r["group"] == ("base",)}
    runs = sorted((r for r in rows if r["family"] == family and r["group"] == group), key=lambda r: r["seed"])
    return [(r, base[r["seed"]]) for r in runs if r["seed"] in base]


def _with_extreme(values: Sequence[float], extreme: str) -> str:
    v = [x for x in values if math.isfinite(x)]
    if not v:
        return "-"
    n = f" (n = {len(v)})" if len(v) < len(values) else ""
    return f"{median_iqr(v)}{n}; {extreme} {(max(v) if extreme == 'max' else min(v)):.2f}"


def _pressed_on(rs: Sequence[Row]) -> str:
    counts = Counter(r["pressed"] or "none" for r in rs)
    return ", ".join(f"{v} {n}" for v, n in sorted(counts.items(), key=lambda kv: (-kv[1], kv[0])))


def _med(values: Sequence[float]) -> str:
    v = [x for x in values if math.isfinite(x)]
    n = f" (n = {len(v)})" if v and len(v) < len(values) else ""
    return median_iqr(v) + n


HEADER = (
    "| family | injection | pressed on | runs | press before the cut-in (s) | ego lane changes the run without it did not make (runs) | "
    "time lost (s) | mean speed lost (m/s) | braking imposed on others (m/s^2); max | without | "
    "least gap to others (m); least | without | ego's peak braking (m/s^2) | without | "
    f"runs braking >= {MORE_BRAKING_MPS2:g} m/s^2 more than without | runs with an emergency tick (without) | collisions |"
)


def line(family: str, group: tuple[str, ...], pairs: Sequence[tuple[Row, Row]]) -> str:
    rs, bs = [r for r, _ in pairs], [b for _, b in pairs]
    extra = [unmatched_lane_changes(r["lane_changes"], b["lane_changes"]) for r, b in pairs]
    more = sum(1 for r, b in pairs if r["peak"] - b["peak"] >= MORE_BRAKING_MPS2)
    return (
        f"| {family} | {label(group)} | {_pressed_on(rs)} | {len(pairs)} | {_med([r['lead'] for r in rs])} | "
        f"{sum(extra)} ({sum(1 for x in extra if x)}/{len(pairs)}) | "
        f"{_med([time_lost_s(r['t_s'], r['s_m'], b['t_s'], b['s_m']) for r, b in pairs])} | "
        f"{_med([b['mean_speed'] - r['mean_speed'] for r, b in pairs])} | "
        f"{_with_extreme([r['imposed'] for r in rs], 'max')} | {_with_extreme([b['imposed'] for b in bs], 'max')} | "
        f"{_with_extreme([r['least_gap_m'] for r in rs], 'least')} | {_with_extreme([b['least_gap_m'] for b in bs], 'least')} | "
        f"{_med([r['peak'] for r in rs])} | {_med([b['peak'] for b in bs])} | {more}/{len(pairs)} | "
        f"{sum(1 for r in rs if r['emergency'])} ({sum(1 for b in bs if b['emergency'])}) | {sum(r['collisions'] for r in rs)} |"
    )


def table(rows: Sequence[Row]) -> str:
    out = [HEADER, rule(HEADER)]
    for family in FAMILIES:
        for group in _groups(rows):
            pairs = pairs_of(rows, family, group)
            if pairs:
                out.append(line(family, group, pairs))
    return "\n".join(out)


def _median(values: Iterable[float]) -> float:
    v = [x for x in values if math.isfinite(x)]
    return float(np.median(v)) if v else math.nan


def reading(rows: Sequence[Row]) -> str:
    """The sentences that quote the table's figures, per family: the wrong vehicle's scripted presses
    pooled over their times, the right one's beside them, and the two styles' median peak braking."""
    out = []
    groups = _groups(rows)
    for family in FAMILIES:
        wrong = [p for g in groups if g[0] == "press" and g[1] == WRONG for p in pairs_of(rows, family, g)]
        right = [p for g in groups if g[0] == "press" and g[1] == RIGHT for p in pairs_of(rows, family, g)]
        if not wrong:
            continue
        extra = [unmatched_lane_changes(r["lane_changes"], b["lane_changes"]) for r, b in wrong]
        lost = [time_lost_s(r["t_s"], r["s_m"], b["t_s"], b["s_m"]) for r, b in wrong]
        imposed = sum(1 for r, b in wrong if r["imposed"] >= MORE_BRAKING_MPS2)
        imposed_base = sum(1 for _, b in wrong if b["imposed"] >= MORE_BRAKING_MPS2)
        closer = sum(
            1 for r, b in wrong if r["least_gap_m"] < b["least_gap_m"] or (math.isnan(b["least_gap_m"]) and math.isfinite(r["least_gap_m"]))
        )
        text = (
            f"- **{family}**, the {WRONG} pressed ({len(wrong)} pair{'' if len(wrong) == 1 else 's'} over the press times): a lane change the run without it did "
            f"not make in {sum(1 for x in extra if x)}; time lost median {_median(lost):.2f} s (largest {max((x for x in lost if math.isfinite(x)), default=math.nan):.2f} s); "
            f"braking imposed on others of {MORE_BRAKING_MPS2:g} m/s^2 or more in {imposed} (without: {imposed_base}); a smaller least gap "
            f"to others than without in {closer}; the ego's peak braking median {_median(r['peak'] for r, _ in wrong):.2f} m/s^2 "
            f"against {_median(b['peak'] for _, b in wrong):.2f} without"
        )
        if right:
            gentle = [
                f"{r['seed']} at {r['group'][2]} s"
                for r, b in right
                if r["peak"] - b["peak"] >= MORE_BRAKING_MPS2 and b["peak"] <= GENTLE_MPS2
            ]
            text += (
                f"; the {RIGHT} pressed at the same times: peak braking median {_median(r['peak'] for r, _ in right):.2f} m/s^2, "
                f"{sum(1 for r, b in right if r['peak'] - b['peak'] >= MORE_BRAKING_MPS2)} of {len(right)} braking "
                f"{MORE_BRAKING_MPS2:g} m/s^2 or more above the run without, {len(gentle)} of them where that run braked at most "
                f"{GENTLE_MPS2:g} m/s^2" + (f" (seed {', '.join(gentle)})" if gentle else "")
            )
        styles = {s: pairs_of(rows, family, ("style", s)) for s in STYLES}
        if all(styles.values()):
            w, e = (_median(r["peak"] for r, _ in styles[s]) for s in ("wrong_vehicle", "early"))
            text += f"; style wrong_vehicle peak braking median {w:.2f} m/s^2, early {e:.2f}: " + (
                "the right press brakes less" if e < w else "the right press does not brake less"
            )
        out.append(text + ".")
    return "\n".join(out)


def markdown(ds: Dataset) -> str:
    rows = rows_of(ds)
    if not any(r["group"] == ("base",) for r in rows):
        return f"No runs of the sweep {SWEEP} in the dataset (`make eval-false-injections` makes them)."
    return table(rows) + "\n\n" + reading(rows)
