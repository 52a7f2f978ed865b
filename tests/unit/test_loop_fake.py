"""The co-simulation loop on the in-memory fake simulator (no SUMO).

The fake's kinematics (coop_sim.sim.fake): every vehicle holds its lane and approaches its desired
speed at 1 m/s^2, a lane change is a 3 s smooth lateral move, there is no car following, and
overlapping boxes collide.
"""

from __future__ import annotations

import pytest

from coop_sim.control.automated import AutomatedController
from coop_sim.control.controllers import ReactiveController
from coop_sim.cosim.loop import run_scenario
from coop_sim.planning.registry import choose
from coop_sim.scenario import loader
from coop_sim.sim.fake import LANE_CHANGE_DURATION_S, FakeBackend
from tests.helpers import first_event, series_at

#: s1 with its cut-in scripted (the fake backend makes no lane change of its own)
S1_SCRIPTED = [
    'manoeuvres.0.trigger={kind = "distance_to_leader", max_gap_m = 50.0}',
    'manoeuvres.0.forced="the fake makes no change of its own"',
]
S1 = loader.load("s1_truck_overtake", overrides=S1_SCRIPTED)


def event_list(result) -> list[dict]:
    ev = result.recorder.events
    return [dict(zip(ev, row, strict=True)) for row in zip(*ev.values(), strict=True)]


def gap_car_truck(vehicles: dict, t: float) -> float:
    car, truck = series_at(vehicles, "car", t), series_at(vehicles, "truck", t)
    return (truck["s_m"] - 0.5 * truck["length_m"]) - (car["s_m"] + 0.5 * car["length_m"])


def obstacle_scenario(**top) -> loader.Scenario:
    """The ego at 27 m/s on the centre lane, an almost standing car 30 m ahead of it in the same lane."""
    raw = {
        "name": "obstacle", "network": "highway3", "duration_s": 5.0, **top,
        "ego": {"lane": 1, "s_m": 300.0, "speed_mps": 27.0, "desired_speed_mps": 30.0},
        "actors": [{"id": "obstacle", "type": "car", "lane": 1, "rel_s_m": 30.0, "speed_mps": 1.0, "desired_speed_mps": 1.0}],
    }  # fmt: skip
    return loader.from_dict(raw)


def test_s1_reactive_runs_to_its_duration_with_a_row_per_step_and_the_scripted_cut_in() -> None:
    backend = FakeBackend()
    result = run_scenario(S1, "reactive", backend=backend, controller=ReactiveController())
    assert result.end_reason == "duration"
    ego = result.recorder.ego
    assert len(ego["t_s"]) == S1.steps == 300
    assert ego["t_s"][0] == pytest.approx(S1.step_length_s) and ego["t_s"][-1] == pytest.approx(S1.duration_s)
    assert not backend.ego_taken and backend.commands == [], "reactive: the simulator drives the ego"
    assert ego["speed_mps"][-1] == pytest.approx(S1.ego.desired_speed_mps), "27 -> 30 m/s at 1 m/s^2 within 3 s"
    assert not backend.running, "the loop closes the backend"

    events = event_list(result)
    manoeuvre = first_event(events, "manoeuvre", "car")
    assert manoeuvre["detail"] == "change_left on distance_to_leader <= 50, forced: the fake makes no change of its own"
    cut_in = first_event(events, "cut_in_start", "car")
    assert cut_in["t_s"] == manoeuvre["t_s"]
    assert [e["kind"] for e in events].count("manoeuvre") == 1
    # fired the first step the car was within 50 m of the truck (closing at 8-11 m/s from 79.5 m)
    t_fire = manoeuvre["t_s"]
    vehicles = result.recorder.vehicles
    assert gap_car_truck(vehicles, t_fire) <= 50.0 < gap_car_truck(vehicles, round(t_fire - S1.step_length_s, 6))
    assert 29.5 / 11.0 < t_fire < 29.5 / 8.0
    start, end = first_event(events, "lane_change_start", "car"), first_event(events, "lane_change_end", "car")
    assert start["detail"] == "left from lane 0" and end["detail"] == "lane 0 -> 1"
    assert t_fire < start["t_s"] < end["t_s"] <= t_fire + LANE_CHANGE_DURATION_S + 2 * S1.step_length_s
    assert first_event(events, "cut_in_end", "car")["t_s"] == end["t_s"]
    assert series_at(vehicles, "car", S1.duration_s)["lane"] == 1
    assert result.summary["collisions"] == 0 and result.summary["first_cut_in_t_s"] == t_fire
    assert result.summary["sim_time_s"] == pytest.approx(S1.duration_s)


def test_the_beliefs_are_recorded_in_reactive_mode_too() -> None:
    result = run_scenario(S1, "reactive", backend=FakeBackend(), controller=ReactiveController())
    row = series_at(result.recorder.vehicles, "car", 2.0)
    assert row["track_confirmed"] is True
    assert row["est_s_m"] == pytest.approx(row["s_m"], abs=0.5)
    assert row["p_change_left"] > 0.5, "s1's car closing on the truck: the overtaking motif"
    skipped = run_scenario(S1, "reactive", backend=FakeBackend(), controller=ReactiveController(), foresight_in_reactive=False)
    assert set(skipped.recorder.vehicles["p_change_left"]) == {None}


def test_s1_automated_takes_the_ego_and_plans_every_tick() -> None:
    sc = loader.load("s1_truck_overtake", overrides=[*S1_SCRIPTED, "duration_s=5.0"])
    backend = FakeBackend()
    # the longitudinal planner: its 4 s lane change is the one the sentence on bodies below is about
    result = run_scenario(sc, "automated", backend=backend, controller=AutomatedController(planner=choose("longitudinal")))
    assert result.end_reason == "duration"
    assert backend.ego_taken and len(backend.commands) == sc.steps
    ego = result.recorder.ego
    assert len(ego["t_s"]) == sc.steps
    assert set(ego["plan_status"]) == {"ok"}, "a tick every step (controller_period_s = step_length_s)"
    assert all(b in ("keep", "left", "right") for b in ego["behaviour"])
    assert all(len(p) == 17 for p in ego["plan_s_m"]), "the plan's 16 knots and its start"
    # the simulator put the ego where the controller said
    cmd = backend.commands[10]
    assert (ego["s_m"][11], ego["speed_mps"][11]) == (pytest.approx(cmd.x_m), pytest.approx(cmd.speed_mps))
    events = event_list(result)
    assert first_event(events, "cut_in_start", "car")["t_s"] < sc.duration_s
    assert result.summary["collisions"] == 0
    # the faster car moves across ahead of the ego, which moves left out of its way: their bodies
    # never meet along the road, so the car is never the ego's conflict (it was, by lanes)
    assert "car" not in ego["leader_id"]
    assert all(thw is None or thw >= 0.5 for thw in ego["thw_s"]), "the planner's safety headway"


def test_a_scripted_injection_is_applied_on_its_tick_and_released_when_the_change_is_done() -> None:
    raw = {**S1.resolved, "injections": [{"vehicle": "car", "at_s": 1.0}]}
    sc = loader.from_dict(raw)
    result = run_scenario(sc, "reactive", backend=FakeBackend(), controller=ReactiveController())
    events = event_list(result)
    injection = first_event(events, "injection", "car")
    assert injection["t_s"] == pytest.approx(1.0)
    assert injection["detail"].startswith("left"), "right of the ego: towards it"
    assert series_at(result.recorder.vehicles, "car", 1.0)["injected"] is True, "in the prediction of the same tick"
    released = first_event(events, "injection_released", "car")
    assert released["detail"] == "left: done"
    # done once the car has finished its lane change: in lane 1 and settled there
    end = first_event(events, "lane_change_end", "car")["t_s"]
    assert end - 0.5 <= released["t_s"] <= end + 1.5
    assert result.summary["interventions"] == 1


def test_a_collision_is_reported_and_ends_the_run() -> None:
    sc = obstacle_scenario()
    result = run_scenario(sc, "reactive", backend=FakeBackend(), controller=ReactiveController())
    assert result.end_reason == "collision"
    collisions = [e for e in event_list(result) if e["kind"] == "collision"]
    assert [(e["vehicle_id"], e["detail"]) for e in collisions] == [("ego", "with obstacle")], "the one behind is the collider"
    t_hit = collisions[0]["t_s"]
    ego = result.recorder.ego
    assert ego["t_s"][-1] == t_hit, "the step of the collision is recorded, then the run stops"
    # 25.35 m closed at 26-28 m/s (no car following in the fake): a hit within about a second
    assert 25.35 / 29.0 < t_hit < 25.35 / 25.0 + 0.2
    assert ego["gap_m"][-2] > 0.0 and ego["gap_m"][-1] == 0.0
    assert result.summary["collisions"] == 1


def test_without_stop_on_collision_the_run_goes_on_and_a_pair_collides_once() -> None:
    sc = obstacle_scenario()
    result = run_scenario(sc, "reactive", backend=FakeBackend(), controller=ReactiveController(), stop_on_collision=False)
    assert result.end_reason == "duration"
    assert len(result.recorder.ego["t_s"]) == sc.steps
    assert [e["kind"] for e in event_list(result)].count("collision") == 1, "the ego drives through it: still one collision"


def test_an_ego_that_leaves_the_corridor_ends_the_run() -> None:
    raw = {
        "name": "exit", "network": "highway3", "duration_s": 10.0,
        "ego": {"lane": 0, "s_m": 2890.0, "speed_mps": 30.0, "desired_speed_mps": 30.0},
    }  # fmt: skip
    result = run_scenario(loader.from_dict(raw), "reactive", backend=FakeBackend(), controller=ReactiveController())
    assert result.end_reason == "ego_left"
    left = first_event(event_list(result), "ego_left", "ego")
    # 110 m at 30 m/s
    assert left["t_s"] == pytest.approx(110.0 / 30.0, abs=0.15)


def test_a_fake_backend_can_run_a_second_simulation_after_close() -> None:
    sc = loader.load("s1_truck_overtake", overrides=[*S1_SCRIPTED, "duration_s=2.0"])
    backend = FakeBackend()
    first = run_scenario(sc, "reactive", backend=backend, controller=ReactiveController())
    second = run_scenario(sc, "reactive", backend=backend, controller=ReactiveController())
    assert second.recorder.ego["t_s"] == first.recorder.ego["t_s"]
    assert second.recorder.ego["s_m"] == first.recorder.ego["s_m"]
