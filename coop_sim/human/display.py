"""The driver's display model: eye point and screen panels in the ego frame, pixels <-> rays.

Ego frame: origin at the ego's centre on the ground, x forward, y left, z up (metres). The default
set-up is the paper's: three 50-inch 16:9 panels of 1920x1080 pixels around the driver, about
160 degrees field of view. A gaze sample (panel, pixel) is a 3-D point on its panel; the gaze ray
goes from the eye point through it and is turned into the world frame with the ego pose. The
inverse maps a world point to (panel, pixel) — the virtual driver uses it.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from coop_sim import toml_text
from coop_sim.contracts.errors import DisplayError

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

    @property
    def normal(self) -> np.ndarray:
        """Towards the viewer."""
        return np.cross(np.asarray(self.down), np.asarray(self.right))


def default_panels(
    eye: tuple[float, float, float] = (0.0, 0.35, 1.2), diagonal_in: float = 50.0, distance_m: float = 1.1
) -> tuple[Panel, ...]:
    """Three 16:9 panels, the centre one ahead of the eye at ``distance_m``, the side ones turned
    about the eye's vertical axis so their inner edges touch (about 160 degrees in all)."""
    return arc_panels(("left", "centre", "right"), eye=eye, diagonal_in=diagonal_in, distance_m=distance_m)


def arc_panels(
    names: tuple[str, ...] | list[str],
    *,
    eye: tuple[float, float, float],
    diagonal_in: float,
    distance_m: float,
    aspect: tuple[float, float] = (16, 9),
    resolution_px: tuple[int, int] = (1920, 1080),
) -> tuple[Panel, ...]:
    """Panels side by side around the eye, left to right: the middle one ``distance_m`` ahead, the
    others turned about the eye's vertical axis so that their inner edges touch."""
    diag = diagonal_in * INCH_M
    width = diag * aspect[0] / math.hypot(*aspect)
    height = diag * aspect[1] / math.hypot(*aspect)
    half_angle = math.atan2(width / 2, distance_m)  # each panel spans 2 * half_angle as seen from the eye
    mid = (len(names) - 1) / 2
    panels = []
    for i, name in enumerate(names):
        heading = 2 * half_angle * (mid - i)  # turn of the panel's axis about the eye, CCW (left positive)
        fwd = np.array([math.cos(heading), math.sin(heading), 0.0])
        right = np.array([math.sin(heading), -math.cos(heading), 0.0])
        centre = np.asarray(eye) + distance_m * fwd
        panels.append(
            Panel(
                name=name, centre=(float(centre[0]), float(centre[1]), float(centre[2])), right=(float(right[0]), float(right[1]), 0.0),
                down=(0.0, 0.0, -1.0),
                width_m=width, height_m=height, width_px=int(resolution_px[0]), height_px=int(resolution_px[1]),
            )
        )  # fmt: skip
    return tuple(panels)


@dataclass(frozen=True, slots=True, kw_only=True)
class Display:
    eye: tuple[float, float, float] = (0.0, 0.35, 1.2)
    """Eye point in the ego frame: the driver sits left of the centre line, eyes 1.2 m up."""
    panels: tuple[Panel, ...] = field(default_factory=default_panels)

    name: str = "paper3"
    description: str = ""

    def to_json(self) -> dict[str, Any]:
        """The set-up as the driver view and the bridges get it (``coop.display/1``, explicit panels)."""
        return {
            "schema": "coop.display/1",
            "name": self.name,
            "description": self.description,
            "eye_m": list(self.eye),
            "panels": [
                {"name": p.name, "centre_m": list(p.centre), "right": list(p.right), "down": list(p.down), "width_m": p.width_m,
                 "height_m": p.height_m, "width_px": p.width_px, "height_px": p.height_px}
                for p in self.panels
            ],
        }  # fmt: skip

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
            c, r, down, n = _geometry(panel)
            denom = float(d @ n)
            if abs(denom) < 1e-12:
                continue
            t = float((c - eye) @ n) / denom
            if t <= 0:
                continue
            rel = eye + t * d - c
            x = (float(rel @ r) / panel.width_m + 0.5) * panel.width_px
            y = (float(rel @ down) / panel.height_m + 0.5) * panel.height_px
            if 0 <= x <= panel.width_px and 0 <= y <= panel.height_px:
                return panel.name, x, y
        return None


@functools.lru_cache(maxsize=256)
def _geometry(panel: Panel) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """A panel's centre, right, down and normal as arrays, made once (projecting is done for every
    vehicle and gaze sample of a virtual participant; the arrays are read only)."""
    out = (*(np.asarray(v, dtype=float) for v in (panel.centre, panel.right, panel.down)), panel.normal)
    for a in out:
        a.setflags(write=False)
    return out  # type: ignore[return-value]


def _vec(table: dict[str, Any], key: str, n: int, where: str) -> Any:
    v = table.get(key)
    if not isinstance(v, list) or len(v) != n or not all(isinstance(x, int | float) and math.isfinite(x) for x in v):
        raise DisplayError(f"{where}: {key} must be a list of {n} numbers, got {v!r}")
    return tuple(float(x) for x in v)


def _pos(table: dict[str, Any], key: str, where: str) -> float:
    v = table.get(key)
    if isinstance(v, bool) or not isinstance(v, int | float) or not v > 0:
        raise DisplayError(f"{where}: {key} must be a positive number, got {v!r}")
    return float(v)


def display_from_table(name: str, table: dict[str, Any], where: str = "") -> Display:
    """A :class:`Display` from one table of ``displays.toml`` (raises :class:`DisplayError` saying what is wrong)."""
    where = where or name
    eye = _vec(table, "eye_m", 3, where)
    res = table.get("resolution_px", [1920, 1080])
    if table.get("layout", "arc" if "panels" in table else "explicit") == "arc":
        names = table.get("panels")
        if not isinstance(names, list) or not names or not all(isinstance(n, str) and n for n in names) or len(set(names)) != len(names):
            raise DisplayError(f"{where}: panels must be a list of distinct panel names, left to right, got {names!r}")
        px = _vec({"r": res}, "r", 2, f"{where}: resolution_px")
        panels = arc_panels(
            names, eye=eye, diagonal_in=_pos(table, "diagonal_in", where), distance_m=_pos(table, "distance_m", where),
            aspect=_vec(table, "aspect", 2, where) if "aspect" in table else (16, 9), resolution_px=(int(px[0]), int(px[1])),
        )  # fmt: skip
    else:
        rows = table.get("panel")
        if not isinstance(rows, list) or not rows:
            raise DisplayError(f'{where}: give layout = "arc" with panels = [...], or [[{name}.panel]] tables')
        out = []
        for i, row in enumerate(rows):
            w = f"{where}: panel {i + 1}"
            px = _vec(row, "resolution_px", 2, w)
            right, down = np.asarray(_vec(row, "right", 3, w)), np.asarray(_vec(row, "down", 3, w))
            if abs(np.linalg.norm(right) - 1) > 1e-6 or abs(np.linalg.norm(down) - 1) > 1e-6 or abs(float(right @ down)) > 1e-6:
                raise DisplayError(f"{w}: right and down must be orthogonal unit vectors")
            out.append(
                Panel(
                    name=str(row.get("name", f"panel{i}")), centre=_vec(row, "centre_m", 3, w), right=tuple(right), down=tuple(down),
                    width_m=_pos(row, "width_m", w), height_m=_pos(row, "height_m", w), width_px=int(px[0]), height_px=int(px[1]),
                )
            )  # fmt: skip
        panels = tuple(out)
    return Display(eye=eye, panels=panels, name=name, description=str(table.get("description", "")))  # type: ignore[arg-type]


def load_display(spec: str | None = None, file: Path | None = None) -> Display:
    """The set-up ``spec``: a table name of ``file`` (default: ``services/displays.toml``), or
    ``PATH.toml`` / ``PATH.toml:NAME`` (a file's only table, or the one named). None: ``paper3``."""
    from coop_sim.paths import displays_file

    spec = spec or "paper3"
    name: str | None = spec
    if spec.endswith(".toml") or ".toml:" in spec:
        path_text, _, name = spec.partition(".toml")
        file, name = Path(path_text + ".toml"), name.removeprefix(":") or None
    file = file or displays_file()
    try:
        tables = toml_text.parse(file.read_bytes())
    except FileNotFoundError:
        raise DisplayError(f"{file}: no such display file") from None
    except (OSError, toml_text.TomlError) as exc:
        raise DisplayError(f"{file}: not a TOML display file ({exc})") from None
    if name is None:
        if len(tables) != 1:
            raise DisplayError(f"{file}: {len(tables)} set-ups ({', '.join(tables)}); name one as {file}:NAME")
        name = next(iter(tables))
    if name not in tables or not isinstance(tables[name], dict):
        raise DisplayError(f"no display set-up {name!r} in {file}; set-ups: {', '.join(tables)}")
    return display_from_table(name, tables[name], f"{file} [{name}]")


def rotate(v: np.ndarray, yaw: float) -> np.ndarray:
    c, s = math.cos(yaw), math.sin(yaw)
    return np.array([c * v[0] - s * v[1], s * v[0] + c * v[1], v[2]])


def to_world(p: np.ndarray, x: float, y: float, yaw: float) -> np.ndarray:
    return rotate(p, yaw) + np.array([x, y, 0.0])


def to_ego(p: np.ndarray, x: float, y: float, yaw: float) -> np.ndarray:
    return rotate(p - np.array([x, y, 0.0]), -yaw)
