"""In-memory recording of a run (pure Python): ego and vehicle time series and events.

Columns carry their unit in the name (``speed_mps``); :mod:`coop_sim.parquet_io` writes them.
"""

from __future__ import annotations

import math
from typing import Any

from coop_sim.ssm import leader_of
from coop_sim.types import Event, VehicleState, WorldSnapshot

EGO_COLUMNS = (
    "t_s", "x_m", "y_m", "yaw_rad", "s_m", "d_m", "lane", "speed_mps", "accel_mps2",
    "indicator_left", "indicator_right", "brake_light",
    "leader_id", "gap_m", "ttc_s", "thw_s", "drac_mps2",
    "behaviour", "plan_status", "solve_time_ms", "plan_time_ms", "qps_solved", "plan_cost",
    "plan_v_end_mps", "plan_s_mid_m", "plan_d_mid_m", "plan_s_end_m", "plan_d_end_m", "plan_s_m", "plan_d_m",
)  # fmt: skip
VEHICLE_COLUMNS = (
    "t_s", "vehicle_id", "vtype", "x_m", "y_m", "yaw_rad", "s_m", "d_m", "lane", "speed_mps", "accel_mps2",
    "length_m", "width_m", "indicator_left", "indicator_right", "brake_light",
    "p_change_left", "p_change_right", "injected",
    "est_s_m", "est_d_m", "est_speed_mps", "est_accel_mps2", "est_lat_speed_mps", "track_confirmed",
)  # fmt: skip
#: Columns that come from the foresight stage (null where a vehicle is not tracked).
BELIEF_COLUMNS = VEHICLE_COLUMNS[VEHICLE_COLUMNS.index("p_change_left") :]
EVENT_COLUMNS = ("t_s", "kind", "vehicle_id", "detail")

#: Arrow type of each column that is not float64 ("str", "int", "bool").
COLUMN_KINDS: dict[str, str] = {
    "vehicle_id": "str", "vtype": "str", "leader_id": "str", "behaviour": "str", "plan_status": "str",
    "kind": "str", "detail": "str", "lane": "int", "qps_solved": "int",
    "indicator_left": "bool", "indicator_right": "bool", "brake_light": "bool", "injected": "bool", "track_confirmed": "bool",
    "plan_s_m": "list", "plan_d_m": "list",
}  # fmt: skip


class RunRecorder:
    """Observer that keeps every step of a run in column lists."""

    def __init__(self, lane_width_m: float) -> None:
        self.lane_width_m = lane_width_m
        self.ego: dict[str, list[Any]] = {c: [] for c in EGO_COLUMNS}
        self._states: list[VehicleState] = []
        self._t_of: list[float] = []
        self._beliefs: list[dict[str, dict[str, Any]]] = []
        """Per recorded step: vehicle_id -> belief columns (shared dicts, built by the foresight stage)."""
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
                "behaviour": None, "plan_status": None, "solve_time_ms": None, "plan_time_ms": None, "qps_solved": None, "plan_cost": None,
                "plan_v_end_mps": None, "plan_s_mid_m": None, "plan_d_mid_m": None, "plan_s_end_m": None, "plan_d_end_m": None,
                "plan_s_m": None, "plan_d_m": None,
            }  # fmt: skip
            row.update(controller_record)
            for c in EGO_COLUMNS:
                self.ego[c].append(row[c])
        self._states.extend(snapshot.others)
        self._t_of.extend([t] * len(snapshot.others))
        self._beliefs.extend([vehicle_extra] * len(snapshot.others))

    @property
    def vehicles(self) -> dict[str, list[Any]]:
        """vehicles.parquet columns, built once from the recorded states (cheaper than per-step appends)."""
        states = self._states
        t_of = self._t_of
        empty: dict[str, Any] = {}
        beliefs = [b.get(v.vehicle_id, empty) for b, v in zip(self._beliefs, states, strict=True)]
        cols: dict[str, list[Any]] = {
            "t_s": list(t_of),
            "vehicle_id": [v.vehicle_id for v in states],
            "vtype": [v.vtype for v in states],
            "x_m": [v.x_m for v in states],
            "y_m": [v.y_m for v in states],
            "yaw_rad": [v.yaw_rad for v in states],
            "s_m": [v.s_m for v in states],
            "d_m": [v.d_m for v in states],
            "lane": [v.lane for v in states],
            "speed_mps": [v.speed_mps for v in states],
            "accel_mps2": [v.accel_mps2 for v in states],
            "length_m": [v.length_m for v in states],
            "width_m": [v.width_m for v in states],
            "indicator_left": [v.signals.indicator_left for v in states],
            "indicator_right": [v.signals.indicator_right for v in states],
            "brake_light": [v.signals.brake_light for v in states],
        }
        for key in BELIEF_COLUMNS:
            cols[key] = [b.get(key) for b in beliefs]
        assert tuple(cols) == VEHICLE_COLUMNS
        return cols
