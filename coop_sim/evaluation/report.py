"""The HTML report of a batch: the paper's scenarios measured, paired differences, aligned time series, the runs.

    coop-sim report OUT      (run by make run / make batch)

Reads the batch's combined summary ``OUT/runs.parquet`` and the ``OUT/ego/`` and ``OUT/events/``
datasets; writes ``OUT/report/index.html`` with PNGs beside it (written to temporary names and
renamed). Statistics (:mod:`coop_sim.evaluation.tables`): numpy's linear quantiles, n shown,
percentile-bootstrap intervals of paired differences. One colour per mode in every plot. The
numbers are those the recipes of ``docs/ANALYSIS.md`` print.
"""

from __future__ import annotations

import html
import math
import os
from collections import defaultdict
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import matplotlib
import numpy as np

matplotlib.use("Agg")
import matplotlib.pyplot as plt
from matplotlib.lines import Line2D
from matplotlib.patches import Patch

from coop_sim.contracts.columns import COMBINED_SUMMARY, MODES, RUN_TABLES
from coop_sim.evaluation.tables import BOOTSTRAP, BOOTSTRAP_SEED, PairedDifference, bootstrap_mean, median_iqr, quartiles
from coop_sim.results import parquet_io
from coop_sim.results.run_files import BatchLayout, RunKey

COLOURS = {"reactive": "#7f7f7f", "automated": "#1f77b4", "cooperative": "#d62728"}
#: The aligned time series: this window around the actor's cut_in_start (s).
WINDOW_S = (-6.0, 10.0)
#: Event marks on the aligned series: kind (and vehicle) -> label, matplotlib marker.
MARKS = {
    "button": ("driver's press", "v"),
    "injection": ("injection", "D"),
    "lane_change_start": ("ego lane-change start", "s"),
}
#: Paired differences shown: (minuend, subtrahend) modes.
PAIRS = (("cooperative", "automated"), ("automated", "reactive"))
HMI_URL = "http://127.0.0.1:8080/"


def load_runs(dataset: Path) -> dict[str, list[Any]]:
    return parquet_io.read_columns(dataset / COMBINED_SUMMARY)


def _ok(runs: dict[str, list[Any]]) -> list[int]:
    return [i for i, s in enumerate(runs["status"]) if s == "ok"]


def peak_decel_by_mode(
    runs: dict[str, list[Any]], column: str = "peak_decel_mps2"
) -> dict[tuple[str, str], tuple[float, float, float, int]]:
    """(scenario, mode) -> (Q1, median, Q3, n) of a summary column over the finished runs' seeds."""
    groups: dict[tuple[str, str], list[float]] = defaultdict(list)
    for i in _ok(runs):
        groups[(runs["scenario"][i], runs["mode"][i])].append(runs[column][i])
    return {k: quartiles(v) for k, v in sorted(groups.items())}


def paired_differences(
    runs: dict[str, list[Any]], a: str = "cooperative", b: str = "automated", column: str = "peak_decel_mps2"
) -> dict[str, PairedDifference]:
    """Per scenario: ``column`` of mode ``a`` minus mode ``b`` for each seed both finished, the mean
    and its bootstrap 95 % interval."""
    by: dict[tuple[str, str, int], float] = {}
    for i in _ok(runs):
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


def _band(runs: list[AlignedRun], attr: str) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Median and quartiles across seeds at each relative time all seeds have (linear quantiles)."""
    grids = [np.round(r.t_rel_s, 6) for r in runs]
    common = sorted(set(grids[0]).intersection(*map(set, grids[1:])))
    t = np.array(common)
    values = np.array([getattr(r, attr)[np.searchsorted(g, t)] for r, g in zip(runs, grids, strict=True)])
    q1, med, q3 = np.quantile(values, [0.25, 0.5, 0.75], axis=0, method="linear")
    return t, med, q1, q3


def _save(fig: Any, path: Path) -> None:
    tmp = path.with_name(f".{path.name}.tmp")
    fig.savefig(tmp, format="png", dpi=90, bbox_inches="tight")
    plt.close(fig)
    os.replace(tmp, path)


def plot_aligned(dataset: Path, scenario: str, keys: list[RunKey], out: Path) -> bool:
    """Acceleration and speed of the ego, every seed a faint line, the median and IQR band, per mode,
    aligned at the actor's cut_in_start; marks for the press, injection and ego lane-change start."""
    fig, (ax_a, ax_v) = plt.subplots(2, 1, figsize=(9, 6), sharex=True)
    drawn = False
    aligned_all = True
    counts = {}
    for mode in MODES:
        runs, aligned = aligned_runs(dataset, scenario, mode, keys)
        if not runs:
            continue
        aligned_all &= aligned
        counts[mode] = len(runs)
        colour = COLOURS[mode]
        for r in runs:
            keep = (r.t_rel_s >= WINDOW_S[0]) & (r.t_rel_s <= WINDOW_S[1])
            ax_a.plot(r.t_rel_s[keep], r.accel_mps2[keep], color=colour, lw=0.7, alpha=0.3)
            ax_v.plot(r.t_rel_s[keep], r.speed_mps[keep], color=colour, lw=0.7, alpha=0.3)
            for kind, times in r.marks.items():
                for tm in times:
                    if WINDOW_S[0] <= tm <= WINDOW_S[1]:
                        idx = int(np.argmin(np.abs(r.t_rel_s - tm)))
                        ax_a.plot(tm, r.accel_mps2[idx], marker=MARKS[kind][1], color=colour, ms=6, mec="black", mew=0.5, ls="none")
        for ax, attr in ((ax_a, "accel_mps2"), (ax_v, "speed_mps")):
            t, med, q1, q3 = _band(runs, attr)
            keep = (t >= WINDOW_S[0]) & (t <= WINDOW_S[1])
            ax.plot(t[keep], med[keep], color=colour, lw=2.0)
            if len(runs) > 1:
                ax.fill_between(t[keep], q1[keep], q3[keep], color=colour, alpha=0.2, lw=0)
        drawn = True
    if not drawn:
        plt.close(fig)
        return False
    for ax in (ax_a, ax_v):
        ax.axvline(0.0, color="black", lw=0.8, ls="--")
        ax.grid(alpha=0.3)
    ax_a.set_ylabel("acceleration (m/s^2)")
    ax_v.set_ylabel("speed (m/s)")
    ax_v.set_xlabel("t - cut_in_start (s)" if aligned_all else "t (s)   (no cut_in_start in this scenario)")
    handles: list[Any] = [Line2D([], [], color=COLOURS[m], lw=2, label=f"{m} (n = {n})") for m, n in counts.items()]
    handles.append(Patch(color="grey", alpha=0.3, label="median and IQR band; faint: each seed"))
    handles += [Line2D([], [], marker=mk, color="white", mec="black", mfc="grey", ls="none", label=lab) for lab, mk in MARKS.values()]
    if aligned_all:
        handles.append(Line2D([], [], color="black", lw=0.8, ls="--", label="actor's cut_in_start"))
    ax_a.legend(handles=handles, loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize=8)
    ax_a.set_title(f"{scenario}: the ego around the cut-in, every seed")
    _save(fig, out)
    return True


def plot_distributions(runs: dict[str, list[Any]], out: Path) -> None:
    """Peak deceleration per scenario and mode: a box per mode (linear quartiles) and every seed as a dot."""
    scenarios = sorted({runs["scenario"][i] for i in _ok(runs)}) or ["-"]
    fig, axes = plt.subplots(1, len(scenarios), figsize=(4 * len(scenarios), 3.8), squeeze=False)
    for ax, sc in zip(axes[0], scenarios, strict=True):
        for j, mode in enumerate(MODES):
            v = [runs["peak_decel_mps2"][i] for i in _ok(runs) if runs["scenario"][i] == sc and runs["mode"][i] == mode]
            if not v:
                continue
            q1, med, q3, n = quartiles(v)
            ax.bar(j, q3 - q1, bottom=q1, width=0.6, color=COLOURS[mode], alpha=0.35)
            ax.plot([j - 0.3, j + 0.3], [med, med], color=COLOURS[mode], lw=2)
            ax.plot(np.full(len(v), j) + np.linspace(-0.12, 0.12, len(v)), v, "o", color=COLOURS[mode], ms=4)
            ax.text(j, ax.get_ylim()[1], f"n = {n}", ha="center", va="bottom", fontsize=8)
        ax.set_xticks(range(len(MODES)), MODES)
        ax.set_title(sc, pad=14)
        ax.set_ylabel("peak deceleration (m/s^2)")
    _save(fig, out)


def plot_paired(diffs: dict[tuple[str, str], dict[str, PairedDifference]], out: Path) -> None:
    """Per scenario, each seed's difference (dots) and the mean with its bootstrap 95 % interval."""
    scenarios = sorted({sc for d in diffs.values() for sc in d})
    fig, ax = plt.subplots(figsize=(max(5, 2.2 * len(scenarios)), 3.8))
    for j, sc in enumerate(scenarios):
        for k, ((a, _b), d) in enumerate(diffs.items()):
            if sc not in d:
                continue
            pd = d[sc]
            x = j + (k - (len(diffs) - 1) / 2) * 0.3
            ax.plot(np.full(pd.n, x) + np.linspace(-0.05, 0.05, pd.n), pd.differences, "o", color=COLOURS[a], alpha=0.4, ms=4)
            ax.errorbar(x, pd.mean, yerr=[[pd.mean - pd.low], [pd.high - pd.mean]], fmt="s", color=COLOURS[a], mec="black", capsize=4)
    ax.axhline(0.0, color="black", lw=0.8)
    ax.set_xticks(range(len(scenarios)), scenarios)
    ax.set_ylabel("difference of peak deceleration (m/s^2)")
    ax.legend(
        handles=[Line2D([], [], marker="s", color=COLOURS[a], mec="black", label=f"{a} - {b}: mean, 95 % CI") for a, b in diffs],
        fontsize=8,
        loc="best",
    )
    ax.set_title("Paired by seed (negative: less braking)")
    _save(fig, out)


def plot_sweep(sweep: dict[str, list[Any]], out: Path) -> None:
    fig, ax = plt.subplots(figsize=(6, 4))
    for sc in sorted(set(sweep["scenario"])):
        pts = sorted(
            (p, b) for s, p, b in zip(sweep["scenario"], sweep["press_minus_cut_in_s"], sweep["benefit_mps2"], strict=True) if s == sc
        )
        ax.plot([p for p, _ in pts], [b for _, b in pts], marker="o", label=sc)
    ax.axhline(0, color="black", lw=0.6)
    ax.set_xlabel("press time - cut_in_start (s)")
    ax.set_ylabel("peak deceleration saved (m/s^2)")
    ax.set_title("How early must the driver act?")
    ax.legend()
    _save(fig, out)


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
    ok = [i for i in _ok(swept) if swept[column][i] is not None and math.isfinite(swept[column][i])]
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


def plot_sweep_axis(curves: list[SweepCurve], baselines: dict[tuple[str, str, str], float], out: Path) -> None:
    """One axis of one sweep: median peak deceleration (IQR band) against it, a line per scenario and
    mode; the baselines dashed."""
    fig, ax = plt.subplots(figsize=(6.5, 4))
    styles = ["-", "--", ":", "-."]
    scenarios = sorted({c.scenario for c in curves})
    for c in curves:
        ls = styles[scenarios.index(c.scenario) % len(styles)]
        colour = COLOURS.get(c.mode, "#000")
        ax.plot(c.x, c.median, ls, marker="o", ms=3, color=colour, label=f"{c.scenario} {c.mode}")
        ax.fill_between(c.x, c.q1, c.q3, color=colour, alpha=0.12)
    for (name, scenario, mode), med in sorted(baselines.items()):
        if curves and name == curves[0].sweep and scenario in scenarios:
            ax.axhline(med, color=COLOURS.get(mode, "#000"), lw=0.9, ls=(0, (4, 3)), label=f"{scenario} {mode} (baseline)")
    axis = curves[0].axis
    ax.set_xlabel(axis + (f" ({SWEEP_BINS} bins)" if curves[0].binned else ""))
    ax.set_ylabel("peak deceleration (m/s^2): median, IQR")
    ax.set_title(f"{curves[0].sweep}: peak braking against {axis}", fontsize=10)
    ax.legend(fontsize=7, loc="best")
    _save(fig, out)


def sweep_section(swept: dict[str, list[Any]], out: Path) -> list[str]:
    """The report's part for the sweeps: per sweep and axis, the curve and its table."""
    curves, baselines = sweep_curves(swept)
    parts: list[str] = []
    for name in sorted({c.sweep for c in curves}):
        n_runs = sum(1 for s in swept["sweep"] if s == name)
        parts.append(f"<h2>Sweep {html.escape(name)}</h2><p>{n_runs} runs; peak deceleration (m/s^2): median [Q1, Q3] (n) over the seeds "
                     "and the other axes' values at each value of the axis; dashed: the baseline runs (no axis set).</p>")  # fmt: skip
        for axis in dict.fromkeys(c.axis for c in curves if c.sweep == name):
            mine = [c for c in curves if c.sweep == name and c.axis == axis]
            png = f"sweep_{name}_{axis.replace('.', '_')}.png"
            plot_sweep_axis(mine, baselines, out / png)
            parts.append(f'<img src="{html.escape(png)}" alt="{html.escape(axis)}">')
            head = "".join(f"<th>{html.escape(f'{c.scenario} {c.mode}')}</th>" for c in mine)
            xs = sorted({x for c in mine for x in c.x})
            body = ""
            for x in xs:
                cells = []
                for c in mine:
                    if x in c.x:
                        j = c.x.index(x)
                        cells.append(f"{c.median[j]:.2f} [{c.q1[j]:.2f}, {c.q3[j]:.2f}] ({c.n[j]})")
                    else:
                        cells.append("-")
                body += f"<tr><td>{x:g}</td>" + "".join(f"<td>{v}</td>" for v in cells) + "</tr>"
            parts.append(f"<table border=1 cellpadding=3><tr><th>{html.escape(axis)}</th>{head}</tr>{body}</table>")
    return parts


def _fmt(v: Any, digits: int = 2) -> str:
    if v is None or (isinstance(v, float) and not math.isfinite(v)):
        return "-"
    return f"{v:.{digits}f}" if isinstance(v, float) else str(v)


def runs_table(dataset: Path, runs: dict[str, list[Any]]) -> str:
    """Every run: its outcome, links to its files and how to replay it in the HMI."""
    layout = BatchLayout(dataset)
    head = "<tr><th>scenario</th><th>mode</th><th>seed</th><th>status</th><th>peak decel (m/s^2)</th><th>min TTC (s)</th><th>injection lead (s)</th><th>files</th><th>replay</th></tr>"
    rows = []
    order = sorted(
        range(len(runs["status"])),
        key=lambda i: (runs["scenario"][i], MODES.index(runs["mode"][i]) if runs["mode"][i] in MODES else 9, runs["seed"][i]),
    )
    for i in order:
        key = RunKey(runs["scenario"][i], runs["mode"][i], int(runs["seed"][i]))
        links = " ".join(
            f'<a href="../{html.escape(layout.path(t, key).relative_to(dataset).as_posix())}">{t}</a>'
            for t in RUN_TABLES
            if layout.path(t, key).exists()
        )
        sumo = layout.sumo_dir(key)
        if sumo.is_dir():
            links += " " + " ".join(
                f'<a href="../{html.escape(p.relative_to(dataset).as_posix())}">{p.stem}</a>' for p in sorted(sumo.glob("*.xml"))
            )
        status = runs["status"][i]
        if status == "ok":
            url = f"{HMI_URL}?run={key.label()}"
            replay = (
                f'<code>coop-sim hmi --replay {html.escape(str(dataset))}</code>, then <a href="{html.escape(url)}">{html.escape(url)}</a>'
            )
        else:
            replay = html.escape(str(runs.get("error", [""] * len(order))[i] or ""))
        style = "" if status == "ok" else " style='background:#fdd'"
        rows.append(
            f"<tr{style}><td>{html.escape(key.scenario)}</td><td style='color:{COLOURS.get(key.mode, '#000')}'>{html.escape(key.mode)}</td><td>{key.seed}</td><td>{html.escape(status)}</td>"
            f"<td>{_fmt(runs['peak_decel_mps2'][i])}</td><td>{_fmt(runs['min_ttc_s'][i])}</td><td>{_fmt(runs['injection_lead_s'][i])}</td><td>{links}</td><td>{replay}</td></tr>"
        )
    return f"<table border=1 cellpadding=3 style='border-collapse:collapse;font-size:90%'>{head}{''.join(rows)}</table>"


def paper_table(runs: dict[str, list[Any]]) -> list[dict[str, str]]:
    """Per scenario: median [IQR] (n) peak deceleration per mode, runs whose ego lane change
    precedes the cut-in per mode, redundant injections (cooperative)."""
    rows = []
    ok = _ok(runs)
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
            if mode == "cooperative":
                inj = sum(runs["interventions"][i] for i in idx)
                red = sum(runs["interventions_redundant"][i] for i in idx)
                row["redundant injections"] = f"{red}/{inj}" if inj else "-"
        rows.append(row)
    return rows


def write_report(dataset: Path) -> Path:
    every_run = load_runs(dataset)
    runs, swept = split_sweeps(every_run)  # the sweeps' runs have their own section (curves against the axes)
    keys = BatchLayout(dataset).run_keys()
    out = dataset / "report"
    out.mkdir(parents=True, exist_ok=True)
    n_failed = sum(1 for s in every_run["status"] if s != "ok")
    parts = [
        f"<h1>coop-sim report: {html.escape(str(dataset))}</h1>",
        f"<p>{len(every_run['status'])} runs, {n_failed} failed. Quantiles: numpy's linear method (the default of numpy, pandas, "
        "Polars and DuckDB's quantile_cont); n = seeds per cell. Intervals: percentile bootstrap of the mean of the per-seed "
        f"differences ({BOOTSTRAP['n_resamples']} resamples, seed {BOOTSTRAP_SEED}, scipy.stats.bootstrap). "
        "Colours: " + ", ".join(f"<span style='color:{COLOURS[m]}'>{m}</span>" for m in MODES) + ".</p>",
    ]
    table = paper_table(runs)
    if table:
        present = {k for r in table for k in r}
        order = [f"peak decel {m}" for m in MODES] + [f"LC before cut-in {m}" for m in MODES] + ["redundant injections"]
        cols = [c for c in order if c in present]  # the order of docs/PAPER_CLAIMS.md
        head = "".join(f"<th>{html.escape(c)}</th>" for c in ["scenario", *cols])
        body = "".join("<tr>" + "".join(f"<td>{html.escape(r.get(c, '-'))}</td>" for c in ["scenario", *cols]) + "</tr>" for r in table)
        parts.append(
            "<h2>The paper's scenarios, measured</h2><p>Peak deceleration (m/s^2): median [Q1, Q3] (n) over seeds; lane change before the cut-in: runs whose ego lane change starts before the actor's cut_in_start.</p>"
        )
        parts.append(f"<table border=1 cellpadding=4>{'<tr>' + head + '</tr>'}{body}</table>")
    diffs = {(a, b): paired_differences(runs, a, b) for a, b in PAIRS}
    diffs = {k: v for k, v in diffs.items() if v}
    if diffs:
        parts.append("<h2>Paired differences of peak deceleration (by seed)</h2><table border=1 cellpadding=4><tr><th>scenario</th>")
        parts.append("".join(f"<th>{a} - {b} (m/s^2): mean [95 % CI] (n)</th>" for a, b in diffs) + "</tr>")
        for sc in sorted({sc for d in diffs.values() for sc in d}):
            parts.append(
                f"<tr><td>{html.escape(sc)}</td>"
                + "".join(f"<td>{d[sc].text() if sc in d else '-'}</td>" for d in diffs.values())
                + "</tr>"
            )
        parts.append("</table>")
        plot_paired(diffs, out / "paired.png")
        parts.append('<img src="paired.png" alt="paired differences">')
    if runs["status"]:
        plot_distributions(runs, out / "peak_decel.png")
        parts.append('<h2>Peak deceleration per scenario and mode</h2><img src="peak_decel.png" alt="peak deceleration">')
    parts.append("<h2>The ego around the cut-in (every seed)</h2>")
    for sc in sorted(set(runs["scenario"])):
        if plot_aligned(dataset, sc, keys, out / f"{sc}.png"):
            parts.append(f'<img src="{html.escape(sc)}.png" alt="{html.escape(sc)}"><br>')
    if (dataset / "sweep.parquet").exists():
        sweep = parquet_io.read_columns(dataset / "sweep.parquet")
        plot_sweep(sweep, out / "sweep.png")
        parts.append('<h2>Intervention timing</h2><img src="sweep.png" alt="sweep">')
    if swept["status"]:
        parts += sweep_section(swept, out)
    failed = [
        (
            every_run["scenario"][i],
            every_run["mode"][i],
            every_run["seed"][i],
            (every_run.get("error") or [""] * len(every_run["status"]))[i],
        )
        for i, s in enumerate(every_run["status"])
        if s != "ok"
    ]
    if failed:
        parts.append(
            "<h2>Failed runs</h2><ul>" + "".join(f"<li>{html.escape(f'{a} {b} seed {c}: {d}')}</li>" for a, b, c, d in failed) + "</ul>"
        )
    parts.append(
        f"<h2>The runs</h2><p>Replay any finished run in the HMI: <code>coop-sim hmi --replay {html.escape(str(dataset))}</code> opens a run picker; the links below open one run directly.</p>"
    )
    parts.append(runs_table(dataset, every_run))
    page = out / "index.html"
    tmp = page.with_name(".index.html.tmp")
    tmp.write_text(
        "<!doctype html><meta charset=utf-8><title>coop-sim report</title><body style='font-family:sans-serif'>"
        + "\n".join(parts)
        + "</body>"
    )
    os.replace(tmp, page)
    return page
