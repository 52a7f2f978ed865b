"""The HTML report of a batch dataset: the paper's table and plots (matplotlib PNGs).

    coop-sim report DATASET      (run by make run / make batch)

Reads ``DATASET/summary.parquet`` and the runs' ``ego.parquet`` / ``events.parquet``; writes
``DATASET/report/index.html`` with PNGs beside it (written to temporary names and renamed).
"""

from __future__ import annotations

import html
import math
import os
from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt

from coop_sim.evaluation.tables import median_iqr
from coop_sim.results import parquet_io

MODES = ("reactive", "automated", "cooperative")
COLOURS = {"reactive": "#888888", "automated": "#1f77b4", "cooperative": "#d62728"}


def paper_table(summary: dict[str, list[Any]]) -> list[dict[str, str]]:
    """Per scenario: median [IQR] peak deceleration per mode, share of runs whose lane change
    precedes the cut-in per mode, share of redundant injections (cooperative)."""
    rows = []
    ok = [i for i, st in enumerate(summary["status"]) if st == "ok"]
    for sc in sorted({summary["scenario"][i] for i in ok}):
        row = {"scenario": sc}
        for mode in MODES:
            idx = [i for i in ok if summary["scenario"][i] == sc and summary["mode"][i] == mode]
            if not idx:
                continue
            row[f"peak decel {mode}"] = median_iqr([summary["peak_decel_mps2"][i] for i in idx])
            lc = [summary["lane_change_minus_cut_in_s"][i] for i in idx]
            before = sum(1 for v in lc if v is not None and math.isfinite(v) and v < 0)
            row[f"LC before cut-in {mode}"] = f"{before}/{len(idx)}"
            if mode == "cooperative":
                inj = sum(summary["interventions"][i] for i in idx)
                red = sum(summary["interventions_redundant"][i] for i in idx)
                row["redundant injections"] = f"{red}/{inj}" if inj else "-"
        rows.append(row)
    return rows


def _save(fig: Any, path: Path) -> None:
    tmp = path.with_name(path.name + ".tmp")
    fig.savefig(tmp, format="png", dpi=90, bbox_inches="tight")
    plt.close(fig)
    os.replace(tmp, path)


def plot_runs(dataset: Path, scenario: str, out: Path) -> bool:
    """Ego speed and acceleration over time, one line per mode (seed 0: the paper's test drive)."""
    fig, (ax_v, ax_a) = plt.subplots(2, 1, figsize=(8, 5), sharex=True)
    drawn = False
    for mode in MODES:
        run = dataset / f"scenario={scenario}" / f"mode={mode}" / "seed=0"
        if not (run / "ego.parquet").exists():
            continue
        ego = parquet_io.read_columns(run / "ego.parquet", ["t_s", "speed_mps", "accel_mps2"])
        ax_v.plot(ego["t_s"], ego["speed_mps"], label=mode, color=COLOURS[mode])
        ax_a.plot(ego["t_s"], ego["accel_mps2"], label=mode, color=COLOURS[mode])
        ev = parquet_io.read_columns(run / "events.parquet")
        for t, k in zip(ev["t_s"], ev["kind"], strict=True):
            if k == "cut_in_start":
                for ax in (ax_v, ax_a):
                    ax.axvline(t, color="black", lw=0.6, ls="--")
        drawn = True
    if not drawn:
        plt.close(fig)
        return False
    ax_v.set_ylabel("speed (m/s)")
    ax_a.set_ylabel("acceleration (m/s^2)")
    ax_a.set_xlabel("t (s)   (dashed: cut_in_start)")
    ax_v.legend(loc="lower left")
    ax_v.set_title(f"{scenario}: the ego, nominal scenario")
    _save(fig, out)
    return True


def plot_distributions(summary: dict[str, list[Any]], out: Path) -> None:
    scenarios = sorted(set(summary["scenario"]))
    fig, axes = plt.subplots(1, len(scenarios), figsize=(4 * len(scenarios), 3.5), squeeze=False)
    for ax, sc in zip(axes[0], scenarios, strict=True):
        data, labels = [], []
        for mode in MODES:
            v = [
                summary["peak_decel_mps2"][i]
                for i in range(len(summary["scenario"]))
                if summary["scenario"][i] == sc and summary["mode"][i] == mode and summary["status"][i] == "ok"
            ]
            if v:
                data.append(v)
                labels.append(mode)
        if data:
            ax.boxplot(data, tick_labels=labels)
        ax.set_title(sc)
        ax.set_ylabel("peak deceleration (m/s^2)")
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


def write_report(dataset: Path) -> Path:
    summary = parquet_io.read_columns(dataset / "summary.parquet")
    out = dataset / "report"
    out.mkdir(parents=True, exist_ok=True)
    parts = [f"<h1>coop-sim report: {html.escape(str(dataset))}</h1>"]
    n_failed = sum(1 for s in summary["status"] if s != "ok")
    parts.append(f"<p>{len(summary['status'])} runs, {n_failed} failed.</p>")
    table = paper_table(summary)
    if table:
        present = {k for r in table for k in r}
        order = [f"peak decel {m}" for m in MODES] + [f"LC before cut-in {m}" for m in MODES] + ["redundant injections"]
        cols = [c for c in order if c in present]  # the paper's order (as in docs/PAPER_TABLE.md)
        head = "".join(f"<th>{html.escape(c)}</th>" for c in ["scenario", *cols])
        body = "".join("<tr>" + "".join(f"<td>{html.escape(r.get(c, '-'))}</td>" for c in ["scenario", *cols]) + "</tr>" for r in table)
        parts.append(
            "<h2>The paper's table</h2><p>Peak deceleration (m/s^2): median [IQR] over seeds; lane change before the cut-in: runs whose ego lane change starts before the actor's cut_in_start.</p>"
        )
        parts.append(f"<table border=1 cellpadding=4><tr>{head}</tr>{body}</table>")
    plot_distributions(summary, out / "peak_decel.png")
    parts.append('<h2>Peak deceleration per scenario and mode</h2><img src="peak_decel.png">')
    parts.append("<h2>The test drives (nominal scenarios)</h2>")
    for sc in sorted(set(summary["scenario"])):
        if plot_runs(dataset, sc, out / f"{sc}.png"):
            parts.append(f'<img src="{html.escape(sc)}.png"><br>')
    if (dataset / "sweep.parquet").exists():
        sweep = parquet_io.read_columns(dataset / "sweep.parquet")
        plot_sweep(sweep, out / "sweep.png")
        parts.append('<h2>Intervention timing</h2><img src="sweep.png">')
    failed = [
        (summary["scenario"][i], summary["mode"][i], summary["seed"][i], summary.get("error", [""] * len(summary["status"]))[i])
        for i, s in enumerate(summary["status"])
        if s != "ok"
    ]
    if failed:
        parts.append(
            "<h2>Failed runs</h2><ul>" + "".join(f"<li>{html.escape(f'{a} {b} seed {c}: {d}')}</li>" for a, b, c, d in failed) + "</ul>"
        )
    page = out / "index.html"
    tmp = page.with_name("index.html.tmp")
    tmp.write_text(
        "<!doctype html><meta charset=utf-8><title>coop-sim report</title><body style='font-family:sans-serif'>"
        + "\n".join(parts)
        + "</body>"
    )
    os.replace(tmp, page)
    return page
