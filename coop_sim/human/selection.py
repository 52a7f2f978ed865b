"""Which vehicle the driver looked at when pressing: the paper's Eq. (1)-(2).

For a button press, the valid samples of the window before it give gaze rays (world frame, ego
pose at each sample); for every perceived vehicle v, ``e_v = sin(alpha_v) = |ray x (v - eye)| /
|v - eye|``, averaged over the samples, over the vehicles with ``alpha_v`` in [0, pi/2] (in front of
the eye along the ray). The smallest wins if it is below ``accept_sin`` and clearly below the
runner-up; its side of the ego gives the lane-change direction.
"""

from __future__ import annotations

import math
from collections.abc import Iterable
from dataclasses import dataclass, field

import numpy as np

from coop_sim.contracts.wire import AMBIGUOUS, NO_VALID_GAZE, NOTHING_NEAR, SELECTED

#: Height of the point of a vehicle the driver looks at (its body's middle), by type.
LOOK_HEIGHT_M = {"truck": 1.8, "van": 1.2}
DEFAULT_LOOK_HEIGHT_M = 0.75


def look_height_m(vtype: str) -> float:
    return LOOK_HEIGHT_M.get(vtype, DEFAULT_LOOK_HEIGHT_M)


@dataclass(frozen=True, slots=True, kw_only=True)
class SelectionConfig:
    window_s: float = 0.3
    """Valid gaze samples of this long before the press are used."""
    accept_deg: float = 3.0
    """A vehicle farther than this from the gaze ray (angle seen from the eye) is not selected."""
    margin_ratio: float = 0.6
    """The best e_v must be below this fraction of the runner-up's (else: ambiguous) ..."""
    margin_abs_deg: float = 0.3
    """... unless it is at least this much better in angle."""


@dataclass(frozen=True, slots=True, kw_only=True)
class Candidate:
    vehicle_id: str
    x_m: float
    y_m: float
    z_m: float
    lane: int


@dataclass(frozen=True, slots=True, kw_only=True)
class Selection:
    vehicle_id: str | None
    reason: str
    """"selected" or why nothing was: no valid gaze, nothing near the gaze, ambiguous."""
    e_best: float = math.nan
    e_second: float = math.nan
    n_samples: int = 0
    scores: dict[str, float] = field(default_factory=dict)


def e_values(origin: np.ndarray, direction: np.ndarray, points: np.ndarray) -> np.ndarray:
    """Eq. (1): sin(alpha) between the ray and the eye->point vector; NaN behind (alpha > 90 deg)."""
    v = points - origin
    norm = np.linalg.norm(v, axis=1)
    cross = np.linalg.norm(np.cross(direction, v), axis=1)
    e = cross / np.maximum(norm, 1e-9)
    return np.where(v @ direction >= 0.0, e, np.nan)


def perpendicular_distances(origin: np.ndarray, direction: np.ndarray, points: np.ndarray) -> np.ndarray:
    """Plain distance of each point from the ray (the proximity-biased alternative to e_v)."""
    v = points - origin
    return np.where(v @ direction >= 0.0, np.linalg.norm(np.cross(direction, v), axis=1), np.nan)


def select(
    rays: Iterable[tuple[np.ndarray, np.ndarray]], candidates: list[Candidate], config: SelectionConfig, metric: str = "e_v"
) -> Selection:
    """Eq. (2): the candidate minimising the mean e_v over the rays (or plain distance, for comparison)."""
    rays = list(rays)
    if not rays:
        return Selection(vehicle_id=None, reason=NO_VALID_GAZE)
    if not candidates:
        return Selection(vehicle_id=None, reason=NOTHING_NEAR, n_samples=len(rays))
    points = np.array([[c.x_m, c.y_m, c.z_m] for c in candidates])
    f = e_values if metric == "e_v" else perpendicular_distances
    scores = np.nanmean(np.array([f(o, d, points) for o, d in rays]), axis=0) if rays else np.full(len(candidates), np.nan)
    order = [i for i in np.argsort(np.where(np.isnan(scores), np.inf, scores)) if not math.isnan(scores[i])]
    named = {c.vehicle_id: float(s) for c, s in zip(candidates, scores, strict=True) if not math.isnan(s)}
    if not order:
        return Selection(vehicle_id=None, reason=NOTHING_NEAR, n_samples=len(rays), scores=named)
    best = float(scores[order[0]])
    second = float(scores[order[1]]) if len(order) > 1 else math.inf
    if metric == "e_v":
        if best > math.sin(math.radians(config.accept_deg)):
            return Selection(vehicle_id=None, reason=NOTHING_NEAR, e_best=best, e_second=second, n_samples=len(rays), scores=named)
        clear = best < config.margin_ratio * second or math.degrees(math.asin(min(second, 1.0)) - math.asin(best)) >= config.margin_abs_deg
        if not clear:
            return Selection(vehicle_id=None, reason=AMBIGUOUS, e_best=best, e_second=second, n_samples=len(rays), scores=named)
    return Selection(
        vehicle_id=candidates[order[0]].vehicle_id, reason=SELECTED, e_best=best, e_second=second, n_samples=len(rays), scores=named
    )
