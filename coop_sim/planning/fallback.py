"""The braking fallback when no candidate could be planned, and the ego's constant-jerk kinematics."""

from __future__ import annotations

import math

from coop_sim.perception.tracker import Track
from coop_sim.planning.inputs import EgoState
from coop_sim.world.road import Corridor


def fallback_accel(ego: EgoState, tracks: list[Track], corridor: Corridor, desired_speed_mps: float) -> float:
    """Braking fallback: IDM acceleration behind the nearest leader in the ego's lane (Treiber et al.
    2000, a = 1.5, b = 3, T = 1.5 s, s0 = 3 m), limited to full braking (-8 m/s^2)."""
    a_max, b, T, s0 = 1.5, 3.0, 1.5, 3.0
    v = max(ego.v_mps, 0.0)
    acc = a_max * (1.0 - (v / max(desired_speed_mps, 1.0)) ** 4)
    ahead = [t for t in tracks if t.lane == ego.lane and t.s_m > ego.s_m]
    if ahead:
        lead = min(ahead, key=lambda t: t.s_m)
        gap = max(lead.s_m - 0.5 * lead.length_m - (ego.s_m + 0.5 * ego.length_m), 0.1)
        s_star = s0 + v * T + v * (v - lead.speed_mps) / (2.0 * math.sqrt(a_max * b))
        acc -= a_max * (max(s_star, 0.0) / gap) ** 2
    return max(acc, -8.0)


def integrate(s: float, v: float, a: float, jerk: float, dt: float) -> tuple[float, float, float]:
    """Constant-jerk step; the speed never goes below 0: if it reaches 0 within the step the ego
    stops there (and stays stopped), so it never moves backwards."""
    v = max(v, 0.0)
    t_stop = _first_stop(v, a, jerk, dt)
    if t_stop is not None:
        return s + v * t_stop + 0.5 * a * t_stop**2 + jerk * t_stop**3 / 6.0, 0.0, 0.0
    # a stop found at the step's very end can leave a rounding error below 0: the speed is still 0
    v_end = max(v + a * dt + 0.5 * jerk * dt * dt, 0.0)
    return s + v * dt + 0.5 * a * dt * dt + jerk * dt**3 / 6.0, v_end, a + jerk * dt


def _first_stop(v: float, a: float, jerk: float, dt: float) -> float | None:
    """The first time in [0, dt] at which v + a t + jerk t^2 / 2 falls to 0 (None: it stays >= 0)."""
    if v <= 0.0 and (a < 0.0 or (a == 0.0 and jerk < 0.0)):
        return 0.0  # stopped and about to roll back: it stays stopped
    if abs(jerk) < 1e-12:
        return -v / a if a < 0.0 and -v / a <= dt else None
    disc = a * a - 2.0 * jerk * v
    if disc < 0.0:
        return None
    # the roots of jerk/2 t^2 + a t + v = 0, computed without cancellation; the speed falls through
    # zero at a root where its slope a + jerk t is negative
    q = -0.5 * (a + math.copysign(math.sqrt(disc), a))
    roots = sorted(r for r in ((v / q) if q != 0.0 else math.inf, 2.0 * q / jerk) if 0.0 <= r <= dt)
    falling = [r for r in roots if a + jerk * r < 0.0]
    return falling[0] if falling else None
