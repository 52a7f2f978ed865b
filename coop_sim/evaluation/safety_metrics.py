"""Our safety measures against SUMO's SSM device on the same runs, and the braking imposed on others.

Reads the families' runs (s1-s3, every mode; the nominal scenario and the first ``SEEDS - 1``
variants) of a batch made with ``--sumo-output ssm`` (``make eval-families``): SUMO's SSM device on
the ego logs every encounter (``coop_sim.sim.sumo_files.SSM_THRESHOLDS``). Per run: our
minimum TTC and maximum DRAC (the summary) beside SUMO's over the steps in which its ego follows a
foe (:func:`coop_sim.results.sumo_ssm.follower_steps`), the steps where both name the same leader
and the largest difference of TTC and DRAC on them (SUMO stamps a step with its start: our step k
is SUMO's k - 1), and what the run did to other vehicles: the strongest braking of a follower of
the ego (``max_imposed_decel_mps2``) and every episode of braking beyond a vehicle's type
``decel`` (``emergency_braking`` events: who, how hard, for whom).

    python -m coop_sim.evaluation.docs safety --dataset results/eval --out docs/SAFETY_METRICS.md   (make eval-safety)
"""

from __future__ import annotations

import math
from typing import Any

from coop_sim.contracts.columns import MODES
from coop_sim.evaluation.claims_runs import SSM_FILE
from coop_sim.evaluation.dataset import Dataset
from coop_sim.results import sumo_ssm

FAMILIES = ("s1_truck_overtake", "s2_sports_car", "s3_ramp_merge")
BLOCK = "safety_metrics"
#: The table's runs per family and mode: seeds 0 .. SEEDS - 1 (one row each).
SEEDS = 5


def measures(ds: Dataset, row: dict[str, Any]) -> dict[str, Any]:
    """One run: our measures, SUMO's, their agreement where both see the same leader, harm to others."""
    ssm = ds.sumo_file(row, SSM_FILE)
    steps = sumo_ssm.follower_steps(ssm) if ssm.exists() else []
    dt = float(ds.metadata("ego", row).get("coop_sim.step_length_s", 0.1))
    ego = ds.table("ego", row, ["step", "leader_id", "ttc_s", "drac_mps2"])
    ev = ds.table("events", row, ["kind", "vehicle_id", "decel_mps2", "other_vehicle_id"])
    ours = {k: (lead, t, d) for k, lead, t, d in zip(ego["step"], ego["leader_id"], ego["ttc_s"], ego["drac_mps2"], strict=True)}
    same = [(ours[k], st) for st in steps if (k := round(st.t_s / dt) + 1) in ours and ours[k][0] == st.foe]
    d_ttc = [abs(o[1] - st.ttc_s) for o, st in same if o[1] is not None and st.ttc_s is not None]
    d_drac = [abs(o[2] - st.drac_mps2) for o, st in same if o[2] is not None and st.drac_mps2 is not None]
    hard = [
        f"{v} {d:.1f} for {o or '-'}"
        for k, v, d, o in zip(ev["kind"], ev["vehicle_id"], ev["decel_mps2"], ev["other_vehicle_id"], strict=True)
        if k == "emergency_braking"
    ]
    return {
        "family": row["scenario"], "mode": row["mode"], "seed": int(row["seed"]), "ssm": ssm.exists(),
        "ttc": row["min_ttc_s"], "sumo_ttc": min((st.ttc_s for st in steps if st.ttc_s is not None), default=math.nan),
        "drac": row["max_drac_mps2"], "sumo_drac": max((st.drac_mps2 for st in steps if st.drac_mps2 is not None), default=math.nan),
        "same_steps": len(same), "d_ttc": max(d_ttc, default=math.nan), "d_drac": max(d_drac, default=math.nan),
        "imposed": row["max_imposed_decel_mps2"], "imposed_by": row["max_imposed_vehicle_id"], "hard": hard,
        "peak": row["peak_decel_mps2"],
    }  # fmt: skip


def _f(x: float | None, fmt: str = ".2f") -> str:
    return "-" if x is None or not math.isfinite(x) else format(x, fmt)


def table(rows: list[dict[str, Any]]) -> str:
    out = [
        "| family | mode | seed | min TTC (s) ours | SUMO's | max DRAC (m/s^2) ours | SUMO's | steps with the same leader | "
        "largest TTC difference there (s) | largest DRAC difference there (m/s^2) | ego's peak braking (m/s^2) | "
        "strongest braking of a follower of the ego (m/s^2) | others braking beyond their decel (m/s^2, for whom) |",
        "| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |",
    ]
    for r in sorted(rows, key=lambda r: (FAMILIES.index(r["family"]), MODES.index(r["mode"]), r["seed"])):
        imposed = f"{_f(r['imposed'])} ({r['imposed_by']})" if r["imposed_by"] else "-"
        sumo = (_f(r["sumo_ttc"]), _f(r["sumo_drac"])) if r["ssm"] else ("no SSM output", "no SSM output")
        out.append(
            f"| {r['family']} | {r['mode']} | {r['seed']} | {_f(r['ttc'])} | {sumo[0]} | {_f(r['drac'])} | {sumo[1]} | "
            f"{r['same_steps']} | {_f(r['d_ttc'], '.3f')} | {_f(r['d_drac'], '.3f')} | {_f(r['peak'])} | {imposed} | "
            f"{'; '.join(r['hard']) or 'none'} |"
        )
    return "\n".join(out)


def markdown(ds: Dataset) -> str:
    return table([measures(ds, r) for r in ds.select(modes=list(MODES)) if r["scenario"] in FAMILIES and int(r["seed"]) < SEEDS])
