"""SUMO's conventions converted in one place.

SUMO reports a vehicle's position at its *front bumper* and its heading in *degrees clockwise from
north* (+y). Inside coop-sim a pose is the vehicle *centre* with yaw in *radians counter-clockwise
from +x*. Every conversion between the two lives here (round trip guarded by a property test).

Road coordinates: the corridors of ``sumo_nets/`` are straight along +x, so ``s = x - x0`` and
``d = y - y0`` where ``(x0, y0)`` is the start of the centre line of main lane 0.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any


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


@dataclass(frozen=True, slots=True, kw_only=True)
class Corridor:
    """Geometry of a straight highway corridor in world coordinates."""

    x0_m: float
    """x of the corridor start."""
    y0_m: float
    """y of the centre line of main lane 0 (the rightmost main lane)."""
    lane_width_m: float
    main_lanes: int
    length_m: float
    has_ramp: bool
    lane_end_s_m: dict[int, float]
    """Where each corridor lane ends (main lanes: the corridor end; -1: the acceleration lane end)."""
    lane_start_s_m: dict[int, float] = field(default_factory=dict)
    """Where each corridor lane starts (main lanes: 0; -1: the start of the acceleration lane)."""
    ramp_sd_m: tuple[tuple[float, float], ...] = ()
    """Centre line of the entrance ramp before its acceleration lane, in road coordinates (s, d)."""

    @property
    def min_lane(self) -> int:
        return -1 if self.has_ramp else 0

    def to_road(self, x_m: float, y_m: float) -> tuple[float, float]:
        """World (x, y) -> road (s, d)."""
        return x_m - self.x0_m, y_m - self.y0_m

    def to_world(self, s_m: float, d_m: float) -> tuple[float, float]:
        """Road (s, d) -> world (x, y)."""
        return s_m + self.x0_m, d_m + self.y0_m

    def lane_centre_d(self, lane: int) -> float:
        """Lateral offset of a corridor lane's centre line."""
        return lane * self.lane_width_m

    def lane_of_d(self, d_m: float) -> int:
        """The corridor lane whose centre is nearest to ``d_m`` (clamped to existing lanes)."""
        lane = round(d_m / self.lane_width_m)
        return max(self.min_lane, min(self.main_lanes - 1, lane))

    def lane_exists(self, lane: int) -> bool:
        return self.min_lane <= lane < self.main_lanes


def corridor_to_dict(c: Corridor) -> dict[str, object]:
    """A corridor as plain JSON data (result-file metadata, HMI scene messages)."""
    return {
        "x0_m": c.x0_m, "y0_m": c.y0_m, "lane_width_m": c.lane_width_m, "main_lanes": c.main_lanes,
        "length_m": c.length_m, "has_ramp": c.has_ramp,
        "lane_end_s_m": {str(k): v for k, v in c.lane_end_s_m.items()},
        "lane_start_s_m": {str(k): v for k, v in c.lane_start_s_m.items()},
        "ramp_sd_m": [list(p) for p in c.ramp_sd_m],
    }  # fmt: skip


def corridor_from_dict(d: dict[str, Any]) -> Corridor:
    """The inverse of :func:`corridor_to_dict`."""
    return Corridor(
        x0_m=float(d["x0_m"]), y0_m=float(d["y0_m"]), lane_width_m=float(d["lane_width_m"]), main_lanes=int(d["main_lanes"]),
        length_m=float(d["length_m"]), has_ramp=bool(d["has_ramp"]),
        lane_end_s_m={int(k): float(v) for k, v in d["lane_end_s_m"].items()},
        lane_start_s_m={int(k): float(v) for k, v in d.get("lane_start_s_m", {}).items()},
        ramp_sd_m=tuple((float(p[0]), float(p[1])) for p in d.get("ramp_sd_m", [])),
    )  # fmt: skip
