"""Actors that drive: when the paper's cut-ins happen once SUMO's lane-change model decides them,
and how the prediction's conditioning on the ego shows before them.

Reads the families' runs of a batch dataset (``make eval-families``: s1-s3 in every mode, 21
seeds each). Per run, from its tables: when the actor's cut-in starts (its own model's lane change) and where the ego is
then (the actor's centre ahead of the ego's, or behind it); the prediction's probability of that
change under each ego alternative, ``p_left_if_keep`` and ``p_left_if_left`` of ``vehicles.parquet``,
averaged over the tracked steps of the ``WINDOW_S`` before the cut-in starts (the whole run
without one); and what the run did to others (emergency braking episodes, the strongest braking
of a follower of the ego).

    python -m coop_sim.evaluation.docs actors --dataset results/eval --out docs/ACTORS.md   (make eval-actors)
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from coop_sim.contracts.columns import MODES
from coop_sim.evaluation.dataset import Dataset, first_event_t, mean_cut_in_probabilities
from coop_sim.evaluation.tables import median_iqr

#: family -> the actor whose change to the left is its cut-in
FAMILIES = {"s1_truck_overtake": "car", "s2_sports_car": "sports_car", "s3_ramp_merge": "van"}
#: The conditioning is read over this long before the cut-in starts (s).
WINDOW_S = 3.0
#: A difference of the two probabilities that counts as conditioning at work.
CONDITIONING_DIFFERENCE = 0.2
BLOCK = "actors"


def measures(ds: Dataset, row: dict[str, Any]) -> dict[str, Any]:
    """One run: the actor's cut-in, where the ego was then, the conditioning before it, harm to others."""
    family = row["scenario"]
    actor = FAMILIES[family]
    veh = ds.table("vehicles", row, ["t_s", "vehicle_id", "s_m", "p_left_if_keep", "p_left_if_left"])
    ev = ds.table("events", row, ["t_s", "kind", "vehicle_id"])
    ego = ds.table("ego", row, ["t_s", "s_m"])
    cut = first_event_t(ev, "cut_in_start", actor)
    until = cut if math.isfinite(cut) else math.inf
    p_keep, p_left = mean_cut_in_probabilities(veh, actor, lambda t: until - WINDOW_S <= t < until)
    ahead = math.nan
    if math.isfinite(cut):
        ego_s = next(sm for t, sm in zip(ego["t_s"], ego["s_m"], strict=True) if t >= cut - 1e-9)
        ahead = (
            next(sm for t, v, sm in zip(veh["t_s"], veh["vehicle_id"], veh["s_m"], strict=True) if v == actor and t >= cut - 1e-9) - ego_s
        )
    return {
        "family": family, "mode": row["mode"], "seed": int(row["seed"]), "cut_in_t_s": cut, "ahead_m": ahead,
        "p_keep": p_keep, "p_left": p_left,
        "peak": row["peak_decel_mps2"], "hard": row["emergency_brakings"], "imposed": row["max_imposed_decel_mps2"],
    }  # fmt: skip


def table(rows: list[dict[str, Any]]) -> str:
    out = [
        f"| family | mode | runs | cut-in start (s) | cut-ins ahead of the ego / behind it / none | P(cut-in \\| ego keeps its lane), {WINDOW_S:g} s before | "
        f"P(cut-in \\| ego moves left), {WINDOW_S:g} s before | difference (left - keep) | runs differing by >= {CONDITIONING_DIFFERENCE:g} | "
        "ego's peak braking (m/s^2) | others' emergency brakings | strongest braking of a follower of the ego, max (m/s^2) |",
        "| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |",
    ]
    for family in FAMILIES:
        for mode in MODES:
            rs = [r for r in rows if r["family"] == family and r["mode"] == mode]
            if not rs:
                continue
            ahead = sum(1 for r in rs if r["ahead_m"] > 0)
            behind = sum(1 for r in rs if r["ahead_m"] <= 0)
            diffs = [r["p_left"] - r["p_keep"] for r in rs]
            differing = sum(1 for d in diffs if math.isfinite(d) and abs(d) >= CONDITIONING_DIFFERENCE)
            imposed = [r["imposed"] for r in rs if r["imposed"] is not None and math.isfinite(r["imposed"])]
            out.append(
                f"| {family} | {mode} | {len(rs)} | {median_iqr([r['cut_in_t_s'] for r in rs])} | {ahead} / {behind} / {len(rs) - ahead - behind} | "
                f"{median_iqr([r['p_keep'] for r in rs])} | {median_iqr([r['p_left'] for r in rs])} | {median_iqr(diffs)} | {differing}/{len(rs)} | "
                f"{median_iqr([r['peak'] for r in rs])} | {sum(r['hard'] for r in rs)} | {max(imposed) if imposed else 0.0:.2f} |"
            )
    return "\n".join(out)


def reading(rows: list[dict[str, Any]]) -> str:
    """The figures the doc's reading quotes, from the same rows as the table: per family and mode
    the median difference of the two probabilities and the runs differing by the threshold."""
    lines = []
    for family in FAMILIES:
        for mode in MODES:
            rs = [r for r in rows if r["family"] == family and r["mode"] == mode]
            diffs = [r["p_left"] - r["p_keep"] for r in rs]
            finite = [d for d in diffs if math.isfinite(d)]
            if not rs or not finite:
                continue
            differing = sum(1 for d in finite if abs(d) >= CONDITIONING_DIFFERENCE)
            lines.append(
                f"- {family} {mode}: median difference {float(np.median(finite)):.2f}, "
                f"{differing} of {len(rs)} at {CONDITIONING_DIFFERENCE:g} or more"
            )
    return "\n".join(lines)


def markdown(ds: Dataset) -> str:
    rows = [measures(ds, r) for r in ds.select(modes=list(MODES)) if r["scenario"] in FAMILIES]
    return table(rows) + "\n\nThe conditioning, as the reading below quotes it:\n\n" + reading(rows)
