"""The automated controller driven directly: hand-made snapshots in, ego commands out.

The ego is put where the previous command put it (as the simulators do once they handed it over).
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from coop_sim.control.automated import AutomatedController
from coop_sim.planning.clarabel_solver import ClarabelSolver
from coop_sim.planning.qp import QPInstance
from coop_sim.planning.registry import choose
from coop_sim.planning.solver import SolveResult
from coop_sim.prediction.foresight import ForesightOutput
from coop_sim.scenario import loader
from tests.unit.builders import HIGHWAY, LANE_W, prediction, snapshot, track, vehicle

SC = loader.load("s1_truck_overtake")  # ego on lane 1 at s = 300 m, 27 m/s, wants 30 m/s; step 0.1 s
DT = SC.step_length_s
DESIRED = SC.ego.desired_speed_mps


class FailingSolver:
    def solve(self, qp: QPInstance) -> SolveResult:
        return SolveResult("NumericalError", False, np.zeros(qp.template.n_vars), math.inf, 50, 0.01)


class SwitchableSolver:
    """Clarabel, or a failure for every QP while ``failing``."""

    def __init__(self) -> None:
        self.failing = False
        self.real = ClarabelSolver()

    def solve(self, qp: QPInstance) -> SolveResult:
        return FailingSolver().solve(qp) if self.failing else self.real.solve(qp)


def end_accels(commands) -> np.ndarray:
    """The ego's acceleration at the end of each step: with constant jerk within a step, the mean
    acceleration is that of the step's two ends (the controller starts at 0)."""
    mean = np.diff([SC.ego.speed_mps, *(c.speed_mps for c in commands)]) / DT
    accel = np.zeros(len(mean))
    for k, m in enumerate(mean):
        accel[k] = 2.0 * m - (accel[k - 1] if k else 0.0)
    return accel


def drive(ctrl: AutomatedController, steps: int, others=lambda t: (), tracks=lambda t: {}, before_step=None):
    """Run ``steps`` controller steps (a tick each step); returns (commands, records, events)."""
    ctrl.setup(SC, HIGHWAY)
    ego = vehicle("ego", SC.ego.s_m, SC.ego.lane, SC.ego.speed_mps)
    commands, records, events = [], [], []
    for k in range(1, steps + 1):
        t = k * DT
        if before_step is not None:
            before_step(k)
        snap = snapshot(t, ego, *others(t), step=k)
        cmd = ctrl.step(snap, ForesightOutput(t_s=t, tracks=tracks(t), prediction=prediction(t)))
        commands.append(cmd)
        records.append(ctrl.record())
        events += ctrl.drain_events()
        s, d = HIGHWAY.to_road(cmd.x_m, cmd.y_m)
        ego = vehicle("ego", s, HIGHWAY.lane_of_d(d), cmd.speed_mps, d=d, signals=cmd.signals)
    return commands, records, events


def test_on_a_free_road_it_keeps_the_lane_centre_and_speeds_up_towards_the_desired_speed() -> None:
    commands, records, events = drive(AutomatedController(), steps=30)
    assert events == []
    assert all(c.y_m == pytest.approx(LANE_W) and c.yaw_rad == pytest.approx(0.0) for c in commands), "lane 1's centre"
    speeds = np.array([c.speed_mps for c in commands])
    assert np.all(np.diff(speeds) > 0), "speeding up all the time"
    assert speeds[0] > SC.ego.speed_mps and speeds[-1] < DESIRED + 1e-6
    assert np.all(np.diff(speeds, prepend=SC.ego.speed_mps) <= 2.5 * DT + 1e-9), "at most 2.5 m/s^2"
    assert speeds[-1] > SC.ego.speed_mps + 1.0, "3 s at a comfortable acceleration gain more than 1 m/s"
    xs = np.array([c.x_m for c in commands])
    assert np.all(np.diff(xs) > 0.9 * SC.ego.speed_mps * DT)
    assert not any(c.signals.indicator_left or c.signals.indicator_right or c.signals.brake_light for c in commands)
    assert {r.plan_status for r in records} == {"ok"} and {r.behaviour for r in records} == {"keep"}
    # keep, left and right are one longitudinal problem on a free road; the joint planner adds the
    # two lane changes' lateral ones
    assert all(r.qps_solved <= 3 for r in records)
    assert records[-1].plan_d_end_m == pytest.approx(LANE_W)


def test_between_ticks_it_follows_the_plan() -> None:
    ctrl = AutomatedController()
    ctrl.setup(SC, HIGHWAY)
    ego = vehicle("ego", SC.ego.s_m, 1, SC.ego.speed_mps)
    tick = ForesightOutput(t_s=0.1, tracks={}, prediction=prediction(0.1))
    first = ctrl.step(snapshot(0.1, ego), tick)
    ego = vehicle("ego", first.x_m, 1, first.speed_mps)
    second = ctrl.step(snapshot(0.2, ego), tick)  # the foresight output of an earlier tick
    assert ctrl.record().plan_status == "following" and ctrl.record().qps_solved == 0
    assert second.speed_mps > first.speed_mps, "it keeps executing the plan's acceleration"


@pytest.mark.parametrize("planner", [choose("longitudinal"), choose("joint")], ids=["longitudinal", "joint"])
def test_a_slow_car_ahead_makes_it_brake_and_change_lanes_with_the_indicator_on_3_s_before_the_move(planner) -> None:
    def slow(t: float):
        return (vehicle("slow", 340.0 + 15.0 * t, 1, 15.0),)

    def slow_track(t: float):
        return {"slow": track("slow", 340.0 + 15.0 * t, 1, 15.0)}

    commands, records, events = drive(AutomatedController(planner=planner), steps=100, others=slow, tracks=slow_track)
    kinds = [e.kind for e in events]
    assert kinds == ["indicator_on", "lane_change_start", "lane_change_end"], "12 m/s slower, 35 m ahead: it changes lanes"
    on, start, end = (e.t_s for e in events)
    assert start - on == pytest.approx(3.0), "the indicator leads the lateral move by 3 s"
    if planner.name == "longitudinal":
        assert end - start == pytest.approx(4.0), "a 4 s lateral move"
    else:
        assert 3.5 <= end - start <= 6.0, "the optimised move: what the weights give (about 4.7 s on a free road)"
    side = events[1].detail.split()[0]
    assert side in ("left", "right") and events[2].detail == f"lane 1 -> {2 if side == 'left' else 0}"
    t = np.array([(k + 1) * DT for k in range(len(commands))])
    indicating = np.array([c.signals.indicator_left if side == "left" else c.signals.indicator_right for c in commands])
    # the command of step t is where the ego is at t + dt
    assert np.array_equal(indicating, (t + DT > on - 1e-9) & (t + DT < end - 1e-9))
    # the brake light shows the step's mean deceleration (what the speed does over the step)
    accel = np.diff([SC.ego.speed_mps, *(c.speed_mps for c in commands)]) / DT
    braking = np.array([c.signals.brake_light for c in commands])
    clear = np.abs(accel + 0.5) > 1e-6
    assert np.array_equal(braking[clear], (accel < -0.5)[clear]), "brake light while decelerating harder than 0.5 m/s^2"
    assert braking[1:10].all(), "it brakes at once (the move starts only after 3 s; the first step ramps up under the jerk limit)"
    for k, c in enumerate(commands, start=1):
        s, d = HIGHWAY.to_road(c.x_m, c.y_m)
        if abs(d - LANE_W) < 0.5 * (1.9 + 1.8):  # overlapping lane 1 laterally
            assert s + 2.4 < 340.0 + 15.0 * (k + 1) * DT - 2.25, "never reaches the slow car while in its lane"
    assert all(r.plan_status == "ok" for r in records)


def test_when_every_qp_fails_it_falls_back_once_and_keeps_driving() -> None:
    commands, records, events = drive(AutomatedController(solver=FailingSolver()), steps=20)
    assert [(e.kind, e.vehicle_id) for e in events] == [("planner_fallback", "ego")], "one event for the whole fallback"
    assert events[0].t_s == pytest.approx(0.1) and "3 candidates" in events[0].detail
    assert {r.plan_status for r in records} == {"fallback"}
    assert {r.behaviour for r in records} == {"keep"}
    assert all(math.isnan(r.plan_cost) for r in records)
    # the fallback (IDM) on a free road accelerates gently towards the desired speed, in the lane
    speeds = np.array([c.speed_mps for c in commands])
    assert np.all(np.diff(speeds) > 0) and np.all(np.diff(speeds, prepend=SC.ego.speed_mps) <= 1.5 * DT + 1e-9)
    assert all(c.y_m == pytest.approx(LANE_W) for c in commands)


def test_the_fallback_brakes_for_a_stopped_car_with_limited_jerk() -> None:
    stopped = vehicle("stopped", 350.0, 1, 0.0)
    commands, records, _ = drive(
        AutomatedController(solver=FailingSolver()),
        steps=15,
        others=lambda t: (stopped,),
        tracks=lambda t: {"stopped": track("stopped", 350.0, 1, 0.0)},
    )
    accel = end_accels(commands)
    # 45 m from a standing car at 27 m/s: IDM wants more than full braking, reached at 10 m/s^3
    assert accel[-1] == pytest.approx(-8.0)
    assert accel.min() >= -8.0 - 1e-6, "never beyond full braking"
    assert np.all(np.abs(np.diff(accel, prepend=0.0)) <= 10.0 * DT + 1e-6), "the acceleration changes by at most j_max dt per step"
    assert commands[-1].speed_mps < SC.ego.speed_mps - 5.0
    assert all(c.signals.brake_light for c in commands[1:])


def test_a_second_fallback_after_recovering_is_reported_again() -> None:
    solver = SwitchableSolver()
    schedule = {1: True, 4: False, 7: True}

    def before(k: int) -> None:
        solver.failing = schedule.get(k, solver.failing)

    _, records, events = drive(AutomatedController(solver=solver), steps=9, before_step=before)
    assert [round(e.t_s, 1) for e in events if e.kind == "planner_fallback"] == [0.1, 0.7]
    assert [r.plan_status for r in records] == ["fallback"] * 3 + ["ok"] * 3 + ["fallback"] * 3


def test_a_faster_car_that_cut_in_too_close_makes_it_ease_off_not_brake_at_the_emergency_limit() -> None:
    """No plan keeps the 0.5 s headway to a car 6 m ahead (it is too close for a moment whatever the
    ego does), but the car is 5 m/s faster and pulls away: the least-risk plan (the same optimisation
    within the physical limits) brakes the least that keeps the gap from shrinking, far from the 9 m/s^2 emergency braking."""
    car = lambda t: vehicle("car", 300.0 + 4.8 / 2 + 6.0 + 4.5 / 2 + 32.0 * t, 1, 32.0)  # noqa: E731
    commands, records, events = drive(
        AutomatedController(),
        steps=10,
        others=lambda t: (car(t),),
        tracks=lambda t: {"car": track("car", car(t).s_m, 1, 32.0)},
    )
    fallbacks = [e for e in events if e.kind == "planner_fallback"]
    assert fallbacks and fallbacks[0].reason == "no safe plan" and "least-risk braking" in fallbacks[0].detail, fallbacks
    accel = end_accels(commands)
    assert accel.min() > -3.0, accel
    assert not any(c.signals.indicator_left and c.signals.indicator_right for c in commands), "no hazard lights: no emergency"


def test_a_slow_car_too_close_ahead_is_an_emergency() -> None:
    # 6 m ahead at 15 m/s against 27 m/s: only the hardest braking comes near restoring the gap
    car = lambda t: vehicle("car", 300.0 + 4.8 / 2 + 6.0 + 4.5 / 2 + 15.0 * t, 1, 15.0)  # noqa: E731
    commands, records, events = drive(
        AutomatedController(),
        steps=6,
        others=lambda t: (car(t),),
        tracks=lambda t: {"car": track("car", car(t).s_m, 1, 15.0)},
    )
    assert events[0].kind == "planner_fallback" and events[0].detail.endswith("emergency braking"), events
    accel = end_accels(commands)
    assert accel[0] == pytest.approx(-9.0), "SUMO's emergency limit of a car, within one step"
    assert accel.min() < -7.0
    assert commands[0].signals.indicator_left and commands[0].signals.indicator_right, "hazard lights"
