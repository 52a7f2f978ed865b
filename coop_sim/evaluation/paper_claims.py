"""The paper's scenarios, measured: what each family of variants shows against the paper's claims.

The paper gives no numeric table; it tells what happens in each scenario. This reader takes each
family (the nominal scenario and its 20 variants) in every mode from a batch dataset, and the
virtual participants' runs by style (the sweep ``sweeps/evaluations/driver_styles.toml``), and
tabulates (:mod:`coop_sim.evaluation.claims_tables`): (a) the claims per family and mode, (b) the
same per style, (c) peak braking beside the kinematic need, (d) our minimum TTC against SUMO's SSM
device, (e) the braking imposed on other vehicles; then issue 23's numeric "Done when" lines as
measured (:mod:`coop_sim.evaluation.claims_checks`, with a scan of the dataset for NaN and
infinities), and the false injections of ``sweeps/evaluations/false_injections_*.toml`` against
the same seeds' plain runs.

    python -m coop_sim.evaluation.docs claims --dataset results/eval --out docs/PAPER_CLAIMS.md   (make eval-claims)
"""

from __future__ import annotations

import tomllib
from dataclasses import dataclass
from typing import Any

from coop_sim.contracts.columns import MODES, Mode
from coop_sim.evaluation import claims_checks
from coop_sim.evaluation.claims_runs import measures, non_finite
from coop_sim.evaluation.claims_tables import (
    NOT_RECORDED,
    Row,
    claims_table,
    imposed_table,
    need_table,
    num,
    paired_table,
    rule,
    ssm_table,
)
from coop_sim.evaluation.dataset import Dataset
from coop_sim.evaluation.tables import median_iqr

BLOCK = "paper_claims"
FAMILIES = ("s1_truck_overtake", "s2_sports_car", "s3_ramp_merge")

#: family -> the paper's claim
CLAIMS = {
    "s1_truck_overtake": "the system predicts the cut-in itself and moves left (or adapts) before it",
    "s2_sports_car": "with the driver's injection the ego is already moving left when the sports car starts, and need not brake",
    "s3_ramp_merge": "without the human the ego brakes hard when the van cuts in; with the human it slows down smoothly in advance",
}

#: The virtual participants' sweep (sweeps/evaluations/), its style column and the styles' order.
STYLES_SWEEP = "driver_styles"
STYLE_COLUMN = "param_driver_style"
STYLES = ("early", "late", "never", "wrong_vehicle", "twice")

#: False injections: the driver says a vehicle that never changes lanes will (family, vehicle).
FALSE_INJECTIONS = (("s1_truck_overtake", "truck"), ("s2_sports_car", "truck"), ("s3_ramp_merge", "blocker"))
FALSE_INJECTION_AT_S = (1.0, 3.0)
#: The sweeps whose runs are the false injections (sweeps/evaluations/).
FALSE_INJECTION_SWEEPS = ("false_injections_truck", "false_injections_blocker")


@dataclass(frozen=True, slots=True)
class ClaimRuns:
    """The claims' runs, each row a summary with ``family``, ``group`` and the run's measures."""

    families: list[Row]  # the batch's own runs, group = mode
    styles: list[Row]  # the styles sweep's cooperative runs, group = style
    style_base: list[Row]  # the styles sweep's automated baseline (group "automated")
    false: list[Row]  # the false injections, with ``false_injection`` = (vehicle, at_s)

    def every_run(self) -> list[Row]:
        return [*self.families, *self.styles, *self.style_base, *self.false]


def _false_injection(row: Row) -> tuple[str, float]:
    """(vehicle, time) of a false-injection run's one scripted injection (its point's TOML value)."""
    (injection,) = tomllib.loads(f"v = {row['param_injections']}")["v"]
    return str(injection["vehicle"]), float(injection["at_s"])


def _row(ds: Dataset, r: Row, family: str, group: str, **extra: Any) -> Row:
    fires = family == "s1_truck_overtake" and r["mode"] == Mode.AUTOMATED
    return {**r, "family": family, "group": group, **extra, **measures(ds, r, fires=fires)}


def rows_of(ds: Dataset) -> ClaimRuns:
    families = [_row(ds, r, r["scenario"], r["mode"]) for r in ds.select(modes=MODES) if r["scenario"] in FAMILIES]
    swept = [r for r in ds.select(sweep=STYLES_SWEEP) if r["sweep_scenario"] in FAMILIES]
    styles = [_row(ds, r, r["sweep_scenario"], str(r.get(STYLE_COLUMN))) for r in swept if r["mode"] == Mode.COOPERATIVE]
    base = [_row(ds, r, r["sweep_scenario"], Mode.AUTOMATED) for r in swept if r["mode"] == Mode.AUTOMATED]
    false = [
        _row(ds, r, r["sweep_scenario"], "false injection", false_injection=_false_injection(r))
        for sweep in FALSE_INJECTION_SWEEPS
        for r in ds.select(sweep=sweep, modes=["automated"])
    ]
    return ClaimRuns(families, styles, base, false)


def false_injection_table(false: list[Row], families: list[Row]) -> str:
    header = (
        "| family | vehicle | at (s) | runs | peak braking (m/s^2), median [IQR] | without | extra peak braking, max (m/s^2) | "
        "mean speed lost, median (m/s) | collisions |"
    )
    out = [header, rule(header)]
    base = {(r["family"], r["seed"]): r for r in families if r["mode"] == Mode.AUTOMATED}
    for family, vehicle in FALSE_INJECTIONS:
        for at in FALSE_INJECTION_AT_S:
            rs = [r for r in false if r["family"] == family and tuple(r["false_injection"]) == (vehicle, at)]
            matched = [(r, base[(family, r["seed"])]) for r in rs if (family, r["seed"]) in base]
            if not matched:
                continue
            extra = [num(r["peak_decel_mps2"]) - num(b["peak_decel_mps2"]) for r, b in matched]
            lost = [num(b["mean_speed_mps"]) - num(r["mean_speed_mps"]) for r, b in matched]
            out.append(
                f"| {family} | {vehicle} | {at:g} | {len(matched)} | {median_iqr([r['peak_decel_mps2'] for r, _ in matched], show_n=True)} | "
                f"{median_iqr([b['peak_decel_mps2'] for _, b in matched], show_n=True)} | {max(extra):.2f} | "
                f"{median_iqr(lost, show_n=True)} | {sum(int(r['collisions'] or 0) for r, _ in matched)} |"
            )
    return "\n".join(out)


def tables(runs: ClaimRuns, non_finite_values: tuple[int, int] | None) -> str:
    """Every table of the doc's block, with its heading, from the claims' runs."""
    fams, modes = list(FAMILIES), list(MODES)
    styles = [s for s in STYLES if any(r["group"] == s for r in runs.styles)]
    styles += sorted({r["group"] for r in runs.styles} - set(styles))
    auto = [r for r in runs.families if r["mode"] == Mode.AUTOMATED]
    sections = [
        "**The claims (the paper).** " + " ".join(f"{f}: {c}." for f, c in CLAIMS.items()),
        "**(a) The claims per family and mode** (the family's own runs: the nominal scenario and 20 variants):",
        claims_table(runs.families, fams, modes),
        "Paired per seed with the automated run:",
        paired_table([r for r in runs.families if r["mode"] != Mode.AUTOMATED], auto, fams, [m for m in modes if m != Mode.AUTOMATED]),
        "**(b) The same with virtual participants, by style** (cooperative, the styles sweep):",
    ]
    if runs.styles:
        sections += [
            claims_table(runs.styles, fams, styles),
            "Paired per seed with the automated run of the same scenario and seed:",
            paired_table(runs.styles, runs.style_base or auto, fams, styles),
        ]
    else:
        sections.append(f"{NOT_RECORDED}: the dataset has no runs of the sweep {STYLES_SWEEP}.")
    sections += [
        "**(c) Peak braking beside the kinematic need** (the least constant deceleration that restores the safe gap from the cut-in's start):",
        need_table(runs.families, fams, modes),
        "**(d) Minimum TTC and maximum DRAC, ours against SUMO's SSM device** (per run, then over the family):",
        ssm_table(runs.families, fams, modes),
        "**(e) Braking imposed on other vehicles:**",
        imposed_table(runs.families, fams, modes),
        '**Issue 23\'s numeric "Done when" lines, as measured** (every paper run of the dataset for the last two lines):',
        claims_checks.table(runs.families, runs.styles, runs.every_run(), non_finite_values),
    ]
    sections.append(
        "**False injections** (automated, a scripted injection on a vehicle that never changes lanes), paired with the run without it:"
    )
    if runs.false:
        sections.append(false_injection_table(runs.false, runs.families))
    else:
        sections.append(f"not in this dataset: it has no runs of the sweeps {', '.join(FALSE_INJECTION_SWEEPS)}.")
    return "\n\n".join(sections)


def markdown(ds: Dataset) -> str:
    return tables(rows_of(ds), non_finite(ds.root))
