"""The driver's display model: eye point and screen panels in the ego frame, pixels <-> rays.

Ego frame: origin at the ego's centre on the ground, x forward, y left, z up (metres). The default
set-up is the paper's: three 50-inch 16:9 panels of 1920x1080 pixels around the driver, about
160 degrees field of view. A gaze sample (panel, pixel) is a 3-D point on its panel; the gaze ray
goes from the eye point through it and is turned into the world frame with the ego pose. The
inverse maps a world point to (panel, pixel) — the virtual driver uses it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

INCH_M = 0.0254


@dataclass(frozen=True, slots=True, kw_only=True)
class Panel:
    name: str
    centre: tuple[float, float, float]
    """Panel centre in the ego frame (m)."""
    right: tuple[float, float, float]
    """Unit vector of increasing pixel x."""
    down: tuple[float, float, float]
    """Unit vector of increasing pixel y."""
    width_m: float
    height_m: float
    width_px: int = 1920
    height_px: int = 1080

    def point(self, x_px: float, y_px: float) -> np.ndarray:
        c, r, d = (np.asarray(v) for v in (self.centre, self.right, self.down))
        return c + (x_px / self.width_px - 0.5) * self.width_m * r + (y_px / self.height_px - 0.5) * self.height_m * d

    def pixel(self, p: np.ndarray) -> tuple[float, float]:
        c, r, d = (np.asarray(v) for v in (self.centre, self.right, self.down))
        rel = p - c
        return (float(rel @ r) / self.width_m + 0.5) * self.width_px, (float(rel @ d) / self.height_m + 0.5) * self.height_px

    @property
    def normal(self) -> np.ndarray:
        """Towards the viewer."""
        return np.cross(np.asarray(self.down), np.asarray(self.right))


def default_panels(
    eye: tuple[float, float, float] = (0.0, 0.35, 1.2), diagonal_in: float = 50.0, distance_m: float = 1.1
) -> tuple[Panel, ...]:
    """Three 16:9 panels, the centre one ahead of the eye at ``distance_m``, the side ones turned
    about the eye's vertical axis so their inner edges touch (about 160 degrees in all)."""
    diag = diagonal_in * INCH_M
    width = diag * 16 / math.hypot(16, 9)
    height = diag * 9 / math.hypot(16, 9)
    half_angle = math.atan2(width / 2, distance_m)  # each panel spans 2 * half_angle as seen from the eye
    panels = []
    for name, k in (("left", 1), ("centre", 0), ("right", -1)):
        heading = 2 * half_angle * k  # turn of the panel's axis about the eye, CCW (left positive)
        fwd = np.array([math.cos(heading), math.sin(heading), 0.0])
        right = np.array([math.sin(heading), -math.cos(heading), 0.0])
        centre = np.asarray(eye) + distance_m * fwd
        panels.append(Panel(name=name, centre=tuple(centre), right=tuple(right), down=(0.0, 0.0, -1.0), width_m=width, height_m=height))
    return tuple(panels)


@dataclass(frozen=True, slots=True, kw_only=True)
class Display:
    eye: tuple[float, float, float] = (0.0, 0.35, 1.2)
    """Eye point in the ego frame: the driver sits left of the centre line, eyes 1.2 m up."""
    panels: tuple[Panel, ...] = field(default_factory=default_panels)

    def panel(self, name: str) -> Panel:
        for p in self.panels:
            if p.name == name:
                return p
        raise KeyError(f"no panel {name!r}; panels: {', '.join(p.name for p in self.panels)}")

    @property
    def field_of_view_deg(self) -> float:
        eye = np.asarray(self.eye)
        angles = []
        for p in self.panels:
            for x in (0.0, p.width_px):
                v = p.point(x, p.height_px / 2) - eye
                angles.append(math.degrees(math.atan2(v[1], v[0])))
        return max(angles) - min(angles)

    def ray_ego(self, panel: str, x_px: float, y_px: float) -> tuple[np.ndarray, np.ndarray]:
        """Origin and unit direction of the gaze ray in the ego frame."""
        eye = np.asarray(self.eye)
        d = self.panel(panel).point(x_px, y_px) - eye
        return eye, d / np.linalg.norm(d)

    def ray_world(
        self, panel: str, x_px: float, y_px: float, ego_x_m: float, ego_y_m: float, ego_yaw_rad: float
    ) -> tuple[np.ndarray, np.ndarray]:
        """Origin and unit direction of the gaze ray in the world frame (z up, ground at 0)."""
        o, d = self.ray_ego(panel, x_px, y_px)
        return to_world(o, ego_x_m, ego_y_m, ego_yaw_rad), rotate(d, ego_yaw_rad)

    def project(self, point_world: np.ndarray, ego_x_m: float, ego_y_m: float, ego_yaw_rad: float) -> tuple[str, float, float] | None:
        """(panel, x_px, y_px) where the driver sees a world point, or None if off the screens."""
        p = to_ego(np.asarray(point_world, dtype=float), ego_x_m, ego_y_m, ego_yaw_rad)
        eye = np.asarray(self.eye)
        d = p - eye
        for panel in self.panels:
            n = panel.normal
            denom = float(d @ n)
            if abs(denom) < 1e-12:
                continue
            t = float((np.asarray(panel.centre) - eye) @ n) / denom
            if t <= 0:
                continue
            x, y = panel.pixel(eye + t * d)
            if 0 <= x <= panel.width_px and 0 <= y <= panel.height_px:
                return panel.name, x, y
        return None


def rotate(v: np.ndarray, yaw: float) -> np.ndarray:
    c, s = math.cos(yaw), math.sin(yaw)
    return np.array([c * v[0] - s * v[1], s * v[0] + c * v[1], v[2]])


def to_world(p: np.ndarray, x: float, y: float, yaw: float) -> np.ndarray:
    return rotate(p, yaw) + np.array([x, y, 0.0])


def to_ego(p: np.ndarray, x: float, y: float, yaw: float) -> np.ndarray:
    return rotate(p - np.array([x, y, 0.0]), -yaw)
