"""SUMO's conventions: round trips and the fixed points that pin the convention down."""

import math

import pytest
from hypothesis import given
from hypothesis import strategies as st

from coop_sim.sim import sumo_frames as frames
from coop_sim.world.road import Corridor

angles = st.floats(min_value=-720.0, max_value=720.0, allow_nan=False)
yaws = st.floats(min_value=-math.pi + 1e-9, max_value=math.pi, allow_nan=False)
coords = st.floats(min_value=-1e5, max_value=1e5, allow_nan=False)
lengths = st.floats(min_value=0.5, max_value=30.0)


@pytest.mark.parametrize(
    ("angle_deg", "yaw_rad"),
    [(90.0, 0.0), (0.0, math.pi / 2), (180.0, -math.pi / 2), (270.0, math.pi)],
)
def test_sumo_heading_fixed_points(angle_deg: float, yaw_rad: float) -> None:
    # SUMO: 0 deg = north (+y), clockwise; 90 deg = east (+x)
    yaw = frames.sumo_angle_to_yaw(angle_deg)
    assert math.isclose(math.cos(yaw), math.cos(yaw_rad), abs_tol=1e-12)
    assert math.isclose(math.sin(yaw), math.sin(yaw_rad), abs_tol=1e-12)
    assert math.isclose(frames.yaw_to_sumo_angle(yaw_rad) % 360.0, angle_deg % 360.0, abs_tol=1e-9)


@given(yaws)
def test_yaw_round_trip(yaw: float) -> None:
    back = frames.sumo_angle_to_yaw(frames.yaw_to_sumo_angle(yaw))
    assert math.isclose(math.cos(back), math.cos(yaw), abs_tol=1e-9)
    assert math.isclose(math.sin(back), math.sin(yaw), abs_tol=1e-9)


@given(angles)
def test_angle_round_trip(angle: float) -> None:
    assert math.isclose(frames.yaw_to_sumo_angle(frames.sumo_angle_to_yaw(angle)), angle % 360.0, abs_tol=1e-9) or math.isclose(
        abs(frames.yaw_to_sumo_angle(frames.sumo_angle_to_yaw(angle)) - angle % 360.0), 360.0, abs_tol=1e-9
    )


@given(coords, coords, yaws, lengths)
def test_front_centre_round_trip(x: float, y: float, yaw: float, length: float) -> None:
    xf, yf = frames.centre_to_front(x, y, yaw, length)
    assert math.isclose(math.hypot(xf - x, yf - y), length / 2, rel_tol=1e-9, abs_tol=1e-6)
    xc, yc = frames.front_to_centre(xf, yf, yaw, length)
    assert math.isclose(xc, x, abs_tol=1e-6) and math.isclose(yc, y, abs_tol=1e-6)


def test_front_is_ahead_along_heading() -> None:
    # a 4 m car heading east with its centre at the origin has its front bumper at x = +2
    assert frames.centre_to_front(0.0, 0.0, frames.sumo_angle_to_yaw(90.0), 4.0) == pytest.approx((2.0, 0.0))


CORRIDOR = Corridor(x0_m=0.0, y0_m=-8.75, lane_width_m=3.5, main_lanes=3, length_m=3000.0, has_ramp=True, lane_end_s_m={})


@given(coords, coords)
def test_road_round_trip(x: float, y: float) -> None:
    s, d = CORRIDOR.to_road(x, y)
    assert CORRIDOR.to_world(s, d) == pytest.approx((x, y))


def test_lanes_of_d() -> None:
    assert [CORRIDOR.lane_of_d(d) for d in (-3.5, -1.0, 0.0, 1.7, 3.5, 7.0, 20.0, -20.0)] == [-1, 0, 0, 0, 1, 2, 2, -1]
