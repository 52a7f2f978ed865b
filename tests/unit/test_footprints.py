"""Conflicts on the vehicles' bodies: the geometry against shapely's polygons, side-by-side and
lane-change scenes in metres and seconds, and post-encroachment times."""

from __future__ import annotations

import math

import numpy as np
import pytest
import shapely
from hypothesis import given, settings
from hypothesis import strategies as st

from coop_sim.results.conflicts import ego_conflict, path_d_m, post_encroachment_times
from coop_sim.results.footprints import corners, half_extent_d_m, half_extent_s_m, lateral_gap_m
from tests.unit.builders import vehicle

LANE = 3.6  # the scene: two cars side by side, centres 3.6 m apart


def polygon(s: float, d: float, length: float, width: float, heading: float) -> shapely.Polygon:
    """The body as shapely builds it: a box turned about its centre."""
    from shapely import affinity

    return affinity.rotate(shapely.box(s - length / 2, d - width / 2, s + length / 2, d + width / 2), heading, use_radians=True)


@settings(max_examples=200, deadline=None)
@given(
    st.floats(-50, 50), st.floats(-8, 8), st.floats(3.0, 18.0), st.floats(1.5, 2.6), st.floats(-0.4, 0.4),
    st.floats(-8, 8), st.floats(3.0, 18.0), st.floats(1.5, 2.6), st.floats(-0.4, 0.4),
)  # fmt: skip
def test_the_bodies_projections_and_lateral_gap_are_shapelys(s, d1, l1, w1, h1, d2, l2, w2, h2) -> None:
    a, b = polygon(s, d1, l1, w1, h1), polygon(s + 1.0, d2, l2, w2, h2)
    for p, (d, length, width, h), centre_s in ((a, (d1, l1, w1, h1), s), (b, (d2, l2, w2, h2), s + 1.0)):
        s_lo, d_lo, s_hi, d_hi = shapely.bounds(p)
        assert d_hi - d == pytest.approx(half_extent_d_m(length, width, h), abs=1e-9)
        assert s_hi - centre_s == pytest.approx(half_extent_s_m(length, width, h), abs=1e-9)
        assert shapely.Polygon(corners(centre_s, d, length, width, h)).symmetric_difference(p).area < 1e-9
    # the gap between the projections onto d: shapely's distance between the two bands the bodies sweep along the road
    band = lambda p: shapely.box(-1e4, shapely.bounds(p)[1], 1e4, shapely.bounds(p)[3])  # noqa: E731
    ours = lateral_gap_m(d1, half_extent_d_m(l1, w1, h1), d2, half_extent_d_m(l2, w2, h2))
    assert max(ours, 0.0) == pytest.approx(shapely.distance(band(a), band(b)), abs=1e-9)
    if ours < -1e-6:
        assert shapely.intersects(band(a), band(b))


def test_two_cars_side_by_side_3_6_m_apart_are_no_conflict() -> None:
    ego = vehicle("ego", 300.0, 1, 30.0, d=LANE)
    for ahead_m in (0.5, 2.0, 10.0, 40.0):  # beside the ego, its centre ahead, and further ahead
        for speed in (10.0, 30.0):
            other = vehicle("car", 300.0 + ahead_m, 0, speed, d=0.0)
            assert ego_conflict(ego, [other], LANE, {"car": 0.0, "ego": 0.0}) is None, (ahead_m, speed)
    # a truck, the widest, 1.4 m from the ego's body across
    truck = vehicle("truck", 305.0, 0, 20.0, "truck", d=0.0)
    assert ego_conflict(ego, [truck], LANE, {}) is None


def test_following_at_the_leaders_speed_has_no_ttc_closing_has_one() -> None:
    from coop_sim.results.conflicts import CLOSING_MPS

    ego = vehicle("ego", 100.0, speed=22.0, d=0.0)
    settled = ego_conflict(ego, [vehicle("van", 130.0, speed=22.0 - 1e-4, d=0.0)], LANE, {})
    assert settled is not None and settled.leader_id == "van", "the van ahead in the ego's way is its leader"
    assert settled.ttc_s is None, "a residual speed difference is car-following, not a collision course"
    closing = ego_conflict(ego, [vehicle("van", 130.0, speed=22.0 - 2 * CLOSING_MPS, d=0.0)], LANE, {})
    assert closing is not None and closing.ttc_s == pytest.approx(closing.gap_m / (2 * CLOSING_MPS))


def test_a_car_moving_across_into_the_ego_s_lane_is_a_conflict_from_its_move_on() -> None:
    ego = vehicle("ego", 300.0, 1, 30.0, d=LANE)
    # 20 m ahead (bumpers about 15.4 m), 8 m/s slower, 1.0 m into its move towards the ego's lane
    car = vehicle("car", 320.0, 0, 22.0, d=1.0)
    still = ego_conflict(ego, [car], LANE, {"car": 0.0})
    assert still is None, "the same place, not moving across: no conflict"
    moving = ego_conflict(ego, [car], LANE, {"car": 1.2})
    assert moving is not None and moving.leader_id == "car"
    assert 0.0 < moving.lateral_gap_m < 1.0, "bodies apart now, the path meets the ego's"
    assert moving.ttc_s == pytest.approx(moving.gap_m / 8.0)
    assert moving.drac_mps2 == pytest.approx(0.5 * 64.0 / moving.gap_m)


def test_overlapping_lanes_during_a_lane_change_are_a_conflict() -> None:
    """The car half way across the line: its body inside the ego's lane band and the ego's body."""
    ego = vehicle("ego", 300.0, 1, 30.0, d=LANE)
    car = vehicle("car", 325.0, 0, 22.0, d=2.2)  # its left side at 3.1 + its heading's few cm, the ego's right side at 2.65
    c = ego_conflict(ego, [car], LANE, {"car": 1.2})
    assert c is not None and c.leader_id == "car" and c.lateral_gap_m < 0.0
    gap = c.gap_m
    assert c.ttc_s == pytest.approx(gap / 8.0) and c.thw_s == pytest.approx(gap / 30.0)


def test_a_car_beside_the_ego_moving_into_it_has_a_side_on_ttc() -> None:
    ego = vehicle("ego", 300.0, 1, 25.0, d=LANE)
    car = vehicle("car", 301.0, 0, 25.0, d=0.0)  # level, the same speed: no rear-end TTC at all
    c = ego_conflict(ego, [car], LANE, {"car": 1.0})
    assert c is not None and c.gap_m == 0.0
    # bodies 3.6 - 0.95 - 0.9 = 1.75 m apart, less its heading's 0.09 m, closed at 1 m/s
    assert c.ttc_s == pytest.approx(1.66, abs=PATH_STEP + 0.01)


PATH_STEP = 0.05


def test_the_plan_takes_the_ego_into_a_vehicle_s_lane() -> None:
    ego = vehicle("ego", 300.0, 1, 30.0, d=LANE)
    left = vehicle("left", 330.0, 2, 20.0, d=2 * LANE)
    assert ego_conflict(ego, [left], LANE, {}) is None
    c = ego_conflict(ego, [left], LANE, {}, plan_s_m=(300.0, 330.0, 360.0), plan_d_m=(LANE, 1.5 * LANE, 2 * LANE))
    assert c is not None and c.leader_id == "left" and c.ttc_s is not None


def test_a_lateral_path_stops_at_the_centre_of_the_lane_it_moves_to() -> None:
    d = path_d_m(np.array([0.5, 3.0, 3.6]), np.array([1.2, -1.0, 0.01]), np.array([0.0, 1.0, 10.0]), LANE)
    np.testing.assert_allclose(d, [[0.5, 1.7, 3.6], [3.0, 2.0, 0.0], [3.6, 3.6, 3.6]])


def run_series(ego_s, ego_d, car_s, car_d, dt=0.1):
    n = len(ego_s)
    ego = {"step": list(range(n)), "t_s": [dt * k for k in range(n)], "s_m": ego_s, "d_m": ego_d, "speed_mps": [30.0] * n,
           "length_m": 4.8, "width_m": 1.9}  # fmt: skip
    veh = {"step": list(range(n)), "vehicle_id": ["car"] * n, "s_m": car_s, "d_m": car_d, "speed_mps": [22.0] * n,
           "length_m": [4.5] * n, "width_m": [1.8] * n}  # fmt: skip
    return ego, veh


def test_the_pet_of_a_cut_in_is_the_time_the_ego_takes_to_where_the_car_s_rear_was() -> None:
    n = 60
    ego_s = [300.0 + 3.0 * k for k in range(n)]
    car_s = [330.0 + 2.2 * k for k in range(n)]
    car_d = [min(1.2 * 0.1 * k, LANE) for k in range(n)]  # across from lane 0's centre at 1.2 m/s
    ego, veh = run_series(ego_s, [LANE] * n, car_s, car_d)
    (enc,) = post_encroachment_times(ego, veh)
    k = round(enc.t_s / 0.1)
    assert not enc.ego_first and 1.0 < enc.t_s < 1.6, "the bodies meet across after about 1.3 s"
    h = math.atan2(1.2, 22.0)
    rear = car_s[k] - 0.5 * (4.5 * math.cos(h) + 1.8 * math.sin(h))
    assert enc.pet_s == pytest.approx((rear - (ego_s[k] + 2.4)) / 30.0, abs=1e-6)


def test_an_encroachment_beside_the_ego_has_a_pet_of_zero_and_none_without_one() -> None:
    n = 30
    ego, veh = run_series([300.0 + 2.2 * k for k in range(n)], [LANE] * n, [301.0 + 2.2 * k for k in range(n)],
                          [min(1.2 * 0.1 * k, LANE) for k in range(n)])  # fmt: skip
    (enc,) = post_encroachment_times(ego, veh)
    assert enc.pet_s == 0.0
    # side by side 3.6 m apart all along: no encroachment, no PET
    ego, veh = run_series([300.0 + 2.2 * k for k in range(n)], [LANE] * n, [301.0 + 2.2 * k for k in range(n)], [0.0] * n)
    assert post_encroachment_times(ego, veh) == []


def test_a_body_touching_the_ego_s_beside_it_is_a_contact_and_the_ramp_and_behind_are_ignored() -> None:
    ego = vehicle("ego", 300.0, 1, 30.0, d=LANE)
    touching = vehicle("t", 303.0, 2, 25.0, d=4.5)  # its right side at 3.6 m, the ego's left at 4.55 m
    c = ego_conflict(ego, [touching], LANE, {})
    assert c is not None and c.gap_m == 0.0 and c.ttc_s == 0.0 and c.drac_mps2 is None and c.lateral_gap_m < 0.0
    ramp = vehicle("r", 320.0, -1, 20.0, on_ramp=True, d=LANE)
    behind = vehicle("h", 290.0, 1, 35.0, d=LANE)
    assert ego_conflict(ego, [ramp, behind], LANE, {}) is None
    standing = ego_conflict(vehicle("ego", 300.0, 1, 0.0, d=LANE), [vehicle("x", 330.0, 1, 10.0, d=LANE)], LANE, {})
    assert standing is not None and standing.ttc_s is None and standing.thw_s is None and standing.drac_mps2 == 0.0
