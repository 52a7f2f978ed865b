"""SUMO's conventions converted in one place.

SUMO reports a vehicle's position at its *front bumper* and its heading in *degrees clockwise from
north* (+y). Inside coop-sim a pose is the vehicle *centre* with yaw in *radians counter-clockwise
from +x*. Every conversion between the two lives here (round trip guarded by a property test).
"""

from __future__ import annotations

import math


def sumo_angle_to_yaw(angle_deg: float) -> float:
    """SUMO heading (degrees clockwise from north) -> yaw (radians CCW from +x), in (-pi, pi]."""
    yaw = math.radians(90.0 - angle_deg)
    if -math.pi < yaw <= math.pi:  # the common case, without trigonometry
        return yaw
    return math.atan2(math.sin(yaw), math.cos(yaw))


def yaw_to_sumo_angle(yaw_rad: float) -> float:
    """Yaw (radians CCW from +x) -> SUMO heading (degrees clockwise from north), in [0, 360)."""
    return (90.0 - math.degrees(yaw_rad)) % 360.0


def front_to_centre(x_front_m: float, y_front_m: float, yaw_rad: float, length_m: float) -> tuple[float, float]:
    """Front-bumper position -> centre position of a vehicle of ``length_m``."""
    half = 0.5 * length_m
    return x_front_m - half * math.cos(yaw_rad), y_front_m - half * math.sin(yaw_rad)


def centre_to_front(x_m: float, y_m: float, yaw_rad: float, length_m: float) -> tuple[float, float]:
    """Centre position -> front-bumper position of a vehicle of ``length_m``."""
    half = 0.5 * length_m
    return x_m + half * math.cos(yaw_rad), y_m + half * math.sin(yaw_rad)


def sumo_to_centre_pose(x_front_m: float, y_front_m: float, angle_deg: float, length_m: float) -> tuple[float, float, float]:
    """SUMO's (front bumper, heading) -> (centre x, centre y, yaw); the per-vehicle hot path."""
    yaw = sumo_angle_to_yaw(angle_deg)
    half = 0.5 * length_m
    return x_front_m - half * math.cos(yaw), y_front_m - half * math.sin(yaw), yaw
