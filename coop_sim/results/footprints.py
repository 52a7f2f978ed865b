"""Vehicles' bodies in road coordinates: oriented rectangles, their extents and gaps (pure numpy).

A body is the rectangle ``length_m`` x ``width_m`` centred at the vehicle's road position
(``s_m``, ``d_m``), turned from the road's direction by its heading ``atan2(lateral speed,
speed)`` (a vehicle changing lanes at 1.2 m/s and 30 m/s points 2.3 degrees off the road: a 4.8 m
car then reaches 0.19 m further sideways than its half width). The projection of a rectangle
turned by ``h`` onto an axis is exact: half its length times ``|cos|`` plus half its width times
``|sin|`` of the angle to that axis. Two bodies *overlap laterally* when their projections onto
the road's normal (``d``) overlap: one cannot pass the other without touching it. ``shapely``'s
polygons are the tests' reference for these projections (``tests/unit/test_footprints.py``); the
metrics use the closed forms, cheap enough for every vehicle at every step.

Arrays broadcast: every function takes scalars or equally shaped arrays.
"""

from __future__ import annotations

from typing import Any

import numpy as np

#: Bodies whose lateral projections overlap by less than this (m) only touch (a rounding margin: a
#: vehicle centred in the next 3.5 m lane keeps 1.28 m or more from the 1.9 m ego's body, the widest,
#: a 2.55 m truck: 3.5 - 1.275 - 0.95).
TOUCH_M = 0.01
#: Below this speed (m/s) a vehicle's heading is not read from its motion (a standing vehicle
#: points along the road).
HEADING_SPEED_MPS = 0.5

Array = Any  # float or numpy array


def heading_rad(speed_mps: Array, lateral_speed_mps: Array) -> Array:
    """The body's angle to the road (rad, counter-clockwise: towards +d) from its motion."""
    v = np.asarray(speed_mps, dtype=float)
    return np.where(v > HEADING_SPEED_MPS, np.arctan2(np.asarray(lateral_speed_mps, dtype=float), np.maximum(v, HEADING_SPEED_MPS)), 0.0)


def half_extent_d_m(length_m: Array, width_m: Array, heading: Array) -> Array:
    """Half the body's extent across the road (m): its projection onto ``d``."""
    return 0.5 * (np.asarray(width_m) * np.abs(np.cos(heading)) + np.asarray(length_m) * np.abs(np.sin(heading)))


def half_extent_s_m(length_m: Array, width_m: Array, heading: Array) -> Array:
    """Half the body's extent along the road (m): its projection onto ``s``."""
    return 0.5 * (np.asarray(length_m) * np.abs(np.cos(heading)) + np.asarray(width_m) * np.abs(np.sin(heading)))


def lateral_gap_m(d_a: Array, half_a: Array, d_b: Array, half_b: Array) -> Array:
    """The gap across the road between two bodies' projections onto ``d`` (m; negative: they
    overlap laterally by that much)."""
    return np.abs(np.asarray(d_a, dtype=float) - np.asarray(d_b, dtype=float)) - (np.asarray(half_a) + np.asarray(half_b))


def overlap_laterally(gap_m: Array) -> Array:
    """Whether bodies at this lateral gap overlap laterally (more than touching, :data:`TOUCH_M`)."""
    return np.asarray(gap_m) < -TOUCH_M


def corners(s_m: float, d_m: float, length_m: float, width_m: float, heading: float) -> np.ndarray:
    """The body's four corners (4 x 2, road coordinates s, d), counter-clockwise from the front left."""
    c, s = np.cos(heading), np.sin(heading)
    along = np.array([c, s]) * 0.5 * length_m
    across = np.array([-s, c]) * 0.5 * width_m
    centre = np.array([s_m, d_m])
    return np.array([centre + along + across, centre - along + across, centre - along - across, centre + along - across])
