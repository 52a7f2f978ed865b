"""Outcomes per virtual-participant style: the cooperative families against the automated baseline.

Reads the runs of the styles sweep (``sweeps/evaluations/driver_styles.toml``: every paper family,
nominal and 20 variants, in ``cooperative`` mode once per ``driver.style``, and ``automated``
once as the baseline; ``make eval-cooperative``) and tabulates, per family and style: how many
runs had a selection and a cut-in, how many selections named the vehicle that cut in
(``selected_cut_in_vehicle``: only those count for the paper's claim), how long before the cut-in
the first injection came, peak braking, and the paired comparison with the automated run of the
same seed.

    coop-sim sweep sweeps/evaluations/driver_styles.toml --out results/eval --jobs 2
    python -m coop_sim.evaluation.docs styles --dataset results/eval --out docs/COOPERATIVE_RESULTS.md
"""

from __future__ import annotations

import math
from typing import Any

from coop_sim.contracts.columns import Mode
from coop_sim.evaluation.dataset import Dataset
from coop_sim.evaluation.tables import median_iqr

SWEEP = "driver_styles"
BLOCK = "eval_styles"
STYLE_COLUMN = "param_driver_style"
STYLES = ("early", "late", "never", "wrong_vehicle", "twice")


def _number(x: Any) -> float:
    return float(x) if x is not None and math.isfinite(float(x)) else math.nan


def rows_of(ds: Dataset) -> list[dict[str, Any]]:
    """The styles sweep's finished runs."""
    return ds.select(sweep=SWEEP)


def _half_or_better(coop: list[dict[str, Any]], auto: dict[int, float]) -> str:
    """Paired seeds where cooperative braking is at most half of automated (of the seeds whose
    automated peak is at least 1 m/s^2: below it there is nothing to halve)."""
    pairs = [(_number(r["peak_decel_mps2"]), auto[r["seed"]]) for r in coop if r["seed"] in auto and auto[r["seed"]] >= 1.0]
    return f"{sum(c <= 0.5 * a for c, a in pairs)}/{len(pairs)}" if pairs else "-"


def table(rows: list[dict[str, Any]]) -> str:
    out = [
        "| family | driver | runs | a selection and a cut-in | the selection named the cut-in vehicle | first injection before the cut-in (s) | "
        "peak decel (m/s^2) | <= half of automated (paired, automated >= 1 m/s^2) | lane change - cut-in (s) | collisions | fallbacks |",
        "| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |",
    ]
    families = sorted({r["sweep_scenario"] for r in rows})
    styles = [s for s in STYLES if any(r.get(STYLE_COLUMN) == s for r in rows)]
    for fam in families:
        base = [r for r in rows if r["sweep_scenario"] == fam and r["sweep_point"] == -1 and r["mode"] == Mode.AUTOMATED]
        auto = {r["seed"]: _number(r["peak_decel_mps2"]) for r in base}
        groups = [("automated (no driver)", base)]
        groups += [
            (s, [r for r in rows if r["sweep_scenario"] == fam and r.get(STYLE_COLUMN) == s and r["mode"] == Mode.COOPERATIVE])
            for s in styles
        ]
        for label, rs in groups:
            if not rs:
                continue
            coop = label != groups[0][0]
            selected = [r["selected_cut_in_vehicle"] for r in rs]
            pressed = sum(s is not None for s in selected)
            out.append(
                f"| {fam} | {label} | {len(rs)} | {f'{pressed}/{len(rs)}' if coop else '-'} | "
                f"{f'{sum(s is True for s in selected)}/{len(rs)}' if coop else '-'} | "
                f"{median_iqr([_number(r['injection_lead_s']) for r in rs]) if coop else '-'} | "
                f"{median_iqr([_number(r['peak_decel_mps2']) for r in rs])} | {_half_or_better(rs, auto) if coop else '-'} | "
                f"{median_iqr([_number(r['lane_change_minus_cut_in_s']) for r in rs])} | "
                f"{sum(int(r['collisions'] or 0) for r in rs)} | {sum(int(r['planner_fallbacks'] or 0) for r in rs)} |"
            )
    return "\n".join(out)


def markdown(ds: Dataset, modes: list[str] | None = None) -> str:
    return table(rows_of(ds))
