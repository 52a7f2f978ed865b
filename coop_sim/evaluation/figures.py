"""The HTML report's figures (matplotlib, the one module that imports it): each draws values that
:mod:`coop_sim.evaluation.report_stats` computed and writes it as SVG and PNG, with a CSV of the
numbers it draws beside them (each file to a temporary name, renamed). One colour per mode in
every figure; the colours keep a contrast of at least 4.5 against white (WCAG AA), where the
report also writes the mode names in them.

For a paper: the SVG keeps its text as text (``svg.fonttype = "none"``: labels stay editable and
searchable, in the reader's font), every legend stands beside the axes, never over the data, and a
mode without runs in a scenario gets no empty slot."""

from __future__ import annotations

import csv
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import matplotlib
import numpy as np

matplotlib.use("Agg")
import matplotlib.pyplot as plt
from matplotlib.lines import Line2D
from matplotlib.patches import Patch

from coop_sim import __version__, atomic
from coop_sim.contracts.columns import MODES
from coop_sim.evaluation.report_stats import MARKS, SWEEP_BINS, AlignedRun, SweepCurve, band, ok_rows
from coop_sim.evaluation.tables import PairedDifference, quartiles
from coop_sim.revision import revision

COLOURS = {"reactive": "#666666", "automated": "#1f77b4", "cooperative": "#d62728"}
#: The aligned time series: this window around the actor's cut_in_start (s).
WINDOW_S = (-6.0, 10.0)
#: Legends beside the axes (upper left corner just right of them), clear of every data point.
BESIDE: dict[str, Any] = {"loc": "upper left", "bbox_to_anchor": (1.01, 1.0), "borderaxespad": 0.0}


@dataclass(frozen=True, slots=True)
class Figure:
    """A figure's files, named relative to the report's folder."""

    svg: str
    png: str
    csv: str


def _replace(path: Path, write: Any) -> None:
    with atomic.replacing(path) as tmp:
        write(tmp)


def _write_csv(path: Path, rows: list[dict[str, Any]]) -> None:
    with atomic.open_replacing(path, "w", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=list(rows[0]) if rows else [])
        writer.writeheader()
        writer.writerows(rows)


def made_by() -> str:
    """What made a figure: coop-sim's version and revision, and matplotlib's (in its files' metadata)."""
    return f"coop-sim {__version__} (revision {revision()}), matplotlib {matplotlib.__version__}"


def _save(fig: Any, path: Path, rows: list[dict[str, Any]]) -> Figure:
    """``fig`` as ``path`` (a .png) and the SVG beside it (no date inside: the same figure from the
    same code, the same file; what made it in their metadata), and ``rows``, the numbers drawn, as
    the CSV beside them."""
    svg, table = path.with_suffix(".svg"), path.with_suffix(".csv")
    _replace(path, lambda tmp: fig.savefig(tmp, format="png", dpi=90, bbox_inches="tight", metadata={"Software": made_by()}))
    with plt.rc_context({"svg.fonttype": "none"}):  # text as <text> elements, not glyph paths: an editor can change a label
        _replace(svg, lambda tmp: fig.savefig(tmp, format="svg", bbox_inches="tight", metadata={"Date": None, "Creator": made_by()}))
    plt.close(fig)
    _write_csv(table, rows)
    return Figure(svg.name, path.name, table.name)


def plot_aligned(scenario: str, by_mode: dict[str, list[AlignedRun]], aligned_all: bool, out: Path) -> Figure | None:
    """Acceleration and speed of the ego, every seed a faint line, the median and IQR band, per mode,
    aligned at the actor's cut_in_start (``aligned_all`` False: some run has none, t as it is);
    marks for the press, injection and ego lane-change start. None if there is nothing to draw.
    Its numbers: the median and quartiles across seeds at each time of the window, per mode."""
    fig, (ax_a, ax_v) = plt.subplots(2, 1, figsize=(9, 6), sharex=True)
    drawn = False
    counts = {}
    bands: dict[tuple[str, str], tuple[np.ndarray, ...]] = {}
    for mode, runs in by_mode.items():
        if not runs:
            continue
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
            t, med, q1, q3 = band(runs, attr)
            keep = (t >= WINDOW_S[0]) & (t <= WINDOW_S[1])
            bands[(mode, attr)] = (t[keep], med[keep], q1[keep], q3[keep])
            ax.plot(t[keep], med[keep], color=colour, lw=2.0)
            if len(runs) > 1:
                ax.fill_between(t[keep], q1[keep], q3[keep], color=colour, alpha=0.2, lw=0)
        drawn = True
    if not drawn:
        plt.close(fig)
        return None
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
    ax_a.legend(handles=handles, fontsize=8, **BESIDE)
    ax_a.set_title(f"{scenario}: the ego around the cut-in, every seed")
    rows = [
        {"scenario": scenario, "mode": mode, "series": attr, "n": counts[mode], "t_rel_s": t, "median": m, "q1": lo, "q3": hi}
        for (mode, attr), cols in bands.items()
        for t, m, lo, hi in zip(*cols, strict=True)
    ]
    return _save(fig, out, rows)


def plot_distributions(runs: dict[str, list[Any]], out: Path) -> Figure:
    """Peak deceleration per scenario and mode: a box per mode (linear quartiles) and every seed as
    a dot, n under each mode's name. Its numbers: every seed's value with its cell's quartiles."""
    scenarios = sorted({runs["scenario"][i] for i in ok_rows(runs)}) or ["-"]
    fig, axes = plt.subplots(1, len(scenarios), figsize=(4 * len(scenarios), 3.8), squeeze=False)
    rows: list[dict[str, Any]] = []
    for ax, sc in zip(axes[0], scenarios, strict=True):
        cells = {mode: [i for i in ok_rows(runs) if runs["scenario"][i] == sc and runs["mode"][i] == mode] for mode in MODES}
        present = [mode for mode in MODES if cells[mode]]  # a mode without runs here gets no slot
        labels = []
        for j, mode in enumerate(present):
            idx = cells[mode]
            v = [runs["peak_decel_mps2"][i] for i in idx]
            q1, med, q3, n = quartiles(v)
            ax.bar(j, q3 - q1, bottom=q1, width=0.6, color=COLOURS[mode], alpha=0.35)
            ax.plot([j - 0.3, j + 0.3], [med, med], color=COLOURS[mode], lw=2)
            ax.plot(np.full(len(v), j) + np.linspace(-0.12, 0.12, len(v)), v, "o", color=COLOURS[mode], ms=4)
            labels.append(f"{mode}\nn = {n}")
            rows += [
                {"scenario": sc, "mode": mode, "seed": runs["seed"][i], "peak_decel_mps2": runs["peak_decel_mps2"][i],
                 "n": n, "q1": q1, "median": med, "q3": q3}
                for i in idx
            ]  # fmt: skip
        ax.set_xticks(range(len(present)), labels)
        ax.set_title(sc)
        ax.set_ylabel("peak deceleration (m/s^2)")
    return _save(fig, out, rows)


def plot_paired(diffs: dict[tuple[str, str], dict[str, PairedDifference]], out: Path, method: str) -> Figure:
    """Per scenario, each seed's difference (dots) and the mean with its bootstrap 95 % interval
    (``method`` says how it was made), n under each scenario's name. Its numbers: every difference
    with its cell's mean, interval and n."""
    scenarios = sorted({sc for d in diffs.values() for sc in d})
    fig, ax = plt.subplots(figsize=(max(5, 2.2 * len(scenarios)), 3.8))
    rows: list[dict[str, Any]] = []
    for j, sc in enumerate(scenarios):
        for k, ((a, _b), d) in enumerate(diffs.items()):
            if sc not in d:
                continue
            pd = d[sc]
            x = j + (k - (len(diffs) - 1) / 2) * 0.3
            ax.plot(np.full(pd.n, x) + np.linspace(-0.05, 0.05, pd.n), pd.differences, "o", color=COLOURS[a], alpha=0.4, ms=4)
            ax.errorbar(x, pd.mean, yerr=[[pd.mean - pd.low], [pd.high - pd.mean]], fmt="s", color=COLOURS[a], mec="black", capsize=4)
            rows += [
                {"scenario": sc, "pair": f"{a} - {_b}", "difference_mps2": v, "n": pd.n, "mean": pd.mean, "ci_low": pd.low,
                 "ci_high": pd.high, "method": method}
                for v in pd.differences
            ]  # fmt: skip
    ns = {sc: "/".join(str(d[sc].n) for d in diffs.values() if sc in d) for sc in scenarios}
    ax.axhline(0.0, color="black", lw=0.8)
    ax.set_xticks(range(len(scenarios)), [f"{sc}\nn = {ns[sc]}" for sc in scenarios])
    ax.set_ylabel("difference of peak deceleration (m/s^2)")
    ax.legend(
        handles=[Line2D([], [], marker="s", color=COLOURS[a], mec="black", label=f"{a} - {b}: mean, 95 % CI ({method})") for a, b in diffs],
        fontsize=8,
        **BESIDE,
    )
    ax.set_title("Paired by seed (negative: less braking)")
    return _save(fig, out, rows)


def plot_sweep(sweep: dict[str, list[Any]], out: Path) -> Figure:
    """An intervention-timing table's benefit against the press time, a line per scenario."""
    fig, ax = plt.subplots(figsize=(6, 4))
    rows: list[dict[str, Any]] = []
    for sc in sorted(set(sweep["scenario"])):
        pts = sorted(
            (p, b) for s, p, b in zip(sweep["scenario"], sweep["press_minus_cut_in_s"], sweep["benefit_mps2"], strict=True) if s == sc
        )
        ax.plot([p for p, _ in pts], [b for _, b in pts], marker="o", label=sc)
        rows += [{"scenario": sc, "press_minus_cut_in_s": p, "benefit_mps2": b} for p, b in pts]
    ax.axhline(0, color="black", lw=0.6)
    ax.set_xlabel("press time - cut_in_start (s)")
    ax.set_ylabel("peak deceleration saved (m/s^2)")
    ax.set_title("How early must the driver act?")
    ax.legend(**BESIDE)
    return _save(fig, out, rows)


def plot_sweep_axis(curves: list[SweepCurve], baselines: dict[tuple[str, str, str], float], out: Path) -> Figure:
    """One axis of one sweep: median peak deceleration (IQR band) against it, a line per scenario and
    mode; the baselines dashed. Its numbers: each curve's points (x, quartiles, n) and the baselines."""
    fig, ax = plt.subplots(figsize=(6.5, 4))
    styles = ["-", "--", ":", "-."]
    scenarios = sorted({c.scenario for c in curves})
    for c in curves:
        ls = styles[scenarios.index(c.scenario) % len(styles)]
        colour = COLOURS.get(c.mode, "#000")
        ax.plot(c.x, c.median, ls, marker="o", ms=3, color=colour, label=f"{c.scenario} {c.mode}")
        ax.fill_between(c.x, c.q1, c.q3, color=colour, alpha=0.12)
    rows: list[dict[str, Any]] = [
        {"sweep": c.sweep, "axis": c.axis, "scenario": c.scenario, "mode": c.mode, "x": x, "q1": lo, "median": m, "q3": hi, "n": n}
        for c in curves
        for x, lo, m, hi, n in zip(c.x, c.q1, c.median, c.q3, c.n, strict=True)
    ]
    for (name, scenario, mode), med in sorted(baselines.items()):
        if curves and name == curves[0].sweep and scenario in scenarios:
            ax.axhline(med, color=COLOURS.get(mode, "#000"), lw=0.9, ls=(0, (4, 3)), label=f"{scenario} {mode} (baseline)")
            rows.append({"sweep": name, "axis": "baseline", "scenario": scenario, "mode": mode, "x": None, "q1": None, "median": med,
                         "q3": None, "n": None})  # fmt: skip
    axis = curves[0].axis
    ax.set_xlabel(axis + (f" ({SWEEP_BINS} bins)" if curves[0].binned else ""))
    ax.set_ylabel("peak deceleration (m/s^2): median, IQR")
    ax.set_title(f"{curves[0].sweep}: peak braking against {axis}", fontsize=10)
    ax.legend(fontsize=7, **BESIDE)
    return _save(fig, out, rows)
