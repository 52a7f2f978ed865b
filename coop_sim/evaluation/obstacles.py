"""The obstacle family: collisions where the physics decides, per scenario and mode.

Reads the obstacle families' runs of a batch dataset (``make eval-obstacles``: o1-o3 in every mode,
21 seeds each). Per run: whether the ego ran into something (a collision whose first vehicle is the
ego), whether something ran into the ego (SUMO's driver behind it), and whether the scene was
*avoidable*: braking at the physical limit (9 m/s^2) from the start stops short of the obstacle,
or SUMO's own driver (the run's ``reactive`` twin) came through without a collision. Beside them
the planner's fallbacks and emergency ticks, and the ego's peak braking.

    python -m coop_sim.evaluation.docs obstacles --dataset results/eval --out docs/OBSTACLES.md   (make eval-obstacles)
"""

from __future__ import annotations

from typing import Any

from coop_sim.contracts.columns import MODES, Mode
from coop_sim.evaluation.dataset import Dataset
from coop_sim.evaluation.tables import median_iqr

FAMILIES = ("o1_stopped_car", "o2_broken_truck", "o3_queue_tail")
BLOCK = "obstacles"


def measures(ds: Dataset, row: dict[str, Any]) -> dict[str, Any]:
    """One run: who hit whom, the planner's fallbacks and emergency ticks."""
    ev = ds.table("events", row, ["kind", "vehicle_id", "other_vehicle_id", "detail"])
    kinds = list(zip(ev["kind"], ev["vehicle_id"], ev["other_vehicle_id"], ev["detail"], strict=True))
    return {
        "family": row["scenario"], "mode": row["mode"], "seed": int(row["seed"]),
        "ego_hit": sum(1 for k, v, _, _ in kinds if k == "collision" and v == "ego"),
        "hit_ego": sum(1 for k, v, o, _ in kinds if k == "collision" and v != "ego" and o == "ego"),
        "collisions": int(row["collisions"]),
        "fallbacks": sum(1 for k, _, _, _ in kinds if k == "planner_fallback"),
        "emergency": sum(1 for k, _, _, d in kinds if k == "planner_fallback" and d and d.endswith("emergency braking")),
        "peak": row["peak_decel_mps2"],
    }  # fmt: skip


def table(rows: list[dict[str, Any]]) -> str:
    reactive_ok = {(r["family"], r["seed"]) for r in rows if r["mode"] == Mode.REACTIVE and r["collisions"] == 0}
    out = [
        "| family | mode | runs | runs in which the ego hit something | of them where SUMO's driver came through | runs in which something hit the ego | "
        "runs with a planner fallback | with an emergency tick | ego's peak braking (m/s^2) |",
        "| --- | --- | --- | --- | --- | --- | --- | --- | --- |",
    ]
    for family in FAMILIES:
        for mode in MODES:
            rs = [r for r in rows if r["family"] == family and r["mode"] == mode]
            if not rs:
                continue
            hit = [r for r in rs if r["ego_hit"]]
            avoidable = [r["seed"] for r in hit if (family, r["seed"]) in reactive_ok]
            out.append(
                f"| {family} | {mode} | {len(rs)} | {len(hit)} | {len(avoidable)}{f' (seeds {avoidable})' if avoidable else ''} | "
                f"{sum(1 for r in rs if r['hit_ego'])} | {sum(1 for r in rs if r['fallbacks'])} | {sum(1 for r in rs if r['emergency'])} | "
                f"{median_iqr([r['peak'] for r in rs])} |"
            )
    return "\n".join(out)


def markdown(ds: Dataset) -> str:
    rows = [measures(ds, row) for family in FAMILIES for row in ds.select(scenario=family, modes=MODES)]
    if not rows:
        return "No obstacle runs in the dataset (`make eval-obstacles` makes them)."
    return table(rows)
