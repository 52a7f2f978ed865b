"""The result files' columns (contract): names with units, Arrow types, the run modes and the batch layout.

A run writes ``summary``, ``ego``, ``vehicles`` and ``events`` tables. Units are in the column
names (``speed_mps``) and in each field's metadata (:func:`unit_of`). Every time-indexed table has
an integer ``step`` beside ``t_s`` (``t_s = step * step_length_s``): join and align on ``step``,
never on a float time.

A batch writes one hive-partitioned dataset per table, ``OUT/<table>/scenario=S/mode=M/seed=N/<table>.parquet``
(:data:`PARTITION_COLUMNS`, in the paths only), and the combined summary ``OUT/runs.parquet``
(one row per run, the partition columns included).
"""

from __future__ import annotations

from enum import StrEnum


class Mode(StrEnum):
    """Who drives the ego: SUMO's own models (``reactive``), our system (``automated``), or our
    system with the driver's gaze-and-button input (``cooperative``). The values are the ``mode``
    column's strings (a member equals its string)."""

    REACTIVE = "reactive"
    AUTOMATED = "automated"
    COOPERATIVE = "cooperative"


#: The modes' strings, in this order (for choices and orderings).
MODES: tuple[str, ...] = tuple(m.value for m in Mode)
RUN_TABLES = ("summary", "ego", "vehicles", "events")
#: The hive partition keys of a batch's datasets, outermost first (values in the paths only, so
#: every reader infers one type: scenario and mode strings, seed an integer).
PARTITION_COLUMNS = ("scenario", "mode", "seed")
#: The largest seed: a run's seed is SUMO's ``--seed``, a 32-bit signed integer.
MAX_SEED = 2**31 - 1
#: A batch's combined summary (beside the table folders, never inside one).
COMBINED_SUMMARY = "runs.parquet"
#: Summary columns of a run's variant parameters: ``param_`` + the scenario path with dots as
#: underscores (``actors.car.speed_mps`` -> ``param_actors_car_speed_mps``), for every run, nominal included.
PARAM_PREFIX = "param_"

EGO_COLUMNS = (
    "step", "t_s", "x_m", "y_m", "yaw_rad", "s_m", "d_m", "lane", "speed_mps", "accel_mps2",
    "indicator_left", "indicator_right", "brake_light",
    "leader_id", "gap_m", "lateral_gap_m", "ttc_s", "thw_s", "drac_mps2", "pet_s", "pet_vehicle_id", "imposed_vehicle_id", "imposed_decel_mps2",
    "behaviour", "plan_status", "solve_time_ms", "plan_time_ms", "qps_solved", "plan_cost",
    "plan_v_end_mps", "plan_s_mid_m", "plan_d_mid_m", "plan_s_end_m", "plan_d_end_m", "plan_s_m", "plan_d_m",
)  # fmt: skip
VEHICLE_COLUMNS = (
    "step", "t_s", "vehicle_id", "vtype", "x_m", "y_m", "yaw_rad", "s_m", "d_m", "lane", "speed_mps", "accel_mps2",
    "length_m", "width_m", "indicator_left", "indicator_right", "brake_light",
    "p_change_left", "p_change_right", "injected",
    "p_left_if_keep", "p_left_if_left", "p_left_if_right", "p_right_if_keep", "p_right_if_left", "p_right_if_right",
    "est_s_m", "est_d_m", "est_speed_mps", "est_accel_mps2", "est_lat_speed_mps", "track_confirmed",
)  # fmt: skip
#: The summary row (one per run), in this order; the variant parameters (``param_*``) follow. A
#: failed run has the same columns (null where it has no value), so every summary file of a batch
#: has one schema. Every float column of every table is finite or null, never NaN or infinite.
SUMMARY_COLUMNS = (
    "scenario", "variant", "mode", "seed", "status", "end_reason", "error",
    "sim_time_s", "collisions", "peak_decel_mps2", "peak_jerk_mps3", "rms_jerk_mps3", "min_ttc_s", "min_thw_s", "max_drac_mps2",
    "min_pet_s",
    "lane_changes", "first_lane_change_t_s", "first_brake_t_s", "first_cut_in_t_s", "lane_change_minus_cut_in_s",
    "peak_need_decel_mps2",
    "mean_speed_mps", "speed_loss_mps", "planner_fallbacks", "interventions", "interventions_redundant", "injection_lead_s",
    "max_imposed_decel_mps2", "max_imposed_vehicle_id", "emergency_brakings", "emergency_brakings_for_ego", "teleports", "emergency_stops",
    "selected_cut_in_vehicle",
    "planner", "planner_params",
    "wall_time_s", "real_time_factor",
    "scenario_file", "scenario_sha256", "coop_sim_version", "sumo_version", "git_revision",
)  # fmt: skip
#: Columns that come from the foresight stage (null where a vehicle is not tracked).
BELIEF_COLUMNS = VEHICLE_COLUMNS[VEHICLE_COLUMNS.index("p_change_left") :]
EVENT_COLUMNS = (
    "step", "t_s", "kind", "vehicle_id", "direction", "reason", "other_vehicle_id", "from_lane", "to_lane", "seq", "device_t_s",
    "e_v", "e_runner_up", "runner_up_id", "alpha_rad", "runner_up_alpha_rad", "n_samples",
    "p_system", "redundant", "lateral_move_t_s", "decel_mps2", "duration_s", "detail",
    "cut_in_need_decel_mps2", "cut_in_decel_mps2",
)  # fmt: skip
#: Event columns computed from the whole recorded run (``results.metrics.cut_in_columns``), not
#: carried by the event: on ``cut_in_start`` rows the cut-in's kinematic need (the least constant
#: deceleration that keeps the safe gap, from the state at its start) and the strongest braking
#: the ego applied from then to the next cut-in or the run's end (both m/s^2, positive).
DERIVED_EVENT_COLUMNS = ("cut_in_need_decel_mps2", "cut_in_decel_mps2")

#: Arrow type of each column that is not float64 ("str", "int", "bool", "list" of float64).
COLUMN_KINDS: dict[str, str] = {
    "vehicle_id": "str", "vtype": "str", "leader_id": "str", "behaviour": "str", "plan_status": "str",
    "kind": "str", "detail": "str", "lane": "int", "step": "int", "qps_solved": "int",
    "direction": "str", "reason": "str", "other_vehicle_id": "str", "from_lane": "int", "to_lane": "int", "seq": "int",
    "n_samples": "int", "redundant": "bool", "runner_up_id": "str",
    "indicator_left": "bool", "indicator_right": "bool", "brake_light": "bool", "injected": "bool", "track_confirmed": "bool",
    "plan_s_m": "list", "plan_d_m": "list",
    "scenario": "str", "mode": "str", "status": "str", "end_reason": "str", "error": "str", "variant": "int", "seed": "int",
    "scenario_file": "str", "scenario_sha256": "str", "coop_sim_version": "str", "sumo_version": "str", "git_revision": "str",
    "collisions": "int", "lane_changes": "int", "interventions": "int", "interventions_redundant": "int", "planner_fallbacks": "int",
    "selected_cut_in_vehicle": "bool", "planner": "str", "planner_params": "str",
    "bad_messages": "int", "bad_message_reasons": "str", "duplicate_messages": "int",
    "imposed_vehicle_id": "str", "pet_vehicle_id": "str", "max_imposed_vehicle_id": "str", "emergency_brakings": "int", "emergency_brakings_for_ego": "int",
    "teleports": "int", "emergency_stops": "int",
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
