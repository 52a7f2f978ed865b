"""The run recorder: ego rows with the leader's SSMs, controller columns, vehicles with beliefs, events."""

from __future__ import annotations

import math

import pytest

from coop_sim.contracts.columns import BELIEF_COLUMNS, EGO_COLUMNS, EVENT_COLUMNS, VEHICLE_COLUMNS
from coop_sim.contracts.events import EventKind
from coop_sim.results.recording import RunRecorder
from coop_sim.world.types import CONTROL_RECORD_COLUMNS, ControlRecord, Event, Signals
from tests.unit.builders import LANE_W, snapshot, vehicle

NO_RECORD = ControlRecord()

EGO = vehicle("ego", 300.0, 1, 28.0, signals=Signals(indicator_left=True))
LEADER = vehicle("lead", 330.0, 1, 20.0)  # bumper to bumper 330 - 2.25 - (300 + 2.4) = 25.35 m ahead
BESIDE = vehicle("beside", 310.0, 0, 30.0)
GAP = 330.0 - 2.25 - (300.0 + 2.4)


def belief(p_left: float) -> dict:
    return {
        "p_change_left": p_left, "p_change_right": 0.0, "injected": False, "est_s_m": 330.1, "est_d_m": 3.5,
        "est_speed_mps": 20.1, "est_accel_mps2": 0.0, "est_lat_speed_mps": 0.0, "track_confirmed": True,
    }  # fmt: skip


def test_the_ego_row_has_the_leader_gap_and_surrogate_safety_measures() -> None:
    rec = RunRecorder(LANE_W)
    rec.on_step(snapshot(0.1, EGO, LEADER, BESIDE), NO_RECORD, {})
    row = {c: rec.ego[c][0] for c in EGO_COLUMNS}
    assert row["leader_id"] == "lead", "the car on the right lane is no leader"
    assert row["gap_m"] == pytest.approx(GAP)
    assert row["ttc_s"] == pytest.approx(GAP / (28.0 - 20.0))
    assert row["thw_s"] == pytest.approx(GAP / 28.0)
    assert row["drac_mps2"] == pytest.approx(0.5 * 8.0**2 / GAP)
    assert (row["t_s"], row["s_m"], row["lane"], row["speed_mps"]) == (0.1, 300.0, 1, 28.0)
    assert row["indicator_left"] and not row["indicator_right"] and not row["brake_light"]
    assert row["behaviour"] is None and row["plan_status"] is None, "a controller without a record (reactive)"


def test_without_a_leader_every_measure_is_missing() -> None:
    rec = RunRecorder(LANE_W)
    rec.on_step(snapshot(0.1, EGO, BESIDE, vehicle("behind", 250.0, 1, 40.0)), NO_RECORD, {})
    assert rec.ego["leader_id"] == [None]
    assert rec.ego["gap_m"] == rec.ego["ttc_s"] == rec.ego["thw_s"] == rec.ego["drac_mps2"] == [None]


def test_a_slower_ego_is_not_closing_on_its_leader() -> None:
    rec = RunRecorder(LANE_W)
    rec.on_step(snapshot(0.1, vehicle("ego", 300.0, 1, 18.0), LEADER), NO_RECORD, {})
    assert rec.ego["ttc_s"] == [None] and rec.ego["drac_mps2"] == [0.0]
    assert rec.ego["thw_s"][0] == pytest.approx(GAP / 18.0)


def test_a_car_cutting_in_is_the_leader_once_its_path_meets_the_egos_body() -> None:
    """The car on the right lane, 20 m ahead and slower: standing in its lane it is no conflict, its
    body 0.65 m from the ego's; moving left at 1.2 m/s it is the leader, its TTC the rear-end one."""
    rec = RunRecorder(LANE_W)
    rec.on_step(snapshot(0.1, EGO, vehicle("cut", 325.0, 0, 22.0, d=1.0), LEADER), NO_RECORD, {})
    rec.on_step(snapshot(0.2, EGO, vehicle("cut", 325.0, 0, 22.0, d=1.12), LEADER), NO_RECORD, {})
    h = math.atan2(1.2, 22.0)  # the car's body turned by its motion reaches 0.12 m further across, 0.05 m further back
    gap = 325.0 - 0.5 * (4.5 * math.cos(h) + 1.8 * math.sin(h)) - (300.0 + 2.4)
    assert rec.ego["leader_id"] == ["lead", "cut"]
    assert rec.ego["lateral_gap_m"][1] == pytest.approx(3.5 - 1.12 - 0.95 - 0.5 * (1.8 * math.cos(h) + 4.5 * math.sin(h))), "0.41 m apart"
    assert rec.ego["ttc_s"][1] == pytest.approx(gap / (28.0 - 22.0))
    assert rec.ego["drac_mps2"][1] == pytest.approx(0.5 * 6.0**2 / gap)


def test_a_cut_in_s_post_encroachment_time_is_recorded_at_its_step_and_in_the_summary() -> None:
    """The car moves across into the ego's lane 30 m ahead at 1.2 m/s; the ego, 8 m/s faster,
    reaches the place the car's rear had when the bodies first overlapped laterally."""
    from coop_sim.results.metrics import summarise

    rec = RunRecorder(LANE_W)
    for k in range(40):
        car = vehicle("car", 330.0 + 2.2 * k, 0, 22.0, d=min(0.12 * k, LANE_W))
        rec.on_step(snapshot(0.1 * (k + 1), vehicle("ego", 300.0 + 3.0 * k, 1, 30.0), car), NO_RECORD, {})
    rec.on_end("duration")
    rows = [k for k, p in enumerate(rec.ego["pet_s"]) if p is not None]
    assert len(rows) == 1 and rec.ego["pet_vehicle_id"][rows[0]] == "car"
    k = rows[0]
    h = math.atan2(1.2, 22.0)
    rear = 330.0 + 2.2 * k - 0.5 * (4.5 * math.cos(h) + 1.8 * math.sin(h))
    assert rec.ego["pet_s"][k] == pytest.approx((rear - (300.0 + 3.0 * k + 2.4)) / 30.0, abs=1e-6)
    summary = summarise(rec.ego, rec.events, 0.1)
    assert summary["min_pet_s"] == rec.ego["pet_s"][k]


def test_a_vehicle_in_the_lane_the_plan_moves_to_is_the_leader() -> None:
    left = vehicle("left", 320.0, 2, 20.0)
    rec = RunRecorder(LANE_W)
    rec.on_step(snapshot(0.1, EGO, left), NO_RECORD, {})
    rec.on_step(snapshot(0.2, EGO, left), ControlRecord(plan_s_m=(300.0, 315.0, 330.0), plan_d_m=(3.5, 5.0, 7.0)), {})
    assert rec.ego["leader_id"] == [None, "left"], "a plan keeping lane 1 does not see it; one moving to lane 2 does"


def test_the_controller_record_is_merged_into_the_ego_row() -> None:
    rec = RunRecorder(LANE_W)
    record = ControlRecord(behaviour="left", plan_status="ok", qps_solved=2, plan_s_m=(300.0, 314.0))
    rec.on_step(snapshot(0.1, EGO, LEADER), record, {})
    rec.on_step(snapshot(0.2, EGO, LEADER), ControlRecord(plan_status="following"), {})
    assert rec.ego["behaviour"] == ["left", None]
    assert rec.ego["plan_status"] == ["ok", "following"]
    assert rec.ego["qps_solved"] == [2, None]
    assert rec.ego["plan_s_m"] == [(300.0, 314.0), None]
    assert tuple(rec.ego) == EGO_COLUMNS, "only the contract's columns"
    assert set(CONTROL_RECORD_COLUMNS) <= set(EGO_COLUMNS), "every field of the record is a column"
    assert rec.ego["gap_m"][0] == pytest.approx(GAP), "the controller does not override the measured gap"


def test_vehicle_rows_carry_the_ground_truth_and_the_beliefs_of_their_step() -> None:
    rec = RunRecorder(LANE_W)
    rec.on_step(snapshot(0.1, EGO, LEADER, BESIDE), NO_RECORD, {"lead": belief(0.2)})
    rec.on_step(snapshot(0.2, EGO, LEADER), NO_RECORD, {"lead": belief(0.7), "beside": belief(0.1)})
    cols = rec.vehicles
    assert tuple(cols) == VEHICLE_COLUMNS
    rows = [dict(zip(cols, values, strict=True)) for values in zip(*cols.values(), strict=True)]
    assert [(r["t_s"], r["vehicle_id"]) for r in rows] == [(0.1, "beside"), (0.1, "lead"), (0.2, "lead")]
    assert rows[0]["p_change_left"] is None and rows[0]["track_confirmed"] is None, "not tracked then: null beliefs"
    assert rows[1]["p_change_left"] == 0.2 and rows[2]["p_change_left"] == 0.7
    assert rows[1]["est_s_m"] == 330.1
    assert (rows[1]["s_m"], rows[1]["lane"], rows[1]["speed_mps"], rows[1]["length_m"]) == (330.0, 1, 20.0, 4.5)
    assert set(BELIEF_COLUMNS) <= set(rows[0])


def test_steps_without_an_ego_record_the_vehicles_only() -> None:
    rec = RunRecorder(LANE_W)
    rec.on_step(snapshot(0.1, None, LEADER), ControlRecord(plan_status="ok"), {})
    assert rec.ego["t_s"] == []
    assert rec.vehicles["vehicle_id"] == ["lead"]


def test_events_are_kept_in_the_order_they_came() -> None:
    rec = RunRecorder(LANE_W)
    evs = [
        Event(t_s=3.2, kind=EventKind.MANOEUVRE, vehicle_id="car", detail="change_left on distance_to_leader <= 50"),
        Event(t_s=3.2, kind=EventKind.CUT_IN_START, vehicle_id="car", detail="change_left"),
        Event(t_s=3.0, kind=EventKind.INJECTION, vehicle_id="car", detail="left (system p = 0.40)"),
    ]
    for e in evs:
        rec.on_event(e)
    assert tuple(rec.events) == EVENT_COLUMNS
    assert rec.events["kind"] == ["manoeuvre", "cut_in_start", "injection"]
    assert rec.events["t_s"] == [3.2, 3.2, 3.0], "as emitted, not re-sorted"
    assert rec.events["detail"][0] == "change_left on distance_to_leader <= 50"


def test_result_files_store_missing_and_infinite_floats_as_null(tmp_path) -> None:
    from coop_sim.results import parquet_io

    tab = parquet_io.table(
        {"ttc_s": [1.5, None, math.nan, math.inf], "plan_s_m": [[1.0, math.nan], None, [], [-math.inf]]}, {"plan_s_m": "list"}, {}
    )
    assert tab.to_pydict() == {"ttc_s": [1.5, None, None, None], "plan_s_m": [[1.0, None], None, [], [None]]}


def test_sumos_ssm_trajectories_are_read_where_the_ego_follows(tmp_path) -> None:
    from coop_sim.results.sumo_ssm import follower_steps

    ssm = tmp_path / "ssm.xml"
    ssm.write_text(
        '<SSMLog><conflict begin="0.00" end="0.30" ego="ego" foe="car">'
        '<timeSpan values="0.00 0.10 0.20 0.30"/><typeSpan values="4 2 2 7"/>'
        '<TTCSpan values="NA 5.20 NA 3.10"/><DRACSpan values="NA 0.40 0.00 0.90"/></conflict>'
        '<conflict begin="0.0" end="0.1" ego="car" foe="ego"><timeSpan values="0.00"/><typeSpan values="2"/></conflict></SSMLog>'
    )
    steps = follower_steps(ssm)
    assert [(s.t_s, s.encounter_type, s.ttc_s, s.drac_mps2) for s in steps] == [(0.1, 2, 5.2, 0.4), (0.2, 2, None, 0.0), (0.3, 7, 3.1, 0.9)]
    assert {s.foe for s in steps} == {"car"}, "the ego's own encounters only, and only where it follows"
