"""The ego's lateral motion: lane-change profiles and the candidates they allow.

A lateral plan is either *parametrised* (the longitudinal planner's: a quintic smoothstep from one
lane centre to the other over ``lane_change_duration_s``, starting ``indicator_lead_s`` after the
decision, so the indicator goes on 3 s before the lateral move) or an optimised *profile* (the joint
planner's, :mod:`coop_sim.planning.lateral_qp`: lateral position, speed and acceleration at the
horizon's knots, piecewise constant lateral jerk between them). Everything that reads a plan (the
occupancy, the controller, the record) reads it through the same methods.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from coop_sim.contracts.direction import behaviour_of
from coop_sim.planning.inputs import EgoState, PlannerConfig
from coop_sim.world.road import Corridor


def smoothstep(tau: np.ndarray | float) -> np.ndarray | float:
    """Quintic 0 -> 1 over tau in [0, 1] with zero speed and acceleration at both ends."""
    t = np.clip(tau, 0.0, 1.0)
    return t * t * t * (10.0 - 15.0 * t + 6.0 * t * t)


def smoothstep_rate(tau: float) -> float:
    """d smoothstep / d tau."""
    if not 0.0 < tau < 1.0:
        return 0.0
    return 30.0 * tau * tau * (1.0 - tau) ** 2


def smoothstep_accel(tau: float) -> float:
    """d^2 smoothstep / d tau^2."""
    if not 0.0 < tau < 1.0:
        return 0.0
    return 60.0 * tau * (1.0 - tau) * (1.0 - 2.0 * tau)


#: How far (m) the ego's centre must be from where a lateral move starts for the move to have begun
#: (an optimised profile's start: a millimetre, far above the solver's tolerance; the move starts
#: at the knot before, where it sets off from rest).
MOVE_START_EPS_M = 0.001
#: How far (m) it may still be from its target for the move to have ended (about 5 % of a lane).
MOVE_END_EPS_M = 0.15


def first_time(t_s: np.ndarray, condition: np.ndarray, *, staying: bool = False) -> float:
    """The first of ``t_s`` where ``condition`` holds (``staying``: and at every later one too); inf
    when never. Knot resolution is enough: the controller re-plans every tick, so its lane-change
    events follow the plan as it moves."""
    if staying:
        condition = np.flip(np.logical_and.accumulate(np.flip(condition)))
    idx = np.flatnonzero(condition)
    return float(t_s[idx[0]]) if len(idx) else math.inf


@dataclass(frozen=True, slots=True, kw_only=True)
class Profile:
    """An optimised lateral motion: absolute knot times, lateral position, speed and acceleration at
    each, the lateral jerk constant between knots (so the motion is exact between them too)."""

    t_s: tuple[float, ...]
    d_m: tuple[float, ...]
    rate_mps: tuple[float, ...]
    accel_mps2: tuple[float, ...]
    move_start_t_s: float
    """The knot before the first one ``MOVE_START_EPS_M`` or more off where the move started (inf:
    not in the horizon)."""
    crossing_t_s: float
    """The first knot on the target's side of the lane line (inf: not in the horizon)."""
    end_t_s: float
    """The first knot from which it stays within ``MOVE_END_EPS_M`` of its target (inf: not in the horizon)."""

    @classmethod
    def of(cls, t_s: np.ndarray, d: np.ndarray, rate: np.ndarray, accel: np.ndarray, *, from_d_m: float, to_d_m: float) -> Profile:
        """A profile with its start, crossing and end found on its knots."""
        side = float(np.sign(to_d_m - from_d_m))
        line = 0.5 * (from_d_m + to_d_m)
        off = np.abs(d - from_d_m) >= MOVE_START_EPS_M
        # the move starts at the last knot at rest before the first one off its start (the motion
        # between two knots begins at the first of them)
        started = off | np.append(off[1:], False)
        return cls(
            t_s=tuple(map(float, t_s)), d_m=tuple(map(float, d)), rate_mps=tuple(map(float, rate)), accel_mps2=tuple(map(float, accel)),
            move_start_t_s=first_time(t_s, started),
            crossing_t_s=first_time(t_s, side * (d - line) >= 0.0) if side != 0 else math.inf,
            end_t_s=first_time(t_s, np.abs(d - to_d_m) < MOVE_END_EPS_M, staying=True),
        )  # fmt: skip

    def at(self, t: np.ndarray | float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(lateral position, speed, acceleration) at absolute times ``t``: before the first knot
        where it starts, after the last where it ends, at rest."""
        t = np.asarray(t, dtype=float)
        tk, d, r, c = (np.asarray(x) for x in (self.t_s, self.d_m, self.rate_mps, self.accel_mps2))
        dt = tk[1] - tk[0]
        k = np.clip(np.searchsorted(tk, t, side="right") - 1, 0, len(tk) - 2)
        outside = (t > tk[-1]) | (t < tk[0])
        tau = np.where(outside, 0.0, t - tk[k])
        jerk = (c[k + 1] - c[k]) / dt
        d_t = d[k] + r[k] * tau + 0.5 * c[k] * tau**2 + jerk * tau**3 / 6.0
        r_t = r[k] + c[k] * tau + 0.5 * jerk * tau**2
        c_t = c[k] + jerk * tau
        d_t = np.where(t > tk[-1], d[-1], np.where(t < tk[0], d[0], d_t))
        return d_t, np.where(outside, 0.0, r_t), np.where(outside, 0.0, c_t)


@dataclass(frozen=True, slots=True, kw_only=True)
class LateralPlan:
    """The ego's lateral intention: from ``from_d_m`` to the centre of ``to_lane``."""

    kind: str
    """"keep", "change" (a new or continued lane change) or "abort"."""
    origin_lane: int
    to_lane: int
    from_d_m: float
    move_start_t_s: float
    """Absolute time the lateral move starts (for keep: irrelevant; for a profile: its start)."""
    duration_s: float
    decided_t_s: float
    profile: Profile | None = None
    """The optimised motion (the joint planner's); None: the parametrised smoothstep."""

    @property
    def direction(self) -> int:
        return (self.to_lane > self.origin_lane) - (self.to_lane < self.origin_lane) if self.kind == "change" else 0

    @property
    def crossing_t_s(self) -> float:
        """When the ego's centre crosses the lane line (a profile that does not in its horizon: inf)."""
        if self.profile is not None:
            return self.profile.crossing_t_s
        return self.move_start_t_s + 0.5 * self.duration_s

    @property
    def end_t_s(self) -> float:
        """When the lateral move ends (a profile that does not reach its target in its horizon: inf)."""
        if self.profile is not None:
            return self.profile.end_t_s
        return self.move_start_t_s + self.duration_s

    def d_at(self, t_s: float, corridor: Corridor) -> float:
        return float(self.d_along(np.array([t_s]), corridor)[0])

    def d_along(self, times_s: np.ndarray, corridor: Corridor) -> np.ndarray:
        """The lateral position at each of ``times_s`` (absolute), as one array."""
        target = corridor.lane_centre_d(self.to_lane)
        if self.kind == "keep":
            return np.full(len(times_s), target)
        if self.profile is not None:
            return self.profile.at(times_s)[0]
        tau = (times_s - self.move_start_t_s) / self.duration_s
        return np.asarray(self.from_d_m + (target - self.from_d_m) * smoothstep(tau))

    def d_rate_at(self, t_s: float, corridor: Corridor) -> float:
        if self.kind == "keep":
            return 0.0
        if self.profile is not None:
            return float(self.profile.at(t_s)[1])
        tau = (t_s - self.move_start_t_s) / self.duration_s
        return (corridor.lane_centre_d(self.to_lane) - self.from_d_m) * smoothstep_rate(tau) / self.duration_s

    def d_accel_at(self, t_s: float, corridor: Corridor) -> float:
        if self.kind == "keep":
            return 0.0
        if self.profile is not None:
            return float(self.profile.at(t_s)[2])
        tau = (t_s - self.move_start_t_s) / self.duration_s
        return (corridor.lane_centre_d(self.to_lane) - self.from_d_m) * smoothstep_accel(tau) / self.duration_s**2

    def lane_at(self, t_s: float) -> int:
        """The lane the ego counts as in (its centre's side of the line)."""
        if self.kind == "keep":
            return self.to_lane
        if self.kind == "abort":
            return self.origin_lane
        return self.to_lane if t_s >= self.crossing_t_s else self.origin_lane

    @property
    def behaviour(self) -> str:
        """The prediction's ego alternative this plan corresponds to."""
        return behaviour_of(self.direction)


@dataclass(frozen=True, slots=True, kw_only=True)
class Candidate:
    name: str
    """keep, change_left, change_right, continue, abort."""
    lateral: LateralPlan
    new_lane_change: bool
    evasive: bool = False
    """An evasive lane change: it signals and moves at once (only when no plan is safe)."""


def candidates(ego: EgoState, current: LateralPlan | None, corridor: Corridor, cfg: PlannerConfig) -> list[Candidate]:
    """What the ego may do now, given the lateral plan it is committed to."""
    t = ego.t_s
    keep_here = LateralPlan(
        kind="keep", origin_lane=ego.lane, to_lane=ego.lane, from_d_m=ego.d_m, move_start_t_s=t, duration_s=1.0, decided_t_s=t
    )
    if current is None or current.kind != "change" or t >= current.end_t_s:
        out = [Candidate(name="keep", lateral=keep_here, new_lane_change=False)]
        for d, name in ((1, "change_left"), (-1, "change_right")):
            lane = ego.lane + d
            if 0 <= lane < corridor.main_lanes:
                lat = LateralPlan(
                    kind="change", origin_lane=ego.lane, to_lane=lane, from_d_m=corridor.lane_centre_d(ego.lane),
                    move_start_t_s=t + cfg.indicator_lead_s, duration_s=cfg.lane_change_duration_s, decided_t_s=t,
                )  # fmt: skip
                out.append(Candidate(name=name, lateral=lat, new_lane_change=True))
        return out
    out = [Candidate(name="continue", lateral=current, new_lane_change=False)]
    if t < current.crossing_t_s:
        # back to the origin lane's centre over the time the move has taken so far (at least 1 s)
        moved = max(t - current.move_start_t_s, 0.0)
        abort = LateralPlan(
            kind="abort", origin_lane=current.origin_lane, to_lane=current.origin_lane, from_d_m=ego.d_m,
            move_start_t_s=t, duration_s=max(1.0, moved), decided_t_s=t,
        )  # fmt: skip
        out.append(Candidate(name="abort", lateral=abort, new_lane_change=False))
    return out


def evasive_candidates(ego: EgoState, current: LateralPlan | None, corridor: Corridor, duration_s: float) -> list[Candidate]:
    """Lane changes out of a conflict that start moving now (no indicator lead), over ``duration_s``:
    what the ego may do when no plan is safe, from its lane (not during a lane change)."""
    if current is not None and current.kind == "change" and ego.t_s < current.end_t_s:
        return []
    out = []
    for d, name in ((1, "evade_left"), (-1, "evade_right")):
        lane = ego.lane + d
        if 0 <= lane < corridor.main_lanes:
            lat = LateralPlan(
                kind="change", origin_lane=ego.lane, to_lane=lane, from_d_m=ego.d_m,
                move_start_t_s=ego.t_s, duration_s=duration_s, decided_t_s=ego.t_s,
            )  # fmt: skip
            out.append(Candidate(name=name, lateral=lat, new_lane_change=True, evasive=True))
    return out
