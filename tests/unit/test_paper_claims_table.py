"""The paper-claims table counts what its columns say, from the per-run rows (no simulation)."""

from __future__ import annotations

import math

from coop_sim.evaluation.paper_claims import table


def row(seed: int, mode: str, *, lc_minus_cut: float, braking_before: float, decided: bool, peak: float = 0.2) -> dict:
    return {
        "family": "s1_truck_overtake", "mode": mode, "seed": seed, "false_injection": None, "peak_decel_mps2": peak,
        "braking_before_cut_in_mps2": braking_before, "lane_change_minus_cut_in_s": lc_minus_cut, "indicator_before_cut_in": decided,
        "peak_t_minus_cut_in_s": 1.0, "collisions": 0, "mean_speed_mps": 30.0,
    }  # fmt: skip


def test_the_row_counts_lane_changes_decisions_and_gentle_runs_separately() -> None:
    rows = [
        row(0, "automated", lc_minus_cut=-1.0, braking_before=0.1, decided=True),
        row(1, "automated", lc_minus_cut=0.3, braking_before=0.31, decided=True),  # decided before, moved after
        row(2, "automated", lc_minus_cut=math.nan, braking_before=0.0, decided=False),  # never changed lanes
    ]
    line = next(x for x in table(rows).splitlines() if x.startswith("| s1_truck_overtake"))
    cells = [c.strip() for c in line.strip("|").split("|")]
    assert cells[3] == "3" and cells[6] == "0.31"
    assert cells[7:10] == ["2/3", "2/3", "1/3"], cells
