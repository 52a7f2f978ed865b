"""The braking fallback (IDM behind the nearest leader) and the ego's constant-jerk kinematics."""

from __future__ import annotations

import itertools

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from coop_sim.planning.fallback import fallback_accel, integrate
from coop_sim.planning.inputs import EgoState
from tests.unit.builders import EGO_LENGTH_M, HIGHWAY, LANE_W, track

A_MAX, FULL_BRAKING = 1.5, -8.0


def ego(v: float, s: float = 300.0, lane: int = 1) -> EgoState:
    return EgoState(t_s=0.0, s_m=s, d_m=lane * LANE_W, v_mps=v, a_mps2=0.0, length_m=EGO_LENGTH_M, lane=lane)


def test_on_a_free_road_it_accelerates_towards_the_desired_speed() -> None:
    assert fallback_accel(ego(0.0), [], HIGHWAY, 30.0) == pytest.approx(A_MAX), "standing: IDM's full acceleration"
    a20 = fallback_accel(ego(20.0), [], HIGHWAY, 30.0)
    assert a20 == pytest.approx(A_MAX * (1 - (20 / 30) ** 4))
    a28 = fallback_accel(ego(28.0), [], HIGHWAY, 30.0)
    assert 0.0 < a28 < a20 < A_MAX, "less the closer it is to the desired speed"
    assert fallback_accel(ego(30.0), [], HIGHWAY, 30.0) == pytest.approx(0.0, abs=1e-12)
    assert fallback_accel(ego(33.0), [], HIGHWAY, 30.0) < 0.0, "too fast: slows down"


@settings(max_examples=100, deadline=None)
@given(v=st.floats(0.0, 45.0), desired=st.floats(1.0, 45.0))
def test_the_fallback_never_accelerates_harder_than_idm_allows(v: float, desired: float) -> None:
    assert fallback_accel(ego(v), [], HIGHWAY, desired) <= A_MAX + 1e-12


def test_a_stopped_car_close_ahead_gives_full_but_not_more_than_full_braking() -> None:
    # 20 m/s towards a standing car 10 m ahead (bumper to bumper): IDM wants far more than 8 m/s^2
    stopped = track("stopped", 300.0 + 0.5 * EGO_LENGTH_M + 10.0 + 2.25, 1, 0.0)
    assert fallback_accel(ego(20.0), [stopped], HIGHWAY, 30.0) == FULL_BRAKING
    # touching it (gap 0): still a finite full braking
    touching = track("stopped", 300.0 + 0.5 * EGO_LENGTH_M + 2.25, 1, 0.0)
    assert fallback_accel(ego(20.0), [touching], HIGHWAY, 30.0) == FULL_BRAKING


def test_braking_grows_as_the_stopped_car_gets_nearer() -> None:
    accels = [fallback_accel(ego(20.0), [track("stopped", 300.0 + gap, 1, 0.0)], HIGHWAY, 30.0) for gap in (400.0, 200.0, 120.0, 80.0)]
    assert all(b < a for a, b in itertools.pairwise(accels))
    assert accels[-1] < -3.0, "80 m ahead at 20 m/s: more than IDM's comfortable 3 m/s^2"
    assert all(a >= FULL_BRAKING for a in accels)


def test_a_leader_at_the_same_speed_far_ahead_hardly_matters() -> None:
    far = track("far", 300.0 + 300.0, 1, 25.0)
    free = fallback_accel(ego(25.0), [], HIGHWAY, 30.0)
    assert fallback_accel(ego(25.0), [far], HIGHWAY, 30.0) == pytest.approx(free, abs=0.05)


def test_vehicles_beside_or_behind_the_ego_are_ignored() -> None:
    free = fallback_accel(ego(20.0), [], HIGHWAY, 30.0)
    beside = track("beside", 310.0, 0, 0.0)
    behind = track("behind", 290.0, 1, 0.0)
    assert fallback_accel(ego(20.0), [beside, behind], HIGHWAY, 30.0) == pytest.approx(free)


def test_only_the_nearest_leader_counts() -> None:
    near = track("near", 360.0, 1, 20.0)
    stopped_beyond = track("beyond", 420.0, 1, 0.0)
    assert fallback_accel(ego(20.0), [near, stopped_beyond], HIGHWAY, 30.0) == pytest.approx(
        fallback_accel(ego(20.0), [near], HIGHWAY, 30.0)
    )


def test_integrate_is_exact_constant_jerk_kinematics() -> None:
    s, v, a = integrate(100.0, 20.0, 1.0, -2.0, 0.5)
    assert a == pytest.approx(1.0 - 2.0 * 0.5)
    assert v == pytest.approx(20.0 + 1.0 * 0.5 - 0.5 * 2.0 * 0.25)
    assert s == pytest.approx(100.0 + 20.0 * 0.5 + 0.5 * 1.0 * 0.25 - 2.0 * 0.125 / 6.0)


def test_a_braking_ego_stops_and_stays_stopped() -> None:
    s, v, a = integrate(100.0, 1.0, -8.0, 0.0, 0.5)  # would be -3 m/s at the end of the step
    assert v == 0.0 and a == 0.0
    assert 100.0 <= s <= 100.0 + 1.0 * 0.5, "it moves forward less than at its initial speed"
    s2, v2, a2 = integrate(s, v, -8.0, 0.0, 0.1)
    assert (s2, v2, a2) == (s, 0.0, 0.0), "stopped and asked to brake: it does not roll back"


@settings(max_examples=200, deadline=None)
@given(v=st.floats(0.0, 45.0), a=st.floats(-8.0, 2.5), jerk=st.floats(-10.0, 10.0), dt=st.floats(0.01, 0.5))
def test_integrate_never_gives_a_negative_speed(v: float, a: float, jerk: float, dt: float) -> None:
    _, v1, _ = integrate(0.0, v, a, jerk, dt)
    assert v1 >= 0.0


def test_a_step_that_ends_at_a_positive_speed_never_moves_the_ego_backwards() -> None:
    # 0.05 m/s, braking at 2.4 m/s^2 and releasing at 9.7 m/s^3 over a 0.5 s step (a valid step_length_s):
    # the speed would be 0.05 - 2.4 t + 4.85 t^2, negative from 0.02 s to 0.47 s
    s1, v1, _ = integrate(100.0, 0.05, -2.4, 9.7, 0.5)
    # it stops when the speed first reaches 0 (after about 0.02 s, about 0.5 mm on) and stays stopped
    assert v1 == 0.0
    assert 100.0 <= s1 <= 100.0 + 0.05 * 0.03
