"""The trajectory planner: candidates x compositions -> QPs -> expected costs -> a behaviour.

Per controller tick: the *candidates* the ego's lateral state allows (keep lane, start a lane change
left/right, continue or abort a lane change in progress; :mod:`coop_sim.planning.lateral`) x the
likely *scene compositions* the prediction gives for that behaviour. Each pair is a longitudinal QP
(:mod:`coop_sim.planning.qp`) whose bounds come from the predicted occupancy of the ego's lane over
time (:mod:`coop_sim.planning.occupancy`). Identical QPs are solved once, by the solver the planner
is given (:mod:`coop_sim.planning.solver`). The selection (:mod:`coop_sim.planning.selection`) keeps
the committed behaviour unless another is better by ``hysteresis``; a lane change can be aborted
only before the ego crosses the lane line.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from coop_sim.perception.tracker import Track
from coop_sim.planning.inputs import EgoState, PlannerConfig
from coop_sim.planning.lateral import Candidate, LateralPlan, candidates
from coop_sim.planning.occupancy import Occupancy
from coop_sim.planning.qp import QPLimits, QPTemplate, build, consistent_initial_accel
from coop_sim.planning.selection import FAILED_COST, CandidateResult, select_behaviour
from coop_sim.planning.solver import Solver, SolveResult
from coop_sim.prediction.predictor import Prediction
from coop_sim.world.road import Corridor


@dataclass(frozen=True, slots=True, kw_only=True)
class TickPlan:
    chosen: CandidateResult | None
    """None: every candidate failed (fallback)."""
    all: tuple[CandidateResult, ...]
    qps_solved: int
    solve_time_ms: float
    jerk_first_mps3: float
    """Probability-weighted jerk of the first interval of the chosen plan (what is executed)."""
    times_s: np.ndarray = field(repr=False)
    s_plan_m: np.ndarray = field(repr=False)
    v_plan_mps: np.ndarray = field(repr=False)


class Planner:
    """Candidates x compositions -> QPs (deduplicated) -> expected costs -> the selected behaviour."""

    def __init__(self, corridor: Corridor, config: PlannerConfig, desired_speed_mps: float, solver: Solver) -> None:
        self.corridor = corridor
        self.config = config
        self.solver = solver
        self.desired_speed_mps = desired_speed_mps
        self.templates = {f: QPTemplate(config.horizon_knots, config.knot_dt_s, with_follower=f) for f in (False, True)}
        for tpl in self.templates.values():  # build the fixed matrices once, before the first tick
            _ = tpl.P, tpl.A

    @property
    def limits(self) -> QPLimits:
        """The ego's speed, acceleration and jerk limits the plans respect."""
        return self.templates[False].limits

    def plan(
        self, ego: EgoState, current: LateralPlan | None, prediction: Prediction, tracks: list[Track], alternatives: bool = True
    ) -> TickPlan:
        """Plan this tick; ``alternatives=False`` replans only the committed behaviour."""
        cfg = self.config
        times = self.templates[False].times()
        occ = Occupancy(ego.t_s, ego, tracks, times, self.corridor)
        cache: dict[bytes, SolveResult] = {}
        solve_ms = 0.0
        results = []
        options = candidates(ego, current, self.corridor, cfg)
        if not alternatives:
            options = options[:1]  # keep / continue: what the ego is doing
        for cand in options:
            comps = prediction.compositions[cand.lateral.behaviour]
            pairs = []
            expected = 0.0
            for comp in comps:
                upper, lower = occ.bounds(cand.lateral, comp, ego.t_s)
                tpl = self.templates[bool(np.isfinite(lower).any())]
                v0 = max(ego.v_mps, 0.0)
                qp = build(tpl, s0_m=ego.s_m, v0_mps=v0, a0_mps2=consistent_initial_accel(v0, ego.a_mps2, tpl), v_ref_mps=self.desired_speed_mps,
                           leader_bound_m=upper, follower_bound_m=lower)  # fmt: skip
                key = qp.key() + bytes([tpl.with_follower])
                res = cache.get(key)
                if res is None:
                    res = cache[key] = self.solver.solve(qp)
                    solve_ms += res.solve_time_ms
                pairs.append((comp, res))
                expected += comp.probability * (res.cost if res.ok else FAILED_COST)
            expected += self._behaviour_cost(cand)
            results.append(CandidateResult(candidate=cand, expected_cost=expected, results=tuple(pairs), ok=any(r.ok for _, r in pairs)))
        chosen = select_behaviour(results, self.config.hysteresis)
        jerk, s_plan, v_plan = 0.0, np.full(len(times), ego.s_m), np.full(len(times), ego.v_mps)
        if chosen is not None:
            tpl_ok = [(c, r) for c, r in chosen.results if r.ok]
            total = sum(c.probability for c, _ in tpl_ok)
            jerk = sum(c.probability * self._first_jerk(r, ego) for c, r in tpl_ok) / total
            best = max(tpl_ok, key=lambda cr: cr[0].probability)[1]
            s_plan, v_plan = self._profile(best)
        return TickPlan(chosen=chosen, all=tuple(results), qps_solved=len(cache), solve_time_ms=solve_ms,
                        jerk_first_mps3=jerk, times_s=times, s_plan_m=s_plan, v_plan_mps=v_plan)  # fmt: skip

    def _behaviour_cost(self, cand: Candidate) -> float:
        cfg = self.config
        cost = cfg.keep_right_cost * cand.lateral.to_lane
        if cand.new_lane_change:
            cost += cfg.lane_change_cost
        return cost

    # the state variables (s, v, a) have the same indices in both templates; only slacks differ
    def _first_jerk(self, res: SolveResult, ego: EgoState) -> float:
        tpl = self.templates[False]
        return (float(res.x[tpl.a(1)]) - ego.a_mps2) / tpl.dt_s

    def _profile(self, res: SolveResult) -> tuple[np.ndarray, np.ndarray]:
        tpl = self.templates[False]
        N = tpl.n_knots
        return res.x[tpl.s(0) : tpl.s(N) + 1].copy(), res.x[tpl.v(0) : tpl.v(N) + 1].copy()
