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
    """Constant-jerk step; the speed never goes below 0 (a stopped ego stays stopped)."""
    a1 = a + jerk * dt
    v1 = v + a * dt + 0.5 * jerk * dt * dt
    s1 = s + v * dt + 0.5 * a * dt * dt + jerk * dt**3 / 6.0
    if v1 < 0.0:
        return s + max(v, 0.0) * dt * 0.5, 0.0, 0.0
    return s1, v1, a1
