"""The HTML report of a batch: the paper's scenarios measured, paired differences, aligned time series, the runs.

    coop-sim report OUT      (run by make run / make batch)

Reads the batch's combined summary ``OUT/runs.parquet`` and the ``OUT/ego/`` and ``OUT/events/``
datasets; writes ``OUT/report/index.html`` with each figure beside it as SVG, PNG and a CSV of its
numbers (written to temporary names and renamed). The page says what made it (coop-sim's version,
the date, the command) and what made the runs (their versions and revisions); every interval says
its n and method, with a warning where n is small. Three parts: the numbers (:mod:`coop_sim.evaluation.report_stats`), the figures
(:mod:`coop_sim.evaluation.figures`) and the page, a Jinja2 template
(``evaluation/templates/report.html``, every value escaped) filled here.
"""

from __future__ import annotations

import datetime
import math
from pathlib import Path
from typing import Any

from coop_sim import __version__, atomic
from coop_sim.contracts.columns import MODES, RUN_TABLES
from coop_sim.evaluation import figures
from coop_sim.evaluation.figures import COLOURS
from coop_sim.evaluation.report_stats import (
    PAIRS,
    aligned_runs,
    load_runs,
    paired_differences,
    paper_table,
    split_sweeps,
    sweep_curves,
)
from coop_sim.evaluation.tables import BOOTSTRAP, BOOTSTRAP_SEED
from coop_sim.results import html, parquet_io
from coop_sim.results.run_files import BatchLayout, RunKey
from coop_sim.revision import revision

HMI_URL = "http://127.0.0.1:8080/"
TEMPLATES = Path(__file__).parent / "templates"
#: Below this many pairs a percentile-bootstrap interval is little more than the range of the
#: differences and covers less than its nominal level: the page says so.
SMALL_N = 10
INTERVAL_METHOD = f"percentile bootstrap of the mean, {BOOTSTRAP['n_resamples']} resamples, seed {BOOTSTRAP_SEED} (scipy.stats.bootstrap)"


def _fmt(v: Any, digits: int = 2) -> str:
    if v is None or (isinstance(v, float) and not math.isfinite(v)):
        return "-"
    return f"{v:.{digits}f}" if isinstance(v, float) else str(v)


def run_rows(dataset: Path, runs: dict[str, list[Any]]) -> list[dict[str, Any]]:
    """Every run: its outcome, links to its files and how to replay it in the HMI."""
    layout = BatchLayout(dataset)
    order = sorted(
        range(len(runs["status"])),
        key=lambda i: (runs["scenario"][i], MODES.index(runs["mode"][i]) if runs["mode"][i] in MODES else 9, runs["seed"][i]),
    )
    errors = runs.get("error", [""] * len(order))
    rows = []
    for i in order:
        key = RunKey(runs["scenario"][i], runs["mode"][i], int(runs["seed"][i]))
        links = [(layout.path(t, key).relative_to(dataset).as_posix(), t) for t in RUN_TABLES if layout.path(t, key).exists()]
        sumo = layout.sumo_dir(key)
        if sumo.is_dir():
            links += [(p.relative_to(dataset).as_posix(), p.stem) for p in sorted(sumo.glob("*.xml"))]
        rows.append(
            {
                "scenario": key.scenario, "mode": key.mode, "colour": COLOURS.get(key.mode, "#000"), "seed": key.seed,
                "status": runs["status"][i], "peak": _fmt(runs["peak_decel_mps2"][i]), "ttc": _fmt(runs["min_ttc_s"][i]),
                "lead": _fmt(runs["injection_lead_s"][i]), "links": links, "url": f"{HMI_URL}?run={key.label()}", "error": errors[i] or "",
            }
        )  # fmt: skip
    return rows


def _paper(runs: dict[str, list[Any]]) -> dict[str, Any] | None:
    table = paper_table(runs)
    if not table:
        return None
    present = {k for r in table for k in r}
    order = [f"peak decel {m}" for m in MODES] + [f"LC before cut-in {m}" for m in MODES] + ["redundant injections"]
    return {"columns": ["scenario", *(c for c in order if c in present)], "rows": table}  # the order of docs/PAPER_CLAIMS.md


def _paired(runs: dict[str, list[Any]], out: Path) -> dict[str, Any] | None:
    diffs = {(a, b): paired_differences(runs, a, b) for a, b in PAIRS}
    diffs = {k: v for k, v in diffs.items() if v}
    if not diffs:
        return None
    figure = figures.plot_paired(diffs, out / "paired.png", "percentile bootstrap")
    scenarios = sorted({sc for d in diffs.values() for sc in d})
    rows = [(sc, [d[sc].text() if sc in d else "-" for d in diffs.values()]) for sc in scenarios]
    ns = [pd.n for d in diffs.values() for pd in d.values()]
    return {"pairs": list(diffs), "rows": rows, "figure": figure, "method": INTERVAL_METHOD, "small_n": SMALL_N, "min_n": min(ns)}


def _aligned(dataset: Path, runs: dict[str, list[Any]], out: Path) -> list[tuple[str, figures.Figure]]:
    keys = BatchLayout(dataset).run_keys()
    drawn = []
    for sc in sorted(set(runs["scenario"])):
        by_mode, aligned_all = {}, True
        for mode in MODES:
            series, aligned = aligned_runs(dataset, sc, mode, keys)
            if series:
                by_mode[mode] = series
                aligned_all &= aligned
        figure = figures.plot_aligned(sc, by_mode, aligned_all, out / f"{sc}.png")
        if figure is not None:
            drawn.append((sc, figure))
    return drawn


def _sweeps(swept: dict[str, list[Any]], out: Path) -> list[dict[str, Any]]:
    """Per sweep and axis: the curve's figure and its table."""
    curves, baselines = sweep_curves(swept)
    sections = []
    for name in sorted({c.sweep for c in curves}):
        axes = []
        for axis in dict.fromkeys(c.axis for c in curves if c.sweep == name):
            mine = [c for c in curves if c.sweep == name and c.axis == axis]
            png = f"sweep_{name}_{axis.replace('.', '_')}.png"
            figure = figures.plot_sweep_axis(mine, baselines, out / png)
            rows = []
            for x in sorted({x for c in mine for x in c.x}):
                cells = []
                for c in mine:
                    j = c.x.index(x) if x in c.x else -1
                    cells.append(f"{c.median[j]:.2f} [{c.q1[j]:.2f}, {c.q3[j]:.2f}] ({c.n[j]})" if j >= 0 else "-")
                rows.append((f"{x:g}", cells))
            axes.append({"name": axis, "figure": figure, "columns": [f"{c.scenario} {c.mode}" for c in mine], "rows": rows})
        sections.append({"name": name, "n_runs": sum(1 for s in swept["sweep"] if s == name), "axes": axes})
    return sections


def render(context: dict[str, Any]) -> str:
    return html.render(TEMPLATES, "report.html", context)


def _distinct(runs: dict[str, list[Any]], column: str) -> str:
    values = sorted({str(v) for v in runs.get(column, []) if v is not None})
    return ", ".join(values) or "-"


def provenance(every_run: dict[str, list[Any]], command: str) -> dict[str, str]:
    """What made the page (coop-sim's version and revision, the date, the command) and what made the runs."""
    return {
        "version": __version__,
        "revision": revision(),
        "date": datetime.datetime.now(datetime.UTC).strftime("%Y-%m-%d %H:%M UTC"),
        "command": command,
        "run_versions": _distinct(every_run, "coop_sim_version"),
        "run_revisions": _distinct(every_run, "git_revision"),
        "sumo_versions": _distinct(every_run, "sumo_version"),
    }


def write_report(dataset: Path, command: str | None = None) -> Path:
    """The report of ``dataset``; ``command``: how it was asked for (shown on the page)."""
    every_run = load_runs(dataset)
    runs, swept = split_sweeps(every_run)  # the sweeps' runs have their own section (curves against the axes)
    out = dataset / "report"
    out.mkdir(parents=True, exist_ok=True)
    statuses = every_run["status"]
    errors = every_run.get("error") or [""] * len(statuses)
    timing = None
    if (dataset / "sweep.parquet").exists():
        timing = figures.plot_sweep(parquet_io.read_columns(dataset / "sweep.parquet"), out / "sweep.png")
    distributions = figures.plot_distributions(runs, out / "peak_decel.png") if runs["status"] else None
    context = {
        "provenance": provenance(every_run, command or f"coop-sim report {dataset}"),
        "dataset": str(dataset),
        "n_runs": len(statuses),
        "n_failed": sum(1 for s in statuses if s != "ok"),
        "bootstrap": BOOTSTRAP,
        "bootstrap_seed": BOOTSTRAP_SEED,
        "colours": {m: COLOURS[m] for m in MODES},
        "paper": _paper(runs),
        "paired": _paired(runs, out),
        "distributions": distributions,
        "aligned": _aligned(dataset, runs, out),
        "timing": timing,
        "sweeps": _sweeps(swept, out) if swept["status"] else [],
        "failed": [
            f"{every_run['scenario'][i]} {every_run['mode'][i]} seed {every_run['seed'][i]}: {errors[i]}"
            for i, s in enumerate(statuses)
            if s != "ok"
        ],
        "runs": run_rows(dataset, every_run),
    }
    page = out / "index.html"
    atomic.write_text(page, render(context))
    return page
