"""The ``[surface] homography`` of an LSL mapping from measured points (``coop-sim bridge lsl
--calibrate``): where the tracker reports four (or more) known points of the surface, usually its
corners, as the stream gives them, gives the 3x3 homography from the tracker's normalised point
(origin top left; the mapping's ``[coordinates]`` applied, :func:`lsl_mapping.normalised`) to the
surface's (normalised, origin top left).

The fit is the normalised direct linear transform (Hartley and Zisserman, *Multiple View Geometry*,
2nd ed., Algorithm 4.2): the points centred and scaled to a mean distance of sqrt(2), the
homography the least-squares null vector of the 2n x 9 system (numpy's SVD), scaled so that its
last entry is 1. Four points give it exactly; more are fitted in the least-squares sense and the
largest residual is reported.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from coop_sim.contracts.errors import ConfigError
from coop_sim.human.lsl_mapping import Homography, LslMapping, normalised

Point = tuple[float, float]
#: The surface's corners, normalised with the origin top left: top left, top right, bottom right,
#: bottom left (the order ``--calibrate`` takes the measured points in).
CORNERS: tuple[Point, ...] = ((0.0, 0.0), (1.0, 0.0), (1.0, 1.0), (0.0, 1.0))
#: Three of four points on one line (area of their triangle over the points' spread squared, below
#: this) leave the homography undetermined.
COLLINEAR = 1e-6


@dataclass(frozen=True, slots=True, kw_only=True)
class SurfaceFit:
    homography: Homography
    """3 rows of 3, the last entry 1: (x, y, 1) of the tracker's normalised point -> the surface's."""
    max_residual: float
    """The largest distance between a target point and its measured point mapped, normalised."""


def parse_points(text: str, what: str = "--calibrate") -> list[Point]:
    """``"X,Y X,Y ..."`` (spaces or semicolons between the points) as finite (x, y) pairs."""
    points: list[Point] = []
    for item in text.replace(";", " ").split():
        try:
            x, y = (float(v) for v in item.split(","))
        except ValueError:
            raise ConfigError(f"{what}: {item!r} is not a point X,Y (give the points as 'X,Y X,Y X,Y X,Y')") from None
        if not (math.isfinite(x) and math.isfinite(y)):
            raise ConfigError(f"{what}: {item!r} is not a finite point")
        points.append((x, y))
    return points


def _conditioning(p: np.ndarray) -> np.ndarray:
    """The similarity that centres ``p`` (n x 2) and scales its mean distance to sqrt(2)."""
    centre = p.mean(axis=0)
    spread = float(np.mean(np.linalg.norm(p - centre, axis=1)))
    s = math.sqrt(2) / spread
    return np.array([[s, 0.0, -s * centre[0]], [0.0, s, -s * centre[1]], [0.0, 0.0, 1.0]])


def _check_spread(p: np.ndarray, what: str) -> None:
    """Refuse points of which three lie on one line (or all on one spot)."""
    spread = float(np.max(np.linalg.norm(p - p.mean(axis=0), axis=1)))
    for i, j, k in itertools.combinations(range(len(p)), 3):
        (ax, ay), (bx, by) = p[j] - p[i], p[k] - p[i]
        if spread == 0 or abs(ax * by - ay * bx) / 2 < COLLINEAR * spread**2:
            raise ConfigError(f"{what}: points {i + 1}, {j + 1} and {k + 1} lie on one line: give four points of which no three do")


def fit(measured: Sequence[Point], targets: Sequence[Point] = CORNERS) -> SurfaceFit:
    """The homography taking each ``measured`` point (normalised, origin top left) to its target."""
    if len(measured) != len(targets) or len(measured) < 4:
        raise ConfigError(
            f"--calibrate: give 4 or more measured points, as many as the surface's points (got {len(measured)} and {len(targets)})"
        )
    src, dst = np.asarray(measured, dtype=float), np.asarray(targets, dtype=float)
    if len(src) == 4:  # exactly determined: no three on one line (more points: the system's rank says)
        _check_spread(src, "--calibrate")
        _check_spread(dst, "the surface's points")
    ts, td = _conditioning(src), _conditioning(dst)
    hs = np.c_[src, np.ones(len(src))] @ ts.T
    hd = np.c_[dst, np.ones(len(dst))] @ td.T
    rows = []
    for (x, y, w), (u, v, z) in zip(hs, hd, strict=True):
        rows.append([0, 0, 0, -z * x, -z * y, -z * w, v * x, v * y, v * w])
        rows.append([z * x, z * y, z * w, 0, 0, 0, -u * x, -u * y, -u * w])
    _, sv, vt = np.linalg.svd(np.asarray(rows))
    if sv[-2] < 1e-9 * sv[0]:  # more than one null vector: the points do not determine the homography
        raise ConfigError(
            "--calibrate: the points do not determine a homography (too many on one line): give four or more spread over the surface"
        )
    h = np.linalg.inv(td) @ vt[-1].reshape(3, 3) @ ts
    h = h / h[2, 2]
    mapped = np.c_[src, np.ones(len(src))] @ h.T
    residual = float(np.max(np.linalg.norm(mapped[:, :2] / mapped[:, 2:] - dst, axis=1)))
    return SurfaceFit(homography=tuple(tuple(float(v) for v in row) for row in h), max_residual=residual)


def calibrate(m: LslMapping, measured_raw: Sequence[Point], targets: Sequence[Point] = CORNERS) -> SurfaceFit:
    """:func:`fit` of points as the stream gives them (pixels, origin, flip: the mapping's)."""
    measured: list[Point] = []
    for i, (x, y) in enumerate(measured_raw):
        p = normalised(m, x, y)
        if p is None:
            raise ConfigError(f"--calibrate: point {i + 1} ({x:g}, {y:g}) is not a point of the mapping's coordinates")
        measured.append(p)
    return fit(measured, targets)


def surface_toml(result: SurfaceFit) -> str:
    """The ``[surface]`` table to paste into the mapping file."""
    rows = ", ".join("[" + ", ".join(f"{v:.9g}" for v in row) + "]" for row in result.homography)
    return f"[surface]\nhomography = [{rows}]\n"
