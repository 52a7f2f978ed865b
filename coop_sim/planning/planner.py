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

import dataclasses
import itertools
import math
from dataclasses import dataclass, field

import numpy as np

from coop_sim.perception.tracker import Track
from coop_sim.planning.inputs import EgoState, PlannerConfig
from coop_sim.planning.lateral import Candidate, LateralPlan, candidates, evasive_candidates
from coop_sim.planning.least_risk import braking_need, full_braking, relaxed_bounds
from coop_sim.planning.occupancy import Occupancy
from coop_sim.planning.qp import QPInstance, QPLimits, QPTemplate, TreeInstance, TreeTemplate, build, build_tree, consistent_initial_accel
from coop_sim.planning.selection import FAILED_COST, CandidateResult, select_behaviour
from coop_sim.planning.solver import Solver, SolveResult
from coop_sim.prediction.motifs import OPEN_WINDOW
from coop_sim.prediction.predictor import Composition, Prediction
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
    status: str = "ok"
    """``ok`` (a safe plan within the comfort limits), ``least_risk`` (none: the same optimisation
    within the physical limits restores safety), ``emergency`` (not even that: full braking) or
    ``failed`` (no candidate could be solved at all). An emergency with a chosen candidate: an evasive
    lane change with the full braking."""
    jerk_limit_mps3: float = math.inf
    """The jerk limit the executed interval keeps (the comfort limit, or the physical one)."""
    need_mps2: float = 0.0
    """The least constant braking that keeps the committed behaviour's safety bounds (a kinematic
    figure, for the events; 0 when nothing needs braking)."""
    headway_need_mps2: float = 0.0
    """The same with the safety rows' headway (``t_safe_s`` at the speed then): what the plan's
    safety bound asks, where a vehicle predicted to cut in close makes it far more than ``need_mps2``."""
    d_plan_m: np.ndarray = field(default_factory=lambda: np.zeros(0), repr=False)
    """The chosen plan's lateral position at the knots (its lateral plan; empty: none chosen)."""
    cost_terms: dict[str, float] = field(default_factory=dict)
    """The chosen plan's cost by term, its most probable branch (:func:`cost_terms`)."""

    @property
    def behaviour(self) -> str:
        """keep, change_left or change_right: what the chosen plan does (keep when none is)."""
        return self.chosen.candidate.lateral.behaviour if self.chosen is not None else "keep"


def cost_terms(tpl: QPTemplate, x: np.ndarray, v_ref_mps: float) -> dict[str, float]:
    """A longitudinal solution's cost by term: ``utility`` (speed off the reference), ``comfort``
    (acceleration and jerk), ``safety`` (the safety and follower slacks' penalties) and ``headway``
    (the comfort headway's slack), in the QP's cost units."""
    w, N, dt = tpl.weights, tpl.n_knots, tpl.dt_s
    v = x[tpl.v(1) : tpl.v(N) + 1]
    a = x[tpl.a(0) : tpl.a(N) + 1]
    slack = [x[tpl.slack(k, 1) : tpl.slack(k, N) + 1] for k in range(tpl.n_slack_kinds)]
    safety = w.safety_quadratic * float(slack[0] @ slack[0]) + w.safety_linear * float(slack[0].sum())
    if tpl.with_follower:
        safety += w.follower_quadratic * float(slack[2] @ slack[2]) + w.follower_linear * float(slack[2].sum())
    return {
        "utility": w.speed * float(((v - v_ref_mps) ** 2).sum()),
        "comfort": w.accel * float((a[1:] ** 2).sum()) + w.jerk * float((np.diff(a) / dt) @ (np.diff(a) / dt)),
        "safety": safety,
        "headway": w.comfort_quadratic * float(slack[1] @ slack[1]),
    }


def window_weights(window: tuple[float, ...], shared_s: float) -> tuple[float, ...]:
    """Probability weights of a crossing window's crossing times (relative, ascending).

    The crossing time is taken as uniform over the window: the window's ends are all the
    prediction knows of it, and the uniform distribution is the one that assumes nothing more
    (maximum entropy on an interval). The branches follow what the ego will know when its shared
    first interval (``shared_s``) is over: whether the vehicle has begun to move. The earliest
    crossing stands for the crossings within ``shared_s`` of the window's start (probability
    ``shared_s / length`` under the uniform distribution): the one the executed interval cannot wait
    for. The later ones share the rest equally: if the vehicle does not move meanwhile, the next
    tick plans the remaining window again. Every branch stays safe whatever its weight, so a small
    weight makes the hedge against an immediate crossing cheap, never unsafe. (A window no longer
    than one interval per branch: equal weights.)"""
    n = len(window)
    if n == 1:
        return (1.0,)
    first = min(1.0 / n, shared_s / max(window[-1] - window[0], 1e-9))
    return (first, *([(1.0 - first) / (n - 1)] * (n - 1)))


@dataclass(slots=True, kw_only=True)
class PlanningPass:
    """What the candidates of one planning pass share: the templates (comfort or physical limits),
    the least-risk problem's occupancy now (None: the comfort pass), the problems solved so far
    (identical ones are solved once) and their solve time."""

    templates: dict[bool, QPTemplate]
    now: Occupancy | None = None
    cache: dict[bytes, tuple[SolveResult, tuple[SolveResult, ...]]] = field(default_factory=dict)
    solve_ms: float = 0.0


class Planner:
    """Candidates x compositions -> QPs (deduplicated) -> expected costs -> the selected behaviour."""

    def __init__(self, corridor: Corridor, config: PlannerConfig, desired_speed_mps: float, solver: Solver) -> None:
        self.corridor = corridor
        self.config = config
        self.solver = solver
        self.desired_speed_mps = desired_speed_mps
        self.templates = {f: QPTemplate(config.horizon_knots, config.knot_dt_s, with_follower=f) for f in (False, True)}
        # the least-risk problem: the same optimisation within the vehicle's physical limits
        lr = config.least_risk
        physical = dataclasses.replace(QPLimits(), a_min_mps2=-lr.decel_mps2, j_max_mps3=lr.jerk_mps3)
        self.relaxed = {f: QPTemplate(config.horizon_knots, config.knot_dt_s, with_follower=f, limits=physical) for f in (False, True)}
        for tpl in (*self.templates.values(), *self.relaxed.values()):  # build the fixed matrices once, before the first tick
            _ = tpl.P, tpl.A
        self._trees: dict[tuple[bool, int], TreeTemplate] = {}

    @property
    def limits(self) -> QPLimits:
        """The ego's speed, acceleration and jerk limits the plans respect."""
        return self.templates[False].limits

    def plan(
        self, ego: EgoState, current: LateralPlan | None, prediction: Prediction, tracks: list[Track], alternatives: bool = True
    ) -> TickPlan:
        """Plan this tick; ``alternatives=False`` replans only the committed behaviour.

        Each candidate is one optimisation over its compositions: a contingency plan whose first
        interval is shared (what is executed) and whose branches, one per composition and crossing
        time of its changers' windows (for a changer not moving yet), are each kept safe, their costs
        weighted by probability. A candidate with one branch is the plain QP.
        """
        cfg = self.config
        times = self.templates[False].times()
        occ = Occupancy(
            ego.t_s, ego, tracks, times, self.corridor, self.limits.standstill_gap_m,
            no_passing_on_the_right=cfg.no_passing_on_the_right, t_safe_s=self.limits.t_safe_s,
        )  # fmt: skip
        options = candidates(ego, current, self.corridor, cfg)
        if not alternatives:
            options = options[:1]  # keep / continue: what the ego is doing
        results, solve_ms, n_qps = self._evaluate(options, ego, prediction, occ, self.templates)
        chosen = select_behaviour(results, self.config.hysteresis)
        status, jerk_limit = "ok", self.limits.j_max_mps3
        committed = results[0]
        need = headway_need = 0.0
        if chosen is None and not any(r.solved for r in results):
            status = "failed"  # the solver fails (not the scene): the careful driver's fallback
        elif chosen is None:
            need = braking_need(ego.s_m, ego.v_mps, times[1:], committed.safety_bounds_m)
            headway_need = braking_need(ego.s_m, ego.v_mps, times[1:], committed.safety_bounds_m, self.limits.t_safe_s)
            # no safe plan within the comfort limits: the same optimisation within the physical
            # ones, over what the ego is doing and an evasive lane change that moves at once
            extra = evasive_candidates(ego, current, self.corridor, cfg.least_risk.evasive_lane_change_s)
            every = candidates(ego, current, self.corridor, cfg)
            now = Occupancy(
                ego.t_s, ego, tracks, np.zeros(2), self.corridor, self.limits.standstill_gap_m,
                no_passing_on_the_right=cfg.no_passing_on_the_right, t_safe_s=self.limits.t_safe_s,
            )  # fmt: skip
            risky, ms, n = self._evaluate([*every, *extra], ego, prediction, occ, self.relaxed, now)
            solve_ms, n_qps = solve_ms + ms, n_qps + n
            # braking first, the committed behaviour kept as in any tick; an evasive lane change
            # only where braking alone cannot restore safety
            chosen = select_behaviour([r for r in risky if not r.candidate.evasive], cfg.hysteresis)
            if chosen is None:
                chosen = select_behaviour([r for r in risky if r.candidate.evasive], 0.0)
            if chosen is not None:
                status, jerk_limit = "least_risk", cfg.least_risk.jerk_mps3
            else:
                # not even that: the emergency, full braking; out of the lane too where an evasive
                # move leaves less of the conflict than braking in it
                status = "emergency"
                solved = [r for r in risky if r.solved]
                straight = min((r.safety_slack_m for r in solved if not r.candidate.evasive), default=math.inf)
                evasive = min((r for r in solved if r.candidate.evasive), key=lambda r: r.safety_slack_m, default=None)
                if evasive is not None and evasive.safety_slack_m < straight - cfg.safety_slack_tolerance_m:
                    chosen = evasive
            results = [*results, *risky]
        jerk, s_plan, v_plan = 0.0, np.full(len(times), ego.s_m), np.full(len(times), ego.v_mps)
        d_plan, terms = np.zeros(0), {}
        if chosen is not None:
            # the shared first interval is the same in every branch: what is executed
            first = chosen.results[0][1]
            jerk = self._first_jerk(first, ego)
            best = max(chosen.results, key=lambda cr: cr[0].probability)[1]
            s_plan, v_plan = self._profile(best)
            d_plan = chosen.candidate.lateral.d_along(ego.t_s + times, self.corridor)
            tpl = self.templates[bool(best.x.size > self.templates[False].n_vars)]
            terms = cost_terms(tpl, best.x, self.desired_speed_mps) if best.ok else {}
            terms |= {"lateral": chosen.lateral_cost, "behaviour": self._behaviour_cost(chosen.candidate)}
        return TickPlan(chosen=chosen, all=tuple(results), qps_solved=n_qps, solve_time_ms=solve_ms,
                        jerk_first_mps3=jerk, times_s=times, s_plan_m=s_plan, v_plan_mps=v_plan,
                        status=status, jerk_limit_mps3=jerk_limit, need_mps2=need, headway_need_mps2=headway_need, d_plan_m=d_plan,
                        cost_terms=terms)  # fmt: skip

    def _evaluate(
        self,
        options: list[Candidate],
        ego: EgoState,
        prediction: Prediction,
        occ: Occupancy,
        templates: dict[bool, QPTemplate],
        now: Occupancy | None = None,
    ) -> tuple[list[CandidateResult], float, int]:
        """Each candidate's optimisation over its branches: (results, solve time in ms, problems solved).
        ``now``: the occupancy at this instant, for the least-risk problem
        (:func:`~coop_sim.planning.least_risk.relaxed_bounds`: the violation may not grow)."""
        ps = PlanningPass(templates=templates, now=now)
        results = [self._candidate(cand, ego, prediction, occ, ps) for cand in options]
        return results, ps.solve_ms, len(ps.cache)

    def _candidate(self, cand: Candidate, ego: EgoState, prediction: Prediction, occ: Occupancy, ps: PlanningPass) -> CandidateResult:
        """One candidate's plan: here its longitudinal optimisation along its parametrised lateral
        profile (a planner that shapes the lateral motion too overrides this)."""
        return self._longitudinal(cand, ego, prediction, occ, ps)[0]

    def _longitudinal(
        self,
        cand: Candidate,
        ego: EgoState,
        prediction: Prediction,
        occ: Occupancy,
        ps: PlanningPass,
        branches: list[tuple[float, Composition, dict[str, float]]] | None = None,
    ) -> tuple[CandidateResult, list[tuple[float, Composition, dict[str, float]]]]:
        """The candidate's contingency QP along its lateral plan: (its result, its branches;
        ``branches``: the candidate's, when the caller has them already)."""
        cfg = self.config
        v0 = max(ego.v_mps, 0.0)
        if branches is None:
            branches = self._branches(prediction, cand.lateral.behaviour, occ)
        bounds = [occ.bounds(cand.lateral, comp, ego.t_s, crossing) for _, comp, crossing in branches]
        now = ps.now
        if now is not None:
            # the least-risk problem: no closer than now, or than braking at the limit leaves at
            # the first knot (a vehicle cutting in close), and safe by the horizon's end
            front = ego.s_m + self.limits.t_safe_s * v0
            t1 = float(self.templates[False].times()[1])
            ds, v1 = full_braking(v0, ego.a_mps2, t1, cfg.least_risk)
            front1 = ego.s_m + ds + self.limits.t_safe_s * v1
            bounds = [
                (
                    relaxed_bounds(u, max(front - float(now.bounds(cand.lateral, comp, ego.t_s, crossing)[0][0]), front1 - float(u[0]))),
                    c,
                    lo,
                )
                for (u, c, lo), (_, comp, crossing) in zip(bounds, branches, strict=True)
            ]
        tpl = ps.templates[any(bool(np.isfinite(lower).any()) for _, _, lower in bounds)]
        qp, of_branch, n_merged = self._problem(tpl, ego, v0, bounds, [w for w, _, _ in branches])
        key = qp.key() + bytes([tpl.with_follower, n_merged])
        hit = ps.cache.get(key)
        if hit is None:
            res = self.solver.solve(qp)
            ps.solve_ms += res.solve_time_ms
            hit = ps.cache[key] = (res, self._split(qp, res))
        res, per_merged = hit
        per_branch = tuple(per_merged[k] for k in of_branch)
        pairs = tuple((comp, r) for (_, comp, _), r in zip(branches, per_branch, strict=True))
        if res.ok:
            slack = float(self._violation(tpl, per_branch).max(initial=0.0))
            safe = slack <= cfg.safety_slack_tolerance_m
            if now is not None and tpl.with_follower:
                # out of a conflict, never into the side of another: the target lane's follower
                # bound is as hard as the leader's
                safe = safe and float(self._violation(tpl, per_branch, kind=2).max(initial=0.0)) <= cfg.safety_slack_tolerance_m
        else:
            slack, safe = math.inf, False
        expected = (res.cost if safe else FAILED_COST) + self._behaviour_cost(cand)
        result = CandidateResult(
            candidate=cand, expected_cost=expected, results=pairs, ok=safe, solved=res.ok, safety_slack_m=slack,
            safety_bounds_m=tuple(upper for upper, _, _ in bounds),
        )  # fmt: skip
        return result, branches

    def _problem(
        self, tpl: QPTemplate, ego: EgoState, v0: float, bounds: list[tuple[np.ndarray, np.ndarray, np.ndarray]], weights: list[float]
    ) -> tuple[QPInstance | TreeInstance, list[int], int]:
        """A candidate's optimisation from its branches' bounds and weights: (the QP, the merged
        branch each branch is, how many merged branches)."""
        a0 = consistent_initial_accel(v0, ego.a_mps2, tpl)
        singles = [
            build(
                tpl,
                s0_m=ego.s_m,
                v0_mps=v0,
                a0_mps2=a0,
                v_ref_mps=self.desired_speed_mps,
                leader_bound_m=upper,
                follower_bound_m=lower,
                comfort_bound_m=comfort,
            )
            for upper, comfort, lower in bounds
        ]
        # branches with the same bounds are one branch of their summed weight (the same optimum:
        # a composition that changes nothing in the ego's lanes adds nothing to solve)
        unique: dict[bytes, int] = {}
        of_branch = [unique.setdefault(single.key(), len(unique)) for single in singles]
        merged = [singles[of_branch.index(k)] for k in range(len(unique))]
        if len(merged) == 1:
            return merged[0], of_branch, 1
        summed = np.zeros(len(merged))
        np.add.at(summed, of_branch, weights)
        return build_tree(self._tree(tpl, len(merged)), merged, summed), of_branch, len(merged)

    def _branches(self, prediction: Prediction, behaviour: str, occ: Occupancy) -> list[tuple[float, Composition, dict[str, float]]]:
        """(weight, composition, crossing times) of the branches of a candidate: its compositions,
        each changer not moving yet spread over the crossing times of its window. One rule for every
        predicted change: what the planner reads is the probability (in the composition) and the
        window, never who predicted it."""
        preds = prediction.vehicles.get(behaviour, {})
        shared_s = self.config.knot_dt_s  # the tree's shared first interval (n_shared = 1)
        out: list[tuple[float, Composition, dict[str, float]]] = []
        for comp in prediction.compositions[behaviour]:
            windows = {
                vid: occ.crossing_times(occ.by_id[vid], p.window(d) if (p := preds.get(vid)) is not None else OPEN_WINDOW)
                for vid, d in comp.changers().items()
                if vid in occ.by_id and not occ.moving_towards(occ.by_id[vid], d)
            }
            if not windows:
                out.append((comp.probability, comp, {}))
                continue
            weighted = [tuple(zip(window, window_weights(window, shared_s), strict=True)) for window in windows.values()]
            for combo in itertools.product(*weighted):
                w = comp.probability * math.prod(wk for _, wk in combo)
                out.append((w, comp, dict(zip(windows, (t for t, _ in combo), strict=True))))
        return out

    @staticmethod
    def _violation(tpl: QPTemplate, branches: tuple[SolveResult, ...], kind: int = 0) -> np.ndarray:
        """Per knot 1..N, the largest violation of the safety bound (``kind`` 2: the follower bound;
        m, >= 0) over the branches of a solved plan."""
        idx = [tpl.slack(kind, i) for i in range(1, tpl.n_knots + 1)]
        return np.maximum(np.max([r.x[idx] for r in branches], axis=0), 0.0)

    def _tree(self, base: QPTemplate, n: int) -> TreeTemplate:
        key = (base.with_follower, n)
        if key not in self._trees:
            self._trees[key] = TreeTemplate(base, n, n_shared=1)
        return self._trees[key]

    def _split(self, qp: QPInstance | TreeInstance, res: SolveResult) -> tuple[SolveResult, ...]:
        """Per-branch results of a solve (the whole solve for a plain QP)."""
        if isinstance(qp, QPInstance):
            return (res,)
        out = []
        for k, br in enumerate(qp.branches):
            x = qp.branch_x(res.x, k) if res.ok else np.zeros(br.template.n_vars)
            cost = float(0.5 * x @ (br.P @ x) + br.q @ x + br.constant) if res.ok else float("inf")
            out.append(SolveResult(res.status, res.ok, x, cost, res.iterations, 0.0))
        return tuple(out)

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
