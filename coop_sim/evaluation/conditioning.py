"""Conditioning on the ego, exercised: P(cut-in | what the ego does) before the manoeuvre, and what follows.

In ``s4_gap_dependent`` a car behind a slow truck changes into the ego's lane only once its gaps
there (the ego's included) are at least 1 s. The prediction evaluates the car's gap with the ego in
the lane of each of its alternatives; ``vehicles.parquet`` records the car's probability of the
change under each (``p_left_if_keep``, ``p_left_if_left``). This reader takes the family's runs
(the nominal scenario and its variants) in ``reactive`` (SUMO's driver) and ``automated`` from a
batch dataset and tabulates,
before the car's ``cut_in_start``, the mean of both probabilities over the first 3 s, and the
outcome: when the car cut in, the ego's first lane change, its peak braking.

    python -m coop_sim.evaluation.docs conditioning --dataset results/eval --out docs/CONDITIONING.md   (make eval-conditioning)
"""

from __future__ import annotations

import math
from typing import Any

from coop_sim.contracts.columns import Mode
from coop_sim.evaluation.dataset import Dataset, first_event_t, mean_cut_in_probabilities
from coop_sim.evaluation.tables import median_iqr

FAMILY = "s4_gap_dependent"
ACTOR = "car"
EARLY_S = 3.0
BLOCK = "conditioning"


def measures(ds: Dataset, s: dict[str, Any]) -> dict[str, Any]:
    """One run: the car's probabilities of the change before its cut-in, and the outcome."""
    veh = ds.table("vehicles", s, ["t_s", "vehicle_id", "p_left_if_keep", "p_left_if_left"])
    ev = ds.table("events", s, ["t_s", "kind", "vehicle_id"])
    cut = first_event_t(ev, "cut_in_start", ACTOR)
    until = min(EARLY_S, cut) if math.isfinite(cut) else EARLY_S
    keep, left = mean_cut_in_probabilities(veh, ACTOR, lambda t: t <= until)
    return {"mode": s["mode"], "seed": s["seed"], "p_keep": keep, "p_left": left, "cut_in_t_s": cut, "lane_change_t_s": s["first_lane_change_t_s"],
            "peak_decel_mps2": s["peak_decel_mps2"], "collisions": s["collisions"]}  # fmt: skip


def table(rows: list[dict[str, Any]]) -> str:
    out = [
        f"| mode | runs | P(cut-in \\| ego keeps its lane), first {EARLY_S:g} s | P(cut-in \\| ego moves left), first {EARLY_S:g} s | "
        "car's cut-in start (s) | runs with a cut-in | ego's first lane change (s) | peak braking (m/s^2) | collisions |",
        "| --- | --- | --- | --- | --- | --- | --- | --- | --- |",
    ]
    for mode in (Mode.REACTIVE, Mode.AUTOMATED):
        rs = [r for r in rows if r["mode"] == mode]
        if not rs:
            continue
        out.append(
            f"| {mode} | {len(rs)} | {median_iqr([r['p_keep'] for r in rs])} | {median_iqr([r['p_left'] for r in rs])} | {median_iqr([r['cut_in_t_s'] for r in rs])} | "
            f"{sum(1 for r in rs if math.isfinite(r['cut_in_t_s']))}/{len(rs)} | {median_iqr([r['lane_change_t_s'] for r in rs])} | "
            f"{median_iqr([r['peak_decel_mps2'] for r in rs])} | {sum(r['collisions'] for r in rs)} |"
        )
    return "\n".join(out)


def markdown(ds: Dataset) -> str:
    return table([measures(ds, r) for r in ds.select(scenario=FAMILY, modes=["reactive", "automated"])])
