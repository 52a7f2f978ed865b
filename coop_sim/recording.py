"""In-memory recording of a run (pure Python): ego and vehicle time series and events.

Columns carry their unit in the name (``speed_mps``); :mod:`coop_sim.parquet_io` writes them.
"""

from __future__ import annotations

import math
from typing import Any

from coop_sim.ssm import leader_of
from coop_sim.types import Event, WorldSnapshot

EGO_COLUMNS = (
    "t_s", "x_m", "y_m", "yaw_rad", "s_m", "d_m", "lane", "speed_mps", "accel_mps2",
    "indicator_left", "indicator_right", "brake_light",
    "leader_id", "gap_m", "ttc_s", "thw_s", "drac_mps2",
    "behaviour", "plan_status", "solve_time_ms",
)  # fmt: skip
VEHICLE_COLUMNS = (
    "t_s", "vehicle_id", "vtype", "x_m", "y_m", "yaw_rad", "s_m", "d_m", "lane", "speed_mps", "accel_mps2",
    "length_m", "indicator_left", "indicator_right", "brake_light",
    "p_change_left", "p_change_right", "injected",
)  # fmt: skip
EVENT_COLUMNS = ("t_s", "kind", "vehicle_id", "detail")

#: Arrow type of each column that is not float64 ("str", "int", "bool").
COLUMN_KINDS: dict[str, str] = {
    "vehicle_id": "str", "vtype": "str", "leader_id": "str", "behaviour": "str", "plan_status": "str",
    "kind": "str", "detail": "str", "lane": "int",
    "indicator_left": "bool", "indicator_right": "bool", "brake_light": "bool", "injected": "bool",
}  # fmt: skip


class RunRecorder:
    """Observer that keeps every step of a run in column lists."""

    def __init__(self, lane_width_m: float) -> None:
        self.lane_width_m = lane_width_m
        self.ego: dict[str, list[Any]] = {c: [] for c in EGO_COLUMNS}
        self.vehicles: dict[str, list[Any]] = {c: [] for c in VEHICLE_COLUMNS}
        self.events: dict[str, list[Any]] = {c: [] for c in EVENT_COLUMNS}

    def on_event(self, event: Event) -> None:
        self.events["t_s"].append(event.t_s)
        self.events["kind"].append(event.kind)
        self.events["vehicle_id"].append(event.vehicle_id)
        self.events["detail"].append(event.detail)

    def on_step(self, snapshot: WorldSnapshot, controller_record: dict[str, Any], vehicle_extra: dict[str, dict[str, Any]]) -> None:
        ego = snapshot.ego
        t = snapshot.t_s
        if ego is not None:
            lead = leader_of(ego, snapshot.others, self.lane_width_m)
            row = {
                "t_s": t, "x_m": ego.x_m, "y_m": ego.y_m, "yaw_rad": ego.yaw_rad, "s_m": ego.s_m, "d_m": ego.d_m,
                "lane": ego.lane, "speed_mps": ego.speed_mps, "accel_mps2": ego.accel_mps2,
                "indicator_left": ego.signals.indicator_left, "indicator_right": ego.signals.indicator_right,
                "brake_light": ego.signals.brake_light,
                "leader_id": lead.leader_id if lead else None,
                "gap_m": lead.gap_m if lead else math.nan,
                "ttc_s": lead.ttc_s if lead else math.inf,
                "thw_s": lead.thw_s if lead else math.inf,
                "drac_mps2": lead.drac_mps2 if lead else 0.0,
                "behaviour": None, "plan_status": None, "solve_time_ms": None,
            }  # fmt: skip
            row.update(controller_record)
            for c in EGO_COLUMNS:
                self.ego[c].append(row[c])
        cols = self.vehicles
        for v in snapshot.others:
            extra = vehicle_extra.get(v.vehicle_id, {})
            cols["t_s"].append(t)
            cols["vehicle_id"].append(v.vehicle_id)
            cols["vtype"].append(v.vtype)
            cols["x_m"].append(v.x_m)
            cols["y_m"].append(v.y_m)
            cols["yaw_rad"].append(v.yaw_rad)
            cols["s_m"].append(v.s_m)
            cols["d_m"].append(v.d_m)
            cols["lane"].append(v.lane)
            cols["speed_mps"].append(v.speed_mps)
            cols["accel_mps2"].append(v.accel_mps2)
            cols["length_m"].append(v.length_m)
            cols["indicator_left"].append(v.signals.indicator_left)
            cols["indicator_right"].append(v.signals.indicator_right)
            cols["brake_light"].append(v.signals.brake_light)
            cols["p_change_left"].append(extra.get("p_change_left"))
            cols["p_change_right"].append(extra.get("p_change_right"))
            cols["injected"].append(extra.get("injected"))
