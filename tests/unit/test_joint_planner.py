"""The joint planner on hand-built scenes with the real Clarabel solver: the lateral profile is an
outcome of the optimisation (when a lane change starts, how fast it crosses, whether it waits), and
it keeps every limit."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from coop_sim.planning.clarabel_solver import ClarabelSolver
from coop_sim.planning.inputs import EgoState
from coop_sim.planning.joint import JointConfig, JointPlanner
from coop_sim.planning.lateral import Candidate
from coop_sim.planning.occupancy import EGO_WIDTH_M
from tests.unit.builders import EGO_LENGTH_M, HIGHWAY, LANE_W, prediction, track

DESIRED = 30.0
CFG = JointConfig()
LIM = CFG.lateral_limits


def planner() -> JointPlanner:
    return JointPlanner(HIGHWAY, CFG, DESIRED, ClarabelSolver())


def ego_state(s: float = 300.0, lane: int = 0, v: float = 25.0, t: float = 0.0, d: float | None = None, **lat: float) -> EgoState:
    return EgoState(t_s=t, s_m=s, d_m=lane * LANE_W if d is None else d, v_mps=v, a_mps2=0.0, length_m=EGO_LENGTH_M, lane=lane, **lat)


def change(tick, name: str = "change_left") -> Candidate:
    return next(r.candidate for r in tick.all if r.candidate.name == name)


def fine(cand: Candidate, t0: float) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """(times, d, lateral speed, lateral acceleration) of a candidate's profile every 0.05 s."""
    prof = cand.lateral.profile
    assert prof is not None, "the joint planner shapes every lane change"
    t = t0 + np.arange(0.0, 8.0 + 1e-9, 0.05)
    d, r, c = prof.at(t)
    return t, d, r, c


def assert_within_limits(cand: Candidate, ego: EgoState) -> None:
    prof = cand.lateral.profile
    assert prof is not None
    c = np.asarray(prof.accel_mps2)
    assert np.abs(c).max() <= LIM.accel_mps2 + 1e-5, "lateral acceleration limit"
    assert np.abs(np.diff(c)).max() <= LIM.jerk_mps3 * CFG.knot_dt_s + 1e-5, "lateral jerk limit"
    d = np.asarray(prof.d_m)
    lanes = sorted((HIGHWAY.lane_centre_d(cand.lateral.origin_lane), HIGHWAY.lane_centre_d(cand.lateral.to_lane)))
    margin = 0.5 * (HIGHWAY.lane_width_m - EGO_WIDTH_M)
    assert d.min() >= min(lanes[0] - margin, ego.d_m) - 1e-5 and d.max() <= max(lanes[1] + margin, ego.d_m) + 1e-5, "lane bounds"
    if cand.lateral.kind == "change":
        held = np.asarray(prof.t_s) <= cand.lateral.decided_t_s + CFG.indicator_lead_s + 1e-9
        assert np.allclose(d[held], ego.d_m, atol=1e-5), "no lateral move before the indicator's lead is over"


def test_a_free_lane_change_moves_after_the_indicator_lead_within_the_limits_and_takes_what_the_weights_give() -> None:
    p = planner()
    ego = ego_state()
    tick = p.plan(ego, None, prediction(), [track("slow", 340.0, 0, 15.0)])
    assert tick.chosen is not None and tick.chosen.candidate.name == "change_left"
    cand = tick.chosen.candidate
    assert_within_limits(cand, ego)
    lat = cand.lateral
    assert lat.move_start_t_s >= ego.t_s + CFG.indicator_lead_s, "the indicator goes on 3 s before the lateral move"
    assert lat.move_start_t_s <= ego.t_s + CFG.indicator_lead_s + 1.0, "and the move follows it"
    assert lat.profile.crossing_t_s < ego.t_s + 8.0, "it crosses within the horizon"
    assert tick.d_plan_m[-1] > LANE_W - 0.5, "nearly in the target lane by the horizon's end"
    assert set(tick.cost_terms) >= {"utility", "comfort", "safety", "lateral", "behaviour"}


def test_a_lane_change_waits_while_a_vehicle_occupies_the_target_gap_and_goes_when_it_opens() -> None:
    p = planner()
    ego = ego_state()
    slow = track("slow", 360.0, 0, 20.0)
    free = p.plan(ego, None, prediction(), [slow])
    # a car passing in the target lane, 10 m behind the ego and 8 m/s faster: the gap behind it
    # opens within the horizon
    passing = track("passing", 290.0, 1, 33.0)
    taken = planner().plan(ego, None, prediction(), [slow, passing])
    c_free, c_taken = change(free), change(taken)
    assert c_taken.lateral.move_start_t_s > c_free.lateral.move_start_t_s + 0.4, "the move starts later"
    t, d, _, _ = fine(c_taken, ego.t_s)
    # while the passing car is beside the ego (its rear not yet 0.5 s and 3 m ahead), the ego's body
    # stays in its lane
    s_ego = ego.s_m + ego.v_mps * (t - ego.t_s)  # about: the ego barely changes speed in 8 s here
    beside = passing.s_m + passing.speed_mps * (t - ego.t_s) - 0.5 * (passing.length_m + EGO_LENGTH_M) < s_ego
    assert (d[beside] <= 0.5 * LANE_W - 0.5 * EGO_WIDTH_M + 0.05).all(), "no part of the ego in the target lane beside the car"
    assert np.isfinite(c_taken.lateral.profile.crossing_t_s), "and it goes once the gap is open"
    assert_within_limits(c_taken, ego)


def test_a_vehicle_appearing_beside_the_ego_mid_change_makes_it_abort() -> None:
    p = planner()
    ego0 = ego_state()
    tick0 = p.plan(ego0, None, prediction(), [track("slow", 340.0, 0, 15.0)])
    current = tick0.chosen.candidate.lateral
    assert current.kind == "change"
    # 1 s into the lateral move, before the line
    t = current.move_start_t_s + 1.0
    d = current.d_at(t, HIGHWAY)
    assert 0.05 < d < 0.5 * LANE_W
    ego = ego_state(s=300.0 + 25.0 * t, t=t, d=d, d_rate_mps=current.d_rate_at(t, HIGHWAY), d_accel_mps2=current.d_accel_at(t, HIGHWAY))
    beside = track("beside", ego.s_m - 1.0, 1, 25.5)
    tick = p.plan(ego, current, prediction(t), [track("slow", 340.0 + 15.0 * t, 0, 15.0), beside])
    assert tick.chosen is not None and tick.chosen.candidate.name == "abort", [
        (r.candidate.name, r.ok, r.lateral_slack_m) for r in tick.all
    ]
    t_f, d_f, _, _ = fine(tick.chosen.candidate, t)
    assert d_f[-1] < 0.2, "back to the origin lane's centre"


@pytest.mark.parametrize("seed", range(30))
def test_every_shaped_plan_keeps_the_lane_lateral_acceleration_jerk_and_speed_limits_on_random_scenes(seed: int) -> None:
    rng = np.random.default_rng(seed)
    lane = int(rng.integers(0, 3))
    v = float(rng.uniform(5.0, 35.0))
    ego = ego_state(lane=lane, v=v)
    tracks = [
        track(f"v{k}", 300.0 + float(rng.uniform(-40.0, 120.0)), int(rng.integers(0, 3)), float(rng.uniform(0.0, 35.0)))
        for k in range(int(rng.integers(0, 6)))
    ]
    tracks = [tr for tr in tracks if not (tr.lane == lane and abs(tr.s_m - ego.s_m) < 8.0)]  # not on top of the ego
    p = planner()
    tick = p.plan(ego, None, prediction(), tracks)
    lim = p.limits
    names = [r.candidate.name for r in tick.all]
    repeat = next((k for k in range(1, len(names)) if names[k] in names[:k]), len(names))
    comfort_pass = tick.all[:repeat]  # the least-risk pass follows, within the physical limits
    for r in comfort_pass:
        if r.candidate.lateral.profile is not None:
            assert_within_limits(r.candidate, ego)
            prof = r.candidate.lateral.profile
            # the heading limit: lateral speed within tan(14 deg) of the planned speed (or the floor)
            assert np.abs(prof.rate_mps).max() <= max(LIM.heading_tan * lim.v_max_mps, LIM.min_cap_mps) + 1e-5
        for _, res in r.results:
            if res.ok:
                tpl = p.templates[bool(res.x.size > p.templates[False].n_vars)]
                a = res.x[tpl.a(0) : tpl.a(tpl.n_knots) + 1]
                vel = res.x[tpl.v(0) : tpl.v(tpl.n_knots) + 1]
                assert np.abs(np.diff(a)[1:]).max(initial=0.0) <= lim.j_max_mps3 * tpl.dt_s + 1e-4, "longitudinal jerk"
                assert a[1:].min() >= lim.a_min_mps2 - 1e-4 and a[1:].max() <= lim.a_max_mps2 + 1e-4
                assert vel.min() >= -1e-4 and vel.max() <= lim.v_max_mps + 1e-4


def test_the_joint_planner_takes_a_plain_planner_config() -> None:
    from coop_sim.planning.inputs import PlannerConfig

    p = JointPlanner(HIGHWAY, dataclasses.replace(PlannerConfig(), lane_change_cost=20.0), DESIRED, ClarabelSolver())
    assert isinstance(p.config, JointConfig) and p.config.lane_change_cost == 20.0
