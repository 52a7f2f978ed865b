"""Trajectory planning and behaviour selection (pure; Clarabel behind :mod:`coop_sim.clarabel_solver`).

Per controller tick: the *candidates* the ego's lateral state allows (keep lane, start a lane change
left/right, continue or abort a lane change in progress) x the likely *scene compositions* the
prediction gives for that behaviour. Each pair is a longitudinal QP (:mod:`coop_sim.qp`) whose bounds
come from the predicted positions of the vehicles occupying the ego's lane over time (current lane
until the ego crosses the line, target lane after; a predicted cut-in from its predicted entry) and
from the target-lane follower while the ego changes lanes. Identical QPs are solved once.

A candidate's expected cost is the composition-probability-weighted sum of its QP costs (failed
solves cost ``FAILED_COST``) plus behaviour costs (starting a lane change, lane preference). The
selection keeps the committed behaviour unless another is better by ``hysteresis``; a lane change
can be aborted only before the ego crosses the lane line.

Lateral motion is a parametrised profile: a quintic smoothstep from one lane centre to the other
over ``lane_change_duration_s``, starting ``indicator_lead_s`` after the decision (the indicator
goes on 3 s before the lateral move).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from coop_sim import clarabel_solver
from coop_sim.clarabel_solver import SolveResult
from coop_sim.frames import Corridor
from coop_sim.perception import Track
from coop_sim.prediction import Composition, Prediction
from coop_sim.qp import QPTemplate, build, consistent_initial_accel

#: Cost of a candidate whose QP failed or was infeasible (any feasible plan is cheaper).
FAILED_COST = 1.0e7
#: A vehicle changing lanes occupies both lanes from this long before to this long after it
#: crosses the line (half of a 3 s lateral move, conservatively rounded up).
OCCUPY_BOTH_S = 0.8
#: Predicted lateral move of another vehicle that has not started yet (SUMO's lane-change duration).
OTHER_LANE_CHANGE_S = 3.0
#: Time headway the target-lane follower needs behind the ego when the ego moves in front of it.
FOLLOWER_HEADWAY_S = 0.6
#: Other vehicles are predicted with their estimated acceleration for this long, then at constant
#: speed (a constant-acceleration model is only good for a short time; a car braking behind a truck
#: keeps braking for a while, one accelerating away keeps going).
CONSTANT_ACCEL_S = 2.0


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
    alternatives_period_s: float = 0.3
    """The committed behaviour is replanned every tick; the alternatives to it every this often
    (a behaviour layer slower than the trajectory layer; it keeps the QPs per tick few)."""

    def __post_init__(self) -> None:
        if self.horizon_knots < 4 or not self.knot_dt_s > 0:
            raise ValueError("planner.horizon_knots must be >= 4 and planner.knot_dt_s > 0")
        if not self.lane_change_duration_s > 0 or self.indicator_lead_s < 0:
            raise ValueError("planner.lane_change_duration_s must be > 0 and planner.indicator_lead_s >= 0")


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
        d = self.direction
        return "left" if d > 0 else "right" if d < 0 else "keep"


@dataclass(frozen=True, slots=True, kw_only=True)
class EgoState:
    t_s: float
    s_m: float
    d_m: float
    v_mps: float
    a_mps2: float
    length_m: float
    lane: int


@dataclass(frozen=True, slots=True, kw_only=True)
class Candidate:
    name: str
    """keep, change_left, change_right, continue, abort."""
    lateral: LateralPlan
    new_lane_change: bool


@dataclass(frozen=True, slots=True, kw_only=True)
class CandidateResult:
    candidate: Candidate
    expected_cost: float
    results: tuple[tuple[Composition, SolveResult], ...]
    ok: bool
    """At least one composition solved."""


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


def predict_positions(s_m: float, v_mps: float, a_mps2: float, times: np.ndarray) -> np.ndarray:
    """Constant acceleration for ``CONSTANT_ACCEL_S`` (never reversing), constant speed after."""
    v = max(v_mps, 0.0)
    t_a = CONSTANT_ACCEL_S if a_mps2 >= 0.0 else min(CONSTANT_ACCEL_S, v / -a_mps2 if a_mps2 < 0 else CONSTANT_ACCEL_S)
    ta = np.minimum(times, t_a)
    v_after = v + a_mps2 * t_a
    return s_m + v * ta + 0.5 * a_mps2 * ta * ta + v_after * (times - ta)


class _Occupancy:
    """Predicted positions and lane occupancy of the tracked vehicles over the horizon's knots."""

    def __init__(self, t0_s: float, ego: EgoState, tracks: list[Track], times: np.ndarray, corridor: Corridor) -> None:
        self.times = times[1:]  # knots 1..N, relative
        self.corridor = corridor
        self.ego = ego
        self.tracks = [t for t in tracks if t.confirmed and not math.isnan(t.s_m)]
        self.pos = {t.vehicle_id: predict_positions(t.s_m, t.speed_mps, t.accel_mps2, self.times) for t in self.tracks}
        self.by_id = {t.vehicle_id: t for t in self.tracks}
        self._cache: dict[tuple[str, int], tuple[int, int, np.ndarray, np.ndarray]] = {}

    def lanes_of(self, tr: Track, direction: int) -> tuple[int, int, np.ndarray, np.ndarray]:
        """(origin lane, target lane, mask in origin, mask in target) over the knots."""
        key = (tr.vehicle_id, direction)
        hit = self._cache.get(key)
        if hit is not None:
            return hit
        lane = tr.lane
        if direction == 0:
            ones = np.ones(len(self.times), dtype=bool)
            out = (lane, lane, ones, ones)
        else:
            target = lane + direction
            line_d = self.corridor.lane_centre_d(lane) + 0.5 * direction * self.corridor.lane_width_m
            lat = tr.lat_speed_mps * direction
            if lat > 0.3:  # already moving: time to the line at the current lateral speed
                t_cross = max((line_d - tr.d_m) * direction, 0.0) / lat
            else:
                t_cross = 0.5 * OTHER_LANE_CHANGE_S
            out = (lane, target, self.times < t_cross + OCCUPY_BOTH_S, self.times >= t_cross - OCCUPY_BOTH_S)
        self._cache[key] = out
        return out

    def bounds(self, lateral: LateralPlan, composition: Composition, t0_s: float) -> tuple[np.ndarray, np.ndarray]:
        """Leader (upper) and follower (lower) bounds on the ego's centre at knots 1..N."""
        ego = self.ego
        abs_t = t0_s + self.times
        ego_lane = np.array([lateral.lane_at(t) for t in abs_t])
        upper = np.full(len(self.times), np.inf)
        lower = np.full(len(self.times), -np.inf)
        changers = composition.changers()
        follower_lane = lateral.to_lane if lateral.kind == "change" and lateral.to_lane != lateral.origin_lane else None
        intruding = abs_t >= lateral.move_start_t_s
        for tr in self.tracks:
            o_lane, t_lane, in_o, in_t = self.lanes_of(tr, changers.get(tr.vehicle_id, 0))
            occ_ego = (in_o & (ego_lane == o_lane)) | (in_t & (ego_lane == t_lane))
            half = 0.5 * (tr.length_m + ego.length_m)
            if tr.s_m > ego.s_m:
                if occ_ego.any():
                    bound = self.pos[tr.vehicle_id] - half
                    upper = np.where(occ_ego, np.minimum(upper, bound), upper)
            elif follower_lane is not None:
                occ_f = intruding & ((in_o & (o_lane == follower_lane)) | (in_t & (t_lane == follower_lane)))
                if occ_f.any():
                    bound = self.pos[tr.vehicle_id] + half + FOLLOWER_HEADWAY_S * max(tr.speed_mps, 0.0)
                    lower = np.where(occ_f, np.maximum(lower, bound), lower)
        return upper, lower


class Planner:
    """Candidates x compositions -> QPs (deduplicated) -> expected costs -> the selected behaviour."""

    def __init__(self, corridor: Corridor, config: PlannerConfig, desired_speed_mps: float) -> None:
        self.corridor = corridor
        self.config = config
        self.desired_speed_mps = desired_speed_mps
        self.templates = {f: QPTemplate(config.horizon_knots, config.knot_dt_s, with_follower=f) for f in (False, True)}
        for tpl in self.templates.values():  # build the fixed matrices once, before the first tick
            _ = tpl.P, tpl.A

    def plan(
        self, ego: EgoState, current: LateralPlan | None, prediction: Prediction, tracks: list[Track], alternatives: bool = True
    ) -> TickPlan:
        """Plan this tick; ``alternatives=False`` replans only the committed behaviour."""
        cfg = self.config
        times = self.templates[False].times()
        occ = _Occupancy(ego.t_s, ego, tracks, times, self.corridor)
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
                    res = cache[key] = clarabel_solver.solve(qp)
                    solve_ms += res.solve_time_ms
                pairs.append((comp, res))
                expected += comp.probability * (res.cost if res.ok else FAILED_COST)
            expected += self._behaviour_cost(cand)
            results.append(CandidateResult(candidate=cand, expected_cost=expected, results=tuple(pairs), ok=any(r.ok for _, r in pairs)))
        chosen = self._select(results, current)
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

    def _select(self, results: list[CandidateResult], current: LateralPlan | None) -> CandidateResult | None:
        feasible = [r for r in results if r.ok]
        if not feasible:
            return None
        best = min(feasible, key=lambda r: r.expected_cost)
        committed = next((r for r in feasible if r.candidate.name in ("keep", "continue")), None)
        if committed is not None and best is not committed and best.expected_cost > committed.expected_cost - self.config.hysteresis:
            return committed
        return best

    # the state variables (s, v, a) have the same indices in both templates; only slacks differ
    def _first_jerk(self, res: SolveResult, ego: EgoState) -> float:
        tpl = self.templates[False]
        return (float(res.x[tpl.a(1)]) - ego.a_mps2) / tpl.dt_s

    def _profile(self, res: SolveResult) -> tuple[np.ndarray, np.ndarray]:
        tpl = self.templates[False]
        N = tpl.n_knots
        return res.x[tpl.s(0) : tpl.s(N) + 1].copy(), res.x[tpl.v(0) : tpl.v(N) + 1].copy()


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
