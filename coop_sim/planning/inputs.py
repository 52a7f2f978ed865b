"""What the planner is given: its configuration and the ego's state at a tick."""

from __future__ import annotations

from dataclasses import dataclass, field

from coop_sim.planning.least_risk import LeastRiskLimits


@dataclass(frozen=True, slots=True, kw_only=True)
class PlannerConfig:
    horizon_knots: int = 16
    knot_dt_s: float = 0.5
    lane_change_duration_s: float = 4.0
    """Lateral move of the ego, comfortable (4 s; SUMO's drivers take 3 s)."""
    indicator_lead_s: float = 3.0
    lane_change_cost: float = 15.0
    """Cost of starting a lane change (discourages changes for small gains)."""
    keep_right_cost: float = 3.0
    """Per lane left of the rightmost lane at the end of the candidate (keep-right rule)."""
    hysteresis: float = 10.0
    """Another behaviour must be cheaper by this much to replace the committed one."""
    brake_light_mps2: float = -0.5
    """Brake light on below this acceleration."""
    safety_slack_tolerance_m: float = 0.5
    """A plan whose safety bound is violated by more than this (the QP's slack) is not safe: it
    counts as infeasible; with no safe candidate left the ego takes the least-risk plan, the same
    optimisation within the vehicle's physical limits (:mod:`coop_sim.planning.least_risk`)."""
    least_risk: LeastRiskLimits = field(default_factory=LeastRiskLimits)
    """The physical limits of the least-risk plan and the emergency braking."""
    no_passing_on_the_right: bool = True
    """Keep-right rules as on European motorways: the ego never passes a vehicle on its right."""
    alternatives_period_s: float = 0.3
    """The committed behaviour is replanned every tick; the alternatives to it every this often
    (a behaviour layer slower than the trajectory layer; it keeps the QPs per tick few)."""

    def __post_init__(self) -> None:
        if self.horizon_knots < 4 or not self.knot_dt_s > 0:
            raise ValueError("planner.horizon_knots must be >= 4 and planner.knot_dt_s > 0")
        if not self.lane_change_duration_s > 0 or self.indicator_lead_s < 0:
            raise ValueError("planner.lane_change_duration_s must be > 0 and planner.indicator_lead_s >= 0")


@dataclass(frozen=True, slots=True, kw_only=True)
class EgoState:
    t_s: float
    s_m: float
    d_m: float
    v_mps: float
    a_mps2: float
    length_m: float
    lane: int
    d_rate_mps: float = 0.0
    """Lateral speed (what the executed lateral plan gives now; left positive)."""
    d_accel_mps2: float = 0.0
    """Lateral acceleration (likewise)."""
