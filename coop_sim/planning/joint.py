"""The joint planner: acceleration and lateral position optimised together (the paper's planner).

Per candidate behaviour and its compositions, two convex problems over the same knots, solved with
Clarabel and iterated to agreement (the path/speed split of Apollo's EM planner, Fan et al. 2018,
arXiv:1807.08048, with both halves parametrised in time):

1. the *lateral* QP (:mod:`coop_sim.planning.lateral_qp`) from the ego's lateral state to the
   behaviour's target lane, first free (no vehicle bounds: the manoeuvre the weights alone give);
2. the *longitudinal* contingency QP along that lateral profile (:mod:`coop_sim.planning.qp`, the
   one the longitudinal planner solves): a vehicle constrains the ego's speed only while their
   bodies overlap sideways on the plans;
3. the lateral bounds of that longitudinal plan (:meth:`~coop_sim.planning.occupancy.Occupancy.lateral_bounds`:
   the ego keeps to its side of every vehicle it is longitudinally too close to); the two agree
   when the lateral profile keeps these bounds and is the best within them (the free one, or one
   solved within the same bounds); else the lateral QP again within them, and the longitudinal one
   along the new profile, up to ``iterations`` times.

So when a lane change starts (after the indicator's lead, or later: it waits while the target
gap is taken), how fast the ego moves across and whether it waits or slows for a gap are what the
two costs and the bounds make them. A plan whose halves still disagree after the last iteration by
more than the safety tolerance is not safe (in the comfort pass). A candidate's cost is its
longitudinal cost plus what the scene adds to its lateral manoeuvre (the lateral QP's cost less its
free cost: the manoeuvre itself is priced by ``lane_change_cost`` as in the longitudinal planner).

What stays as in :class:`~coop_sim.planning.planner.Planner`: the candidates, the contingency tree
(a shared first interval), the behaviour selection, the least-risk pass; keeping a lane is not
shaped (the ego stays at its lane's centre), and an evasive move keeps its parametrised profile
(it signals and moves at once, over ``least_risk.evasive_lane_change_s``). If a lateral QP cannot be
solved, the candidate falls back on its parametrised profile.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field

import numpy as np

from coop_sim.planning.inputs import EgoState, PlannerConfig
from coop_sim.planning.lateral import Candidate, LateralPlan, Profile
from coop_sim.planning.lateral_qp import LateralInstance, LateralLimits, LateralTemplate, LateralWeights, build_lateral, violation
from coop_sim.planning.occupancy import EGO_WIDTH_M, Occupancy
from coop_sim.planning.planner import Planner, PlanningPass
from coop_sim.planning.selection import CandidateResult
from coop_sim.planning.solver import Solver, SolveResult
from coop_sim.prediction.predictor import Prediction
from coop_sim.world.road import Corridor


@dataclass(frozen=True, slots=True, kw_only=True)
class JointConfig(PlannerConfig):
    """The longitudinal planner's settings plus the lateral problem's."""

    lateral_weights: LateralWeights = field(default_factory=LateralWeights)
    lateral_limits: LateralLimits = field(default_factory=LateralLimits)
    lateral_physical: LateralLimits = field(default_factory=lambda: LateralLimits(accel_mps2=4.0, jerk_mps3=15.0))
    """The lateral limits of the least-risk pass (out of a conflict): 4 m/s^2 and 15 m/s^3, about
    the parametrised evasive move's peaks (3.2 m/s^2 and 13 m/s^3 over 2.5 s) with room to spare, and
    within the tyres' grip (about 8 m/s^2 on a dry road)."""
    iterations: int = 3
    """Lateral re-solves after the first longitudinal one, at most (the path/speed iteration)."""
    lateral_tolerance_m: float = 0.05
    """How far a profile may leave its lateral bounds and still agree with them (the lateral rule
    waits at the lane's centre, so this is well inside the lane; the solver's own tolerance is far
    below it)."""

    def __post_init__(self) -> None:
        PlannerConfig.__post_init__(self)
        if self.iterations < 0:
            raise ValueError("planner.iterations must be >= 0")


class JointPlanner(Planner):
    """:class:`~coop_sim.planning.planner.Planner` with the lateral motion optimised too."""

    config: JointConfig

    def __init__(self, corridor: Corridor, config: PlannerConfig, desired_speed_mps: float, solver: Solver) -> None:
        if not isinstance(config, JointConfig):
            config = JointConfig(**{f.name: getattr(config, f.name) for f in dataclasses.fields(PlannerConfig)})
        super().__init__(corridor, config, desired_speed_mps, solver)
        self.lateral_template = LateralTemplate(
            config.horizon_knots, config.knot_dt_s, weights=config.lateral_weights, limits=config.lateral_limits
        )
        self.lateral_relaxed = LateralTemplate(
            config.horizon_knots, config.knot_dt_s, weights=config.lateral_weights, limits=config.lateral_physical
        )
        for tpl in (self.lateral_template, self.lateral_relaxed):
            _ = tpl.P, tpl.A

    def _candidate(self, cand: Candidate, ego: EgoState, prediction: Prediction, occ: Occupancy, ps: PlanningPass) -> CandidateResult:
        if cand.lateral.kind == "keep" or cand.evasive:
            return super()._candidate(cand, ego, prediction, occ, ps)
        cfg = self.config
        tol = cfg.lateral_tolerance_m
        v_now = np.full(cfg.horizon_knots, max(ego.v_mps, 0.0))
        free = self._shape(cand, ego, v_now, None, ps)
        if free is None:
            return super()._candidate(cand, ego, prediction, occ, ps)
        lateral, lat_cost = free
        abs_t = ego.t_s + occ.times
        towards = int(np.sign(self.corridor.lane_centre_d(cand.lateral.to_lane) - ego.d_m))
        used: tuple[np.ndarray, np.ndarray] | None = None  # the bounds the profile was solved within
        branches = self._branches(prediction, cand.lateral.behaviour, occ)  # the same in every iteration
        for iteration in range(cfg.iterations + 1):
            shaped = dataclasses.replace(cand, lateral=lateral)
            res, _ = self._longitudinal(shaped, ego, prediction, occ, ps, branches)
            if not res.solved:
                return res
            plans = [self._profile(r) for _, r in res.results]  # (s, v) at knots 0..N per branch
            v_plans = [v[1:] for _, v in plans]
            lo, hi = np.full(len(abs_t), -np.inf), np.full(len(abs_t), np.inf)
            for (_, comp, crossing), (s_b, _), v_b in zip(branches, plans, v_plans, strict=True):
                lo_b, hi_b = occ.lateral_bounds(comp, crossing, s_b[1:], v_b, cfg.safety_slack_tolerance_m, towards)
                lo, hi = np.maximum(lo, lo_b), np.minimum(hi, hi_b)
            off = violation(lateral.d_along(abs_t, self.corridor), lo, hi)
            # agreed: the profile keeps the bounds of the plan along it, and is the best within them
            # (the free one, or one solved within these very bounds)
            same = used is not None and np.array_equal(used[0], lo) and np.array_equal(used[1], hi)
            if (off <= tol and (used is None or same)) or iteration == cfg.iterations:
                break
            again = self._shape(cand, ego, np.min(v_plans, axis=0), (lo, hi), ps)
            if again is None:
                break
            lateral, lat_cost = again
            used = (lo, hi)
        extra = max(lat_cost - free[1], 0.0)
        # in the least-risk pass the longitudinal criteria decide (the follower bound is hard there)
        ok = res.ok and (off <= tol or ps.now is not None)
        return dataclasses.replace(res, expected_cost=res.expected_cost + extra, ok=ok, lateral_slack_m=off, lateral_cost=extra)

    def _shape(
        self, cand: Candidate, ego: EgoState, v_plan_mps: np.ndarray, vehicles: tuple[np.ndarray, np.ndarray] | None, ps: PlanningPass
    ) -> tuple[LateralPlan, float] | None:
        """The candidate's lateral profile from the ego's lateral state, within ``vehicles``' bounds
        (None: free), with its cost; None if it cannot be solved."""
        # the least-risk pass: the same optimisation within the physical limits, sideways too
        tpl = self.lateral_template if ps.now is None else self.lateral_relaxed
        lim = tpl.limits
        lat, corr = cand.lateral, self.corridor
        abs_t = ego.t_s + tpl.times()
        d0, target = ego.d_m, corr.lane_centre_d(lat.to_lane)
        origin = corr.lane_centre_d(lat.origin_lane)
        # the lanes the move spans, never past the target's centre (no overshoot); on the far side
        # of the origin's centre as far as the ego fits in its lane
        margin = 0.5 * (corr.lane_width_m - EGO_WIDTH_M)
        lo_road, hi_road = min(d0, origin, target), max(d0, origin, target)
        if target >= d0:
            lo_road -= margin
            hi_road += lim.target_margin_m
        if target <= d0:
            hi_road += margin
            lo_road -= lim.target_margin_m
        n = tpl.n_knots
        lo, hi = np.full(n, lo_road), np.full(n, hi_road)
        cap = np.maximum(lim.heading_tan * np.maximum(v_plan_mps, 0.0), lim.min_cap_mps)
        # a lane change one way only, towards its target (moving back is an abort, which may first
        # have to take out the ego's lateral speed the other way)
        towards = np.sign(target - d0) if lat.kind == "change" else 0.0
        rate_lo = np.where(towards > 0, 0.0, -cap) if towards != 0 else -cap
        rate_hi = np.where(towards < 0, 0.0, cap) if towards != 0 else cap
        if lat.kind == "change":
            # the indicator's lead: no lateral move before it is over (nor in the interval it ends in)
            held = abs_t[:-1] < lat.decided_t_s + self.config.indicator_lead_s - 1e-9
            lo[held] = hi[held] = d0
            rate_lo[held] = rate_hi[held] = 0.0
        qp = build_lateral(
            tpl, d0_m=d0, rate0_mps=ego.d_rate_mps, accel0_mps2=ego.d_accel_mps2, target_d_m=target,
            road_lo_m=lo, road_hi_m=hi, rate_lo_mps=rate_lo, rate_hi_mps=rate_hi,
            vehicle_lo_m=None if vehicles is None else vehicles[0], vehicle_hi_m=None if vehicles is None else vehicles[1],
        )  # fmt: skip
        res = self._solve_lateral(qp, ps)
        if not res.ok:
            return None
        x = res.x
        d = x[tpl.d(0) : tpl.d(n) + 1]
        rate = x[tpl.r(0) : tpl.r(n) + 1]
        accel = x[tpl.c(0) : tpl.c(n) + 1]
        profile = Profile.of(abs_t, d, rate, accel, from_d_m=lat.from_d_m, to_d_m=target)
        start = profile.move_start_t_s if math.isfinite(profile.move_start_t_s) else lat.move_start_t_s
        end = profile.end_t_s
        shaped = dataclasses.replace(
            lat, profile=profile, move_start_t_s=start, duration_s=(end - start) if math.isfinite(end) else math.inf
        )
        return shaped, res.cost

    def _solve_lateral(self, qp: LateralInstance, ps: PlanningPass) -> SolveResult:
        """A lateral QP, solved once per pass (the free manoeuvre of two candidates is often one)."""
        key = b"lateral" + qp.key()
        hit = ps.cache.get(key)
        if hit is None:
            res = self.solver.solve(qp)  # type: ignore[arg-type]
            ps.solve_ms += res.solve_time_ms
            hit = ps.cache[key] = (res, (res,))
        return hit[0]
