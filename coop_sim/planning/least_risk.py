"""When no plan is safe within the comfort limits: what "restores safety" means, and the braking need.

The least-risk plan is not a separate rule: it is the same optimisation with the comfort bounds
relaxed up to the vehicle's physical limit (:class:`LeastRiskLimits`), over the candidates the ego
has plus an evasive lane change that moves at once. Its braking so follows the need by construction
(the safety rows at every knot, the acceleration cost pulling towards the least braking that meets
them). A solved plan of the relaxed problem *restores safety* when it keeps its safety bounds
within the planner's tolerance, where each bound allows, until the horizon's last knot, the
violation there is now: a vehicle that cut in too close is too close for a moment whatever the ego
does; what matters is that it gets no closer and that the safe gap is back by the horizon's end. So a faster vehicle that cut in close asks for
little braking and a stopped one for as much as stops the ego behind it. When not even that is
possible, the ego brakes at the physical limit (the emergency), and the event gives the need: for
the ego's centre alone, and for it with the safety rows' headway, which a vehicle predicted to cut
in close can make far larger (docs/AUTOMATED_RESULTS.md, s3's emergency ticks).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True, slots=True, kw_only=True)
class LeastRiskLimits:
    """The vehicle's physical limits the relaxed problem may use."""

    decel_mps2: float = 9.0
    """Full braking (positive): SUMO's emergency deceleration of a passenger car (``emergencyDecel``
    9 m/s^2, the friction limit of a dry road with ABS)."""
    jerk_mps3: float = 90.0
    """How fast full braking builds up: within one 0.1 s simulation step. Brake assist builds full
    pressure in about 0.1-0.2 s; the property the planner is held to (never hit what braking at the
    limit from the first tick avoids) asks for no slower."""
    evasive_lane_change_s: float = 2.5
    """Duration of an evasive lane change (quintic profile over one lane width, 3.5 m: peak
    lateral acceleration 5.77 * 3.5 / 2.5^2 = 3.2 m/s^2, well inside the 8 m/s^2 a tyre gives on a
    dry road and the 4 m/s^2 of double-lane-change tests at 80 km/h, ISO 3888-2)."""
    comfort_decel_mps2: float = 3.0
    """Once the need exceeds this (m/s^2) the ego never eases off its braking while in the
    least-risk plan: the DRAC threshold of a serious conflict (3.35 m/s^2 in the SSM literature,
    rounded down; SUMO's SSM device uses 3 m/s^2)."""


def full_braking(v0_mps: float, a0_mps2: float, t_s: float, limits: LeastRiskLimits) -> tuple[float, float]:
    """(distance travelled, speed) after ``t_s`` braking at the physical limit from acceleration
    ``a0_mps2`` (reached at ``limits.jerk_mps3``), never rolling backwards."""
    v, a, j, b = max(v0_mps, 0.0), min(a0_mps2, 0.0), limits.jerk_mps3, limits.decel_mps2
    ramp = min((a + b) / j, t_s)
    v_ramp = v + a * ramp - 0.5 * j * ramp**2
    if v_ramp <= 0.0:  # stops during the ramp: bounded by the distance at constant a0 braking
        return v * v / (2.0 * max(-a, b)), 0.0
    s = v * ramp + 0.5 * a * ramp**2 - j * ramp**3 / 6.0
    stop = min(t_s - ramp, v_ramp / b)
    return s + v_ramp * stop - 0.5 * b * stop**2, v_ramp - b * stop


def relaxed_bounds(upper_m: np.ndarray, violation_now_m: float) -> np.ndarray:
    """A branch's safety bound for the least-risk problem: the violation ``violation_now_m`` (what
    there is now, or what braking at the limit leaves at the first knot: a vehicle that cut in too
    close) is allowed until the horizon's last knot, where the true bound holds again: the
    violation may not grow, and it must be gone."""
    out = upper_m + max(violation_now_m, 0.0)
    # the first knot is held by the ones after it: the knots' piecewise-linear acceleration cannot
    # brake as fast as the limit does within the first interval
    out[0] = np.inf
    out[-1] = upper_m[-1]
    return out


def braking_need(s0_m: float, v0_mps: float, times_s: np.ndarray, bounds_m: Sequence[np.ndarray], headway_s: float = 0.0) -> float:
    """The least constant deceleration (m/s^2, from now) that keeps the ego's centre within every
    branch's bound at every knot (``bounds_m``: one array per branch at ``times_s``, relative);
    inf when a bound is already behind the ego. A kinematic figure for the events, independent of
    any cost. ``headway_s`` > 0: the centre plus that headway at the speed it then has, as the
    planner's safety rows hold it (``s + t_safe * v <= bound``); what a vehicle predicted to cut in
    close asks for can be far more with the headway than without."""
    v = max(v0_mps, 0.0)
    need = 0.0
    for upper in bounds_m:
        for t, u in zip(times_s, upper, strict=True):
            room = float(u) - s0_m
            if not math.isfinite(room) or v * (t + headway_s) <= room:
                continue
            if room <= 0.0:
                return math.inf
            # still moving at t: s + h v = v (t + h) - a (t^2 / 2 + h t)
            a = (v * (t + headway_s) - room) / (0.5 * t * t + headway_s * t)
            if a * t > v:
                a = v * v / (2.0 * room)  # stops before t, with no speed left for the headway
            need = max(need, a)
    return need
