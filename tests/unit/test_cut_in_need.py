"""The kinematic need of a cut-in, and the cut-in columns of the events beside the braking applied."""

from __future__ import annotations

import math

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from coop_sim.results.metrics import (
    NEED_CAP_MPS2,
    SAFE_STANDSTILL_GAP_M,
    SAFE_TIME_GAP_S,
    cut_in_columns,
    entry_s,
    need_decel_mps2,
    summarise,
)
from tests.unit.builders import LANE_W, vehicle


def test_without_a_headway_and_from_now_on_the_need_is_the_classical_deceleration_to_avoid_the_crash() -> None:
    # closing at dv over a gap g down to the standstill gap s0: dv^2 / (2 (g - s0))
    got = need_decel_mps2(40.0, 30.0, 20.0, 0.0, enter_s=0.0, t_safe_s=0.0, standstill_gap_m=3.0)
    assert got == pytest.approx(100.0 / (2 * 37.0), abs=2e-3)


def keeps_safe_gap(gap: float, v_ego: float, v_lead: float, decel: float, enter: float = 0.0) -> bool:
    """Brute force, step by step: the ego braking at ``decel`` to a stop keeps the safe gap behind a
    leader at constant speed from ``enter`` on."""
    s_ego, v, s_lead, t = 0.0, v_ego, gap, 0.0
    while t <= 20.0:
        if t >= enter and s_lead - s_ego < SAFE_STANDSTILL_GAP_M + SAFE_TIME_GAP_S * v - 1e-6:
            return False
        dt = 0.001
        dv = min(decel * dt, v)
        s_ego += (v - 0.5 * dv) * dt
        v -= dv
        s_lead += v_lead * dt
        t += dt
    return True


def test_a_van_merging_far_ahead_needs_gentle_braking_and_no_less() -> None:
    # 50 m ahead, closing at 7 m/s: well under 1 m/s^2, and 0.05 m/s^2 less does not keep the gap
    need = need_decel_mps2(50.0, 30.0, 23.0, 0.0)
    assert 0.3 < need < 1.0
    assert keeps_safe_gap(50.0, 30.0, 23.0, need + 0.01) and not keeps_safe_gap(50.0, 30.0, 23.0, need - 0.05)


def test_the_safe_gap_is_the_metrics_own_2_m_and_half_a_second() -> None:
    # standing behind a stopped car 10 m ahead: a 2 m standstill gap leaves 8 m to stop from 10 m/s
    # plus 0.5 s of speed: v^2 / (2 (8 - 0.5 v))... solved by the bisection within its tolerance
    need = need_decel_mps2(10.0, 10.0, 0.0, 0.0)
    assert keeps_safe_gap(10.0, 10.0, 0.0, need + 0.01) and not keeps_safe_gap(10.0, 10.0, 0.0, need - 0.05)
    assert (SAFE_STANDSTILL_GAP_M, SAFE_TIME_GAP_S) == (2.0, 0.5)


def test_a_faster_vehicle_needs_nothing_an_accelerating_one_no_less_a_braking_one_more() -> None:
    assert need_decel_mps2(25.0, 28.0, 32.0, 0.0) == 0.0
    assert need_decel_mps2(25.0, 30.0, 22.0, 2.0) == need_decel_mps2(25.0, 30.0, 22.0, 0.0), "no credit for accelerating"
    assert need_decel_mps2(25.0, 30.0, 22.0, -2.0) > need_decel_mps2(25.0, 30.0, 22.0, 0.0)


def test_a_vehicle_that_reaches_the_ego_later_needs_less() -> None:
    assert need_decel_mps2(18.0, 30.0, 22.0, 0.0, enter_s=1.0) < need_decel_mps2(18.0, 30.0, 22.0, 0.0) < NEED_CAP_MPS2


def test_entry_is_when_the_bodies_first_overlap_laterally() -> None:
    # a car moving left from the centre of lane 0 at 1.2 m/s towards the ego centred in lane 1
    path = [(0.1 * k, vehicle("car", 340.0 + 2.2 * k, 0, 22.0, d=min(1.2 * 0.1 * k, LANE_W))) for k in range(40)]
    enter = entry_s(LANE_W, 1.9, 4.8, path)
    # bodies 3.5 - 0.95 - 0.9 = 1.65 m apart, closed at 1.2 m/s (less the heading's few cm): about 1.3 s
    assert enter is not None and 1.2 <= enter <= 1.4
    # a car that stops moving across 1 m short of the ego's body never enters
    stays = [(0.1 * k, vehicle("car", 340.0, 0, 22.0, d=min(0.12 * k, 0.65))) for k in range(40)]
    assert entry_s(LANE_W, 1.9, 4.8, stays) is None


def test_no_braking_restores_a_gap_already_gone() -> None:
    assert need_decel_mps2(-3.0, 30.0, 10.0, 0.0) == NEED_CAP_MPS2


@settings(max_examples=80, deadline=None)
@given(st.floats(0.0, 120.0), st.floats(0.0, 40.0), st.floats(0.0, 40.0), st.floats(-4.0, 3.0))
def test_the_need_is_the_least_deceleration_that_keeps_the_safe_gap(gap, v_ego, v_lead, a_lead) -> None:
    need = need_decel_mps2(gap, v_ego, v_lead, a_lead)
    assert 0.0 <= need <= NEED_CAP_MPS2 and math.isfinite(need)
    # more gap never needs more
    assert need_decel_mps2(gap + 10.0, v_ego, v_lead, a_lead) <= need + 1e-3


def test_the_cut_in_columns_give_the_need_at_the_start_and_the_braking_after_it() -> None:
    # the ego at 30 m/s in lane 1; the van starts its cut-in at step 3, 25 m ahead (bumpers) at 22 m/s,
    # its body already reaching into the ego's (d = 2.0: 0.55 m of lateral overlap)
    ego = {
        "step": [1, 2, 3, 4, 5, 6],
        "t_s": [0.1 * k for k in range(1, 7)],
        "s_m": [300.0 + 3.0 * k for k in range(6)],
        "d_m": [LANE_W] * 6,
        "lane": [1] * 6,
        "speed_mps": [30.0] * 6,
        "accel_mps2": [-0.5, 0.0, 0.0, -1.0, -3.5, -2.0],
    }
    van = vehicle("van", 306.0 + 2.4 + 25.0 + 2.75, 0, 22.0, "van", d=2.0)
    events = {
        "step": [2, 3, 5],
        "t_s": [0.2, 0.3, 0.5],
        "kind": ["manoeuvre", "cut_in_start", "lane_change_start"],
        "vehicle_id": ["van", "van", "ego"],
        "direction": ["left", "left", "left"],
    }
    need, braking = cut_in_columns(events, ego, lambda step, vid: van if vid == "van" else None, 4.8, 1.9)
    assert need[0] is None and need[2] is None and braking[0] is None
    assert need[1] == pytest.approx(need_decel_mps2(25.0, 30.0, 22.0, 0.0))
    assert braking[1] == 3.5, "the strongest braking from the cut-in's start on"
    # a cut-in whose body stays out of the ego's (into another lane than the ego's) needs nothing
    beside = vehicle("van", 340.0, 2, 22.0, "van", d=2 * LANE_W)
    need, _ = cut_in_columns(events, ego, lambda step, vid: beside, 4.8, 1.9)
    assert need[1] == 0.0


def test_the_summary_has_the_largest_need_and_nan_without_a_cut_in() -> None:
    ego = {"t_s": [0.1, 0.2], "speed_mps": [30.0, 30.0], "accel_mps2": [0.0, 0.0], "ttc_s": [math.inf] * 2, "thw_s": [math.inf] * 2,
           "drac_mps2": [0.0] * 2}  # fmt: skip
    base = {"t_s": [0.1, 0.2], "kind": ["cut_in_start", "cut_in_start"], "vehicle_id": ["a", "b"], "redundant": [None, None]}
    assert summarise(ego, {**base, "cut_in_need_decel_mps2": [1.5, 4.25]}, 0.1)["peak_need_decel_mps2"] == 4.25
    none = {"t_s": [], "kind": [], "vehicle_id": [], "redundant": [], "cut_in_need_decel_mps2": []}
    assert math.isnan(summarise(ego, none, 0.1)["peak_need_decel_mps2"])
