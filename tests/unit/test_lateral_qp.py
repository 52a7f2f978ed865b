"""The lateral QP with the real Clarabel solver: the free lane change its weights give, re-planned
every 0.1 s as the controller does, and its limits."""

from __future__ import annotations

import numpy as np
import pytest

from coop_sim.planning.clarabel_solver import ClarabelSolver
from coop_sim.planning.lateral import Profile
from coop_sim.planning.lateral_qp import LateralLimits, LateralTemplate, build_lateral, violation

N, DT, LANE_M = 16, 0.5, 3.5
TPL = LateralTemplate(N, DT)
LIM = LateralLimits()


def solve(d0: float, rate0: float, accel0: float, **bounds: np.ndarray) -> Profile:
    lo = bounds.get("road_lo_m", np.full(N, -0.8))
    # as the joint planner: where the ego is, is allowed, and the target's settling margin
    hi = bounds.get("road_hi_m", np.full(N, max(LANE_M, d0) + LIM.target_margin_m))
    cap = np.full(N, 7.5)
    qp = build_lateral(
        TPL, d0_m=d0, rate0_mps=rate0, accel0_mps2=accel0, target_d_m=LANE_M, road_lo_m=lo, road_hi_m=hi,
        rate_lo_mps=np.zeros(N), rate_hi_mps=cap,
        vehicle_hi_m=bounds.get("vehicle_hi_m"),
    )  # fmt: skip
    res = ClarabelSolver().solve(qp)  # type: ignore[arg-type]
    assert res.ok, res.status
    x = res.x
    return Profile.of(
        TPL.times(), x[TPL.d(0) : TPL.d(N) + 1], x[TPL.r(0) : TPL.r(N) + 1], x[TPL.c(0) : TPL.c(N) + 1], from_d_m=0.0, to_d_m=LANE_M
    )


def test_a_free_lane_change_replanned_every_step_takes_what_the_weights_give_about_4_7_s() -> None:
    d, r, c, t = 0.0, 0.0, 0.0, 0.0
    ds, cs = [], []
    while t < 12.0:
        d_n, r_n, c_n = solve(d, r, c).at(0.1)
        d, r, c, t = float(d_n), float(r_n), float(c_n), t + 0.1
        ds.append(d)
        cs.append(c)
    ts, ds_a = 0.1 * np.arange(1, len(ds) + 1), np.array(ds)
    start = ts[np.argmax(ds_a >= 0.05)]
    end = ts[np.argmax(np.abs(ds_a - LANE_M) < 0.15)]
    assert 4.2 <= end - start <= 5.2, "about the 4.6 s mean Toledo & Zohar (2007) measured"
    # one way only, and never past the target's centre by more than the margin (the motion between
    # knots may settle a few millimetres beyond the knots' bounds)
    assert np.all(np.diff(ds_a) >= -1e-3)
    assert ds_a.max() <= LANE_M + LIM.target_margin_m + 0.01
    assert max(abs(x) for x in cs) <= LIM.accel_mps2


def test_the_plan_keeps_the_acceleration_and_jerk_limits_from_a_moving_start() -> None:
    prof = solve(1.0, 0.9, 0.6)
    c = np.asarray(prof.accel_mps2)
    assert np.abs(c).max() <= LIM.accel_mps2 + 1e-6
    assert np.abs(np.diff(c)).max() <= LIM.jerk_mps3 * DT + 1e-6


def test_a_vehicle_bound_holds_the_move_back_until_it_lifts() -> None:
    hold = np.full(N, np.inf)
    hold[:6] = 0.0  # blocked for the first 3 s
    prof = solve(0.0, 0.0, 0.0, vehicle_hi_m=hold)
    d = np.asarray(prof.d_m)
    assert violation(d[1:], np.full(N, -np.inf), hold) <= 1e-4
    assert prof.move_start_t_s == pytest.approx(3.0), "it sets off at the last knot it must wait"
    assert np.isfinite(prof.crossing_t_s)


def test_bad_input_is_refused_with_its_name() -> None:
    with pytest.raises(ValueError, match="d0_m"):
        build_lateral(TPL, d0_m=float("nan"), rate0_mps=0.0, accel0_mps2=0.0, target_d_m=LANE_M, road_lo_m=np.zeros(N),
                      road_hi_m=np.ones(N), rate_lo_mps=np.zeros(N), rate_hi_mps=np.ones(N))  # fmt: skip
    with pytest.raises(ValueError, match="shape"):
        build_lateral(TPL, d0_m=0.0, rate0_mps=0.0, accel0_mps2=0.0, target_d_m=LANE_M, road_lo_m=np.zeros(3),
                      road_hi_m=np.ones(N), rate_lo_mps=np.zeros(N), rate_hi_mps=np.ones(N))  # fmt: skip
