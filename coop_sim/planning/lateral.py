"""The ego's lateral motion: a parametrised lane-change profile and the candidates it allows.

A lane change is a quintic smoothstep from one lane centre to the other over
``lane_change_duration_s``, starting ``indicator_lead_s`` after the decision (the indicator goes on
3 s before the lateral move).
"""

from __future__ import annotations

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


@dataclass(frozen=True, slots=True, kw_only=True)
class LateralPlan:
    """The ego's lateral intention: from ``from_d_m`` to the centre of ``to_lane``."""

    kind: str
    """"keep", "change" (a new or continued lane change) or "abort"."""
    origin_lane: int
    to_lane: int
    from_d_m: float
    move_start_t_s: float
    """Absolute time the lateral move starts (for keep: irrelevant)."""
    duration_s: float
    decided_t_s: float

    @property
    def direction(self) -> int:
        return (self.to_lane > self.origin_lane) - (self.to_lane < self.origin_lane) if self.kind == "change" else 0

    @property
    def crossing_t_s(self) -> float:
        return self.move_start_t_s + 0.5 * self.duration_s

    @property
    def end_t_s(self) -> float:
        return self.move_start_t_s + self.duration_s

    def d_at(self, t_s: float, corridor: Corridor) -> float:
        target = corridor.lane_centre_d(self.to_lane)
        if self.kind == "keep":
            return target
        tau = (t_s - self.move_start_t_s) / self.duration_s
        return self.from_d_m + (target - self.from_d_m) * float(smoothstep(tau))

    def d_along(self, times_s: np.ndarray, corridor: Corridor) -> np.ndarray:
        """:meth:`d_at` at each of ``times_s`` (absolute), as one array."""
        target = corridor.lane_centre_d(self.to_lane)
        if self.kind == "keep":
            return np.full(len(times_s), target)
        tau = (times_s - self.move_start_t_s) / self.duration_s
        return np.asarray(self.from_d_m + (target - self.from_d_m) * smoothstep(tau))

    def d_rate_at(self, t_s: float, corridor: Corridor) -> float:
        if self.kind == "keep":
            return 0.0
        tau = (t_s - self.move_start_t_s) / self.duration_s
        return (corridor.lane_centre_d(self.to_lane) - self.from_d_m) * smoothstep_rate(tau) / self.duration_s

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
