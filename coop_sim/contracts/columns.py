"""The result files' columns (contract): names with units, Arrow types, and the run modes.

A run writes ``summary``, ``ego``, ``vehicles`` and ``events`` tables. Units are in the column
names (``speed_mps``) and in each field's metadata (:func:`unit_of`).
"""

from __future__ import annotations

#: The ego is driven by SUMO's own models (``reactive``), by our system (``automated``), or by our
#: system with the driver's gaze-and-button input (``cooperative``).
MODES = ("reactive", "automated", "cooperative")
RUN_TABLES = ("summary", "ego", "vehicles", "events")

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
EVENT_COLUMNS = (
    "t_s", "kind", "vehicle_id", "direction", "reason", "other_vehicle_id", "from_lane", "to_lane", "seq", "device_t_s",
    "e_v", "e_runner_up", "n_samples", "p_system", "redundant", "lateral_move_t_s", "detail",
)  # fmt: skip

#: Arrow type of each column that is not float64 ("str", "int", "bool", "list" of float64).
COLUMN_KINDS: dict[str, str] = {
    "vehicle_id": "str", "vtype": "str", "leader_id": "str", "behaviour": "str", "plan_status": "str",
    "kind": "str", "detail": "str", "lane": "int", "qps_solved": "int",
    "direction": "str", "reason": "str", "other_vehicle_id": "str", "from_lane": "int", "to_lane": "int", "seq": "int",
    "n_samples": "int", "redundant": "bool",
    "indicator_left": "bool", "indicator_right": "bool", "brake_light": "bool", "injected": "bool", "track_confirmed": "bool",
    "plan_s_m": "list", "plan_d_m": "list",
    "scenario": "str", "mode": "str", "status": "str", "end_reason": "str", "error": "str", "variant": "int", "seed": "int",
    "collisions": "int", "lane_changes": "int", "interventions": "int", "interventions_redundant": "int", "planner_fallbacks": "int",
    "bad_messages": "int", "bad_message_reasons": "str", "duplicate_messages": "int",
}  # fmt: skip

#: Columns that measure the machine, not the simulation (left out of determinism comparisons).
TIMING_COLUMNS = ("wall_time_s", "real_time_factor", "solve_time_ms", "plan_time_ms")

#: Column-name suffix -> unit, longest suffix first.
UNIT_SUFFIXES = (
    ("_mps3", "m/s^3"), ("_mps2", "m/s^2"), ("_mps", "m/s"), ("_rad", "rad"),
    ("_ms", "ms"), ("_m", "m"), ("_s", "s"), ("_vph", "1/h"),
)  # fmt: skip


def unit_of(column: str) -> str | None:
    """The unit a column's name carries (None: unitless)."""
    for suffix, unit in UNIT_SUFFIXES:
        if column.endswith(suffix):
            return unit
    return None
