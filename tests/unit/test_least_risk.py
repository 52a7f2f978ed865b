"""The least-risk problem's pieces on hand-built bounds: the relaxed bound and the braking need."""

from __future__ import annotations

import math

import numpy as np
import pytest

from coop_sim.planning.least_risk import braking_need, relaxed_bounds

TIMES = 0.5 * np.arange(1, 17)


def test_nothing_violated_now_leaves_the_bound_as_it_is_after_the_first_knot() -> None:
    upper = 50.0 + 20.0 * TIMES
    for now in (0.0, -3.0):
        out = relaxed_bounds(upper, now)
        assert out[0] == np.inf
        np.testing.assert_array_equal(out[1:], upper[1:])


def test_a_violation_now_is_allowed_until_the_last_knot_where_the_true_bound_holds() -> None:
    upper = 5.0 + 32.0 * TIMES
    out = relaxed_bounds(upper, 4.0)
    assert out[0] == np.inf, "the first knot is held by the ones after it"
    np.testing.assert_allclose(out[1:-1], upper[1:-1] + 4.0)
    assert out[-1] == upper[-1]
    assert upper[0] == 5.0 + 16.0, "the input is not changed"


def test_the_need_of_a_stopped_car_is_the_stopping_deceleration() -> None:
    # 50 m of room at 30 m/s: 30^2 / (2 * 50) = 9 m/s^2, stopping before the horizon's end
    assert braking_need(0.0, 30.0, TIMES, [np.full(len(TIMES), 50.0)]) == pytest.approx(9.0)


def test_a_leader_pulling_away_needs_nothing_and_one_behind_the_ego_is_unavoidable() -> None:
    assert braking_need(0.0, 27.0, TIMES, [3.0 + 32.0 * TIMES]) == 0.0
    assert braking_need(0.0, 27.0, TIMES, [np.full(len(TIMES), np.inf)]) == 0.0
    assert math.isinf(braking_need(10.0, 27.0, TIMES, [np.full(len(TIMES), 5.0)]))


def test_the_need_is_the_least_braking_that_keeps_every_knot() -> None:
    # a slower leader: the need found keeps every knot, 5 % less misses one
    upper = 40.0 + 20.0 * TIMES
    need = braking_need(0.0, 30.0, TIMES, [upper])
    assert 0.0 < need < 9.0

    def position(a: float) -> np.ndarray:
        t_stop = 30.0 / a
        t = np.minimum(TIMES, t_stop)
        return 30.0 * t - 0.5 * a * t * t

    assert np.all(position(need) <= upper + 1e-6)
    assert np.any(position(0.95 * need) > upper)


def test_the_need_with_the_headway_keeps_the_rows_the_planner_holds() -> None:
    # the planner's safety row: s + h v <= bound. A slower vehicle predicted to cut in 45 m ahead
    # at 1 s asks more with a 0.5 s headway than of the centre alone; a stopped car
    # 50 m ahead asks a little more than the 9 m/s^2 that stop the ego at it (at 3 s the ego, still
    # rolling, would be inside the headway)
    h = 0.5
    cut_in = np.where(TIMES < 1.0, np.inf, 45.0 + 20.0 * (TIMES - 1.0))
    stopped = np.full(len(TIMES), 50.0)

    def row(a: float) -> np.ndarray:
        t = np.minimum(TIMES, 30.0 / a)
        return 30.0 * t - 0.5 * a * t * t + h * np.maximum(30.0 - a * TIMES, 0.0)

    for upper in (cut_in, stopped):
        plain, with_headway = braking_need(0.0, 30.0, TIMES, [upper]), braking_need(0.0, 30.0, TIMES, [upper], headway_s=h)
        assert 0.0 < plain < with_headway, (plain, with_headway)
        assert np.all(row(with_headway) <= upper + 1e-6)
        assert np.any(row(0.95 * with_headway) > upper)
