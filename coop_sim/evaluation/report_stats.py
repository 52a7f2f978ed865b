"""What the HTML report shows, computed from a batch dataset: groups, quartiles, paired differences,
the ego's series aligned at the cut-in, the sweeps' curves, the paper's table.

Statistics (:mod:`coop_sim.evaluation.tables`): numpy's linear quantiles, n shown,
percentile-bootstrap intervals of paired differences; the numbers are those the recipes of
``docs/ANALYSIS.md`` print. The figures (:mod:`coop_sim.evaluation.figures`) draw these values,
the template (``evaluation/templates/report.html``) lays them out.
"""

from __future__ import annotations

import math
from collections import defaultdict
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from coop_sim.contracts.columns import COMBINED_SUMMARY, MODES, Mode
from coop_sim.evaluation.tables import PairedDifference, bootstrap_mean, median_iqr, quartiles
from coop_sim.results import parquet_io
from coop_sim.results.run_files import BatchLayout, RunKey

#: Event marks on the aligned series: kind (and vehicle) -> label, matplotlib marker.
MARKS = {
    "button": ("driver's press", "v"),
    "injection": ("injection", "D"),
    "lane_change_start": ("ego lane-change start", "s"),
}
#: Paired differences shown: (minuend, subtrahend) modes.
PAIRS = (("cooperative", "automated"), ("automated", "reactive"))


def load_runs(dataset: Path) -> dict[str, list[Any]]:
    return parquet_io.read_columns(dataset / COMBINED_SUMMARY)


def ok_rows(runs: dict[str, list[Any]]) -> list[int]:
    return [i for i, s in enumerate(runs["status"]) if s == "ok"]


def peak_decel_by_mode(
    runs: dict[str, list[Any]], column: str = "peak_decel_mps2"
) -> dict[tuple[str, str], tuple[float, float, float, int]]:
    """(scenario, mode) -> (Q1, median, Q3, n) of a summary column over the finished runs' seeds."""
    groups: dict[tuple[str, str], list[float]] = defaultdict(list)
    for i in ok_rows(runs):
        groups[(runs["scenario"][i], runs["mode"][i])].append(runs[column][i])
    return {k: quartiles(v) for k, v in sorted(groups.items())}


def paired_differences(
    runs: dict[str, list[Any]], a: str = "cooperative", b: str = "automated", column: str = "peak_decel_mps2"
) -> dict[str, PairedDifference]:
    """Per scenario: ``column`` of mode ``a`` minus mode ``b`` for each seed both finished, the mean
    and its bootstrap 95 % interval."""
    by: dict[tuple[str, str, int], float] = {}
    for i in ok_rows(runs):
        by[(runs["scenario"][i], runs["mode"][i], runs["seed"][i])] = runs[column][i]
    out = {}
    for sc in sorted({k[0] for k in by}):
        seeds = sorted(s for (scn, m, s) in by if scn == sc and m == a and (sc, b, s) in by)
        if seeds:
            out[sc] = bootstrap_mean([by[(sc, a, s)] - by[(sc, b, s)] for s in seeds])
    return out


@dataclass
class AlignedRun:
    seed: int
    t_rel_s: np.ndarray
    accel_mps2: np.ndarray
    speed_mps: np.ndarray
    marks: dict[str, list[float]] = field(default_factory=dict)
    """mark kind -> times relative to the cut-in (s)."""


def aligned_runs(dataset: Path, scenario: str, mode: str, keys: list[RunKey]) -> tuple[list[AlignedRun], bool]:
    """The ego's series of each finished seed, time relative to the first ``cut_in_start`` (by
    integer step); (runs, aligned) with aligned False when the scenario has no cut-in (t = 0)."""
    layout = BatchLayout(dataset)
    out = []
    aligned = True
    for key in keys:
        if key.scenario != scenario or key.mode != mode or not layout.done(key):
            continue
        ego = parquet_io.read_columns(layout.path("ego", key), ["step", "t_s", "speed_mps", "accel_mps2"])
        ev = parquet_io.read_columns(layout.path("events", key), ["step", "t_s", "kind", "vehicle_id"])
        steps = np.asarray(ego["step"], dtype=int)
        if len(steps) < 2:
            continue
        dt = (ego["t_s"][-1] - ego["t_s"][0]) / (steps[-1] - steps[0])
        cut = next((s for s, k in zip(ev["step"], ev["kind"], strict=True) if k == "cut_in_start"), None)
        if cut is None:
            aligned, cut = False, 0
        marks: dict[str, list[float]] = defaultdict(list)
        for s, k, v in zip(ev["step"], ev["kind"], ev["vehicle_id"], strict=True):
            if k in MARKS and (k != "lane_change_start" or v == "ego"):
                marks[k].append((s - cut) * dt)
        out.append(
            AlignedRun(key.seed, (steps - cut) * dt, np.asarray(ego["accel_mps2"], float), np.asarray(ego["speed_mps"], float), dict(marks))
        )
    return out, aligned


def band(runs: list[AlignedRun], attr: str) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Median and quartiles across seeds at each relative time all seeds have (linear quantiles)."""
    grids = [np.round(r.t_rel_s, 6) for r in runs]
    common = sorted(set(grids[0]).intersection(*map(set, grids[1:])))
    t = np.array(common)
    values = np.array([getattr(r, attr)[np.searchsorted(g, t)] for r, g in zip(runs, grids, strict=True)])
    q1, med, q3 = np.quantile(values, [0.25, 0.5, 0.75], axis=0, method="linear")
    return t, med, q1, q3


#: A swept axis with more distinct values than this (a Latin hypercube) is cut into this many bins.
SWEEP_BINS = 8


@dataclass(frozen=True, slots=True)
class SweepCurve:
    """Peak deceleration against one axis of a sweep, for one scenario and mode: per x (a value or
    a bin's centre), the quartiles and n over the runs there (seeds, and the other axes' values)."""

    sweep: str
    axis: str
    scenario: str
    mode: str
    x: tuple[float, ...]
    q1: tuple[float, ...]
    median: tuple[float, ...]
    q3: tuple[float, ...]
    n: tuple[int, ...]
    binned: bool


def _subset(runs: dict[str, list[Any]], idx: list[int]) -> dict[str, list[Any]]:
    return {k: [v[i] for i in idx] for k, v in runs.items()}


def split_sweeps(runs: dict[str, list[Any]]) -> tuple[dict[str, list[Any]], dict[str, list[Any]]]:
    """(the batch's own runs, the sweeps' runs) of a combined summary."""
    sweep = runs.get("sweep") or [None] * len(runs["status"])
    plain = [i for i, s in enumerate(sweep) if s is None]
    swept = [i for i, s in enumerate(sweep) if s is not None]
    return _subset(runs, plain), _subset(runs, swept)


def sweep_curves(
    swept: dict[str, list[Any]], column: str = "peak_decel_mps2"
) -> tuple[list[SweepCurve], dict[tuple[str, str, str], float]]:
    """The curves of every swept axis (finished runs of the sweep's points), and the baselines'
    medians per (sweep, scenario, mode)."""
    ok = [i for i in ok_rows(swept) if swept[column][i] is not None and math.isfinite(swept[column][i])]
    curves = []
    baselines: dict[tuple[str, str, str], float] = {}
    groups: dict[tuple[str, str, str], list[int]] = defaultdict(list)
    for i in ok:
        key = (swept["sweep"][i], swept["sweep_scenario"][i], swept["mode"][i])
        if swept["sweep_point"][i] < 0:
            baselines.setdefault(key, math.nan)
        groups[key].append(i)
    for key in list(baselines):
        vals = [swept[column][i] for i in groups[key] if swept["sweep_point"][i] < 0]
        baselines[key] = float(np.median(vals))
    for (name, scenario, mode), idx in sorted(groups.items()):
        idx = [i for i in idx if swept["sweep_point"][i] >= 0]
        if not idx:
            continue
        axes = [a for a in str(swept["sweep_axes"][idx[0]]).split(",") if a]
        for axis in axes:
            col = "param_" + axis.split("+")[0].replace(".", "_")  # a linked axis: its first path's column
            pairs = [(swept[col][i], swept[column][i]) for i in idx if isinstance(swept.get(col, [None] * (i + 1))[i], float)]
            if not pairs:
                continue
            xs = sorted({x for x, _ in pairs})
            binned = len(xs) > SWEEP_BINS + 4
            if binned:
                lo, hi = xs[0], xs[-1]
                width = (hi - lo) / SWEEP_BINS or 1.0
                centre = {x: lo + width * (min(int((x - lo) / width), SWEEP_BINS - 1) + 0.5) for x in xs}
                pairs = [(centre[x], y) for x, y in pairs]
                xs = sorted({x for x, _ in pairs})
            stats = [quartiles([y for x, y in pairs if x == v]) for v in xs]
            curves.append(
                SweepCurve(
                    name,
                    axis,
                    scenario,
                    mode,
                    tuple(xs),
                    tuple(q[0] for q in stats),
                    tuple(q[1] for q in stats),
                    tuple(q[2] for q in stats),
                    tuple(q[3] for q in stats),
                    binned,
                )
            )
    return curves, baselines


def paper_table(runs: dict[str, list[Any]]) -> list[dict[str, str]]:
    """Per scenario: median [IQR] (n) peak deceleration per mode, runs whose ego lane change
    precedes the cut-in per mode, redundant injections (cooperative)."""
    rows = []
    ok = ok_rows(runs)
    for sc in sorted({runs["scenario"][i] for i in ok}):
        row = {"scenario": sc}
        for mode in MODES:
            idx = [i for i in ok if runs["scenario"][i] == sc and runs["mode"][i] == mode]
            if not idx:
                continue
            row[f"peak decel {mode}"] = median_iqr([runs["peak_decel_mps2"][i] for i in idx], show_n=True)
            lc = [runs["lane_change_minus_cut_in_s"][i] for i in idx]
            before = sum(1 for v in lc if v is not None and math.isfinite(v) and v < 0)
            row[f"LC before cut-in {mode}"] = f"{before}/{len(idx)}"
            if mode == Mode.COOPERATIVE:
                inj = sum(runs["interventions"][i] for i in idx)
                red = sum(runs["interventions_redundant"][i] for i in idx)
                row["redundant injections"] = f"{red}/{inj}" if inj else "-"
        rows.append(row)
    return rows
