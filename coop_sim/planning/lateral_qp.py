"""The lateral trajectory QP of the joint planner (piecewise-jerk, sparse form), built apart from solving it.

The lateral twin of :mod:`coop_sim.planning.qp`, over the same knots ``i = 0..N`` at ``dt_s``:
lateral position ``d_i``, lateral speed ``r_i`` and lateral acceleration ``c_i`` (the lateral jerk
constant between knots: the piecewise-jerk parametrisation of Apollo's path and speed QPs, Zhang et
al. 2018 and Fan et al. 2018, *Baidu Apollo EM Motion Planner*, arXiv:1807.08048, here in time
rather than in arc length, so the two halves share one set of knots); per knot ``i = 1..N`` two
non-negative slacks for the vehicles' lateral bounds. The parametrisation is argued in
``docs/PLANNERS.md``: the same kinematic chain as the longitudinal plan, a lateral motion exact
between knots, a lane change of 4-5 s spanning 8-10 knots, and a problem of 83 variables.

Constraints (Clarabel form ``A x + s = b``, zero cone first, then the non-negative cone):

* initial state ``d_0, r_0, c_0``; piecewise-jerk dynamics between knots;
* road: ``lo_i <= d_i <= hi_i`` (the lanes the move spans; pinned where the ego waits out the
  indicator's lead);
* heading: ``rate_lo_i <= r_i <= rate_hi_i`` (the lateral speed at most ``heading_tan`` times the
  planned speed: a stopped car cannot move sideways; and one way only: a lane change never moves
  back towards where it came from, going back is an abort);
* ``|c_i| <= accel_max``, ``|c_i - c_{i-1}| <= jerk_max dt``;
* vehicles (soft): ``d_i - slack_hi_i <= veh_hi_i``, ``d_i + slack_lo_i >= veh_lo_i``: the side of
  every vehicle the ego's body would be too close to longitudinally at that knot
  (:meth:`coop_sim.planning.occupancy.Occupancy.lateral_bounds`).

Cost (Werling et al. 2010, *Optimal trajectory generation for dynamic street scenarios in a Frenét
frame*: the lateral offset to the target against the lateral jerk, over a fixed horizon):
``w_d (d_i - d_target)^2 + w_c c_i^2 + w_j ((c_i - c_{i-1})/dt)^2`` plus exact slack penalties.
``P`` and ``A`` depend only on the horizon, weights and limits (:class:`LateralTemplate`, built once);
each solve fills ``q`` and ``b``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from functools import cached_property

import numpy as np
from scipy import sparse


@dataclass(frozen=True, slots=True, kw_only=True)
class LateralWeights:
    target: float = 1.0
    """Per knot, per m^2 of lateral offset from the target lane's centre (utility: being where the
    behaviour goes). With ``accel`` and ``jerk`` it sets how fast a free lane change moves across:
    re-planned every 0.1 s, these weights take 4.7 s from start (5 cm off) to end (within 15 cm)
    for one 3.5 m lane, peaking at 0.55 m/s^2 and 1.2 m/s^3; Toledo & Zohar (2007, *Modeling
    duration of lane changes*, TRR 1999) measured a mean of 4.6 s on US highways
    (``tests/unit/test_lateral_qp.py`` checks the duration)."""
    accel: float = 0.5
    """Per knot, per (m/s^2)^2 of lateral acceleration (comfort)."""
    jerk: float = 4.0
    """Per knot, per (m/s^3)^2 of lateral jerk (comfort)."""
    violation_quadratic: float = 1.0e4
    violation_linear: float = 1.0e3
    """A vehicle's lateral bound, as heavy as the longitudinal safety bound (exact penalty)."""


@dataclass(frozen=True, slots=True, kw_only=True)
class LateralLimits:
    accel_mps2: float = 2.0
    """Lateral acceleration: the comfort limit of ordinary driving at highway speeds (Bosetti, Da
    Lio & Saroldi 2014, *On the human control of vehicles: an experimental study of acceleration*,
    Eur. Transp. Res. Rev.: drivers keep below about 2 m/s^2 above 25 m/s); a free lane change
    peaks near 0.6."""
    jerk_mps3: float = 3.0
    """Lateral jerk (per knot interval)."""
    heading_tan: float = 0.25
    """The largest lateral speed per unit of longitudinal speed (tan of 14 degrees)."""
    min_cap_mps: float = 0.75
    """The lateral speed allowed however slow the ego: ``heading_tan`` at a walking pace of 3 m/s,
    the pace a driver creeps forward at while steering out from behind a stopped car (a plan from a
    standstill stays feasible and gets out of the lane)."""
    target_margin_m: float = 0.05
    """How far past its target lane's centre a lane change may go (m): so that a plan from where the
    executed motion put the ego (which moves between the knots, not on them) stays feasible as it
    settles on the centre, one way only."""


@dataclass(frozen=True)
class LateralTemplate:
    """The fixed part of the lateral QP for ``n_knots`` intervals of ``dt_s`` (built once, reused)."""

    n_knots: int
    dt_s: float
    weights: LateralWeights = field(default_factory=LateralWeights)
    limits: LateralLimits = field(default_factory=LateralLimits)

    def d(self, i: int) -> int:
        return i

    def r(self, i: int) -> int:
        return self.n_knots + 1 + i

    def c(self, i: int) -> int:
        return 2 * (self.n_knots + 1) + i

    def slack(self, kind: int, i: int) -> int:
        """kind 0: the upper (left) vehicle bound, 1: the lower (right); knot i = 1..N."""
        return 3 * (self.n_knots + 1) + kind * self.n_knots + (i - 1)

    @property
    def n_vars(self) -> int:
        return 3 * (self.n_knots + 1) + 2 * self.n_knots

    @property
    def n_eq(self) -> int:
        return 3 + 2 * self.n_knots

    @property
    def n_ineq(self) -> int:
        return 12 * self.n_knots

    @cached_property
    def P(self) -> sparse.csc_matrix:
        """Upper-triangular CSC Hessian (1/2 x'Px)."""
        N, w, dt = self.n_knots, self.weights, self.dt_s
        diag = np.zeros(self.n_vars)
        for i in range(1, N + 1):
            diag[self.d(i)] += 2 * w.target
            diag[self.c(i)] += 2 * w.accel
            diag[self.slack(0, i)] += 2 * w.violation_quadratic
            diag[self.slack(1, i)] += 2 * w.violation_quadratic
        cj = 2 * w.jerk / dt**2
        rows, cols = list(range(self.n_vars)), list(range(self.n_vars))
        vals: list[float] = [float(x) for x in diag]
        for i in range(N):
            rows += [self.c(i), self.c(i + 1), self.c(i)]
            cols += [self.c(i), self.c(i + 1), self.c(i + 1)]
            vals += [cj, cj, -cj]
        return sparse.csc_matrix((vals, (rows, cols)), shape=(self.n_vars, self.n_vars))

    @cached_property
    def A(self) -> sparse.csc_matrix:
        N, dt = self.n_knots, self.dt_s
        rows, cols, vals = [], [], []
        r = 0

        def row(entries: list[tuple[int, float]]) -> None:
            nonlocal r
            for c, val in entries:
                rows.append(r)
                cols.append(c)
                vals.append(val)
            r += 1

        row([(self.d(0), 1.0)])
        row([(self.r(0), 1.0)])
        row([(self.c(0), 1.0)])
        for i in range(N):
            row([(self.d(i + 1), 1.0), (self.d(i), -1.0), (self.r(i), -dt), (self.c(i), -dt * dt / 3), (self.c(i + 1), -dt * dt / 6)])
            row([(self.r(i + 1), 1.0), (self.r(i), -1.0), (self.c(i), -dt / 2), (self.c(i + 1), -dt / 2)])
        for i in range(1, N + 1):
            row([(self.d(i), 1.0)])
            row([(self.d(i), -1.0)])
            row([(self.r(i), 1.0)])
            row([(self.r(i), -1.0)])
            row([(self.c(i), 1.0)])
            row([(self.c(i), -1.0)])
            row([(self.c(i), 1.0), (self.c(i - 1), -1.0)])
            row([(self.c(i), -1.0), (self.c(i - 1), 1.0)])
            row([(self.d(i), 1.0), (self.slack(0, i), -1.0)])
            row([(self.d(i), -1.0), (self.slack(1, i), -1.0)])
        for kind in (0, 1):
            for i in range(1, N + 1):
                row([(self.slack(kind, i), -1.0)])
        assert r == self.n_eq + self.n_ineq
        return sparse.csc_matrix((vals, (rows, cols)), shape=(r, self.n_vars))

    def times(self) -> np.ndarray:
        return self.dt_s * np.arange(self.n_knots + 1)


@dataclass(frozen=True, slots=True, kw_only=True)
class LateralInstance:
    """One lateral problem: the template plus this solve's ``q`` and ``b``."""

    template: LateralTemplate
    q: np.ndarray
    b: np.ndarray
    constant: float

    @property
    def P(self) -> sparse.csc_matrix:
        return self.template.P

    @property
    def A(self) -> sparse.csc_matrix:
        return self.template.A

    @property
    def n_eq(self) -> int:
        return self.template.n_eq

    @property
    def n_ineq(self) -> int:
        return self.template.n_ineq

    def key(self) -> bytes:
        return self.q.tobytes() + self.b.tobytes()


def build_lateral(
    template: LateralTemplate,
    *,
    d0_m: float,
    rate0_mps: float,
    accel0_mps2: float,
    target_d_m: float,
    road_lo_m: np.ndarray,
    road_hi_m: np.ndarray,
    rate_lo_mps: np.ndarray,
    rate_hi_mps: np.ndarray,
    vehicle_lo_m: np.ndarray | None = None,
    vehicle_hi_m: np.ndarray | None = None,
) -> LateralInstance:
    """The lateral QP for an initial state, a target and per-knot bounds (length N, knots 1..N;
    ``vehicle_*`` None: no vehicle bounds, the free manoeuvre). The initial acceleration and speed
    are clipped into what the limits allow, so a plan after an evasive move stays feasible."""
    N, lim, w = template.n_knots, template.limits, template.weights
    for name, value in (("d0_m", d0_m), ("rate0_mps", rate0_mps), ("accel0_mps2", accel0_mps2), ("target_d_m", target_d_m)):
        if not math.isfinite(value):
            raise ValueError(f"lateral QP {name} = {value}: not finite")
    lo_v = np.full(N, -np.inf) if vehicle_lo_m is None else vehicle_lo_m
    hi_v = np.full(N, np.inf) if vehicle_hi_m is None else vehicle_hi_m
    for arr in (road_lo_m, road_hi_m, rate_lo_mps, rate_hi_mps, lo_v, hi_v):
        if arr.shape != (N,) or np.isnan(arr).any():
            raise ValueError(f"lateral bounds must have shape ({N},) without NaN")
    b = np.zeros(template.n_eq + template.n_ineq)
    c0 = min(max(accel0_mps2, -lim.accel_mps2), lim.accel_mps2)
    b[0:3] = (d0_m, rate0_mps, c0)
    k = template.n_eq
    jd = lim.jerk_mps3 * template.dt_s
    for i in range(N):
        b[k : k + 10] = (
            road_hi_m[i],
            -road_lo_m[i],
            rate_hi_mps[i],
            -rate_lo_mps[i],
            lim.accel_mps2,
            lim.accel_mps2,
            jd,
            jd,
            hi_v[i],
            -lo_v[i],
        )
        k += 10
    q = np.zeros(template.n_vars)
    for i in range(1, N + 1):
        q[template.d(i)] = -2 * w.target * target_d_m
        q[template.slack(0, i)] = q[template.slack(1, i)] = w.violation_linear
    return LateralInstance(template=template, q=q, b=b, constant=w.target * target_d_m**2 * N)


def violation(d_m: np.ndarray, lo_m: np.ndarray, hi_m: np.ndarray) -> float:
    """The largest amount (m, >= 0) by which lateral positions leave their bounds."""
    return float(np.maximum(np.maximum(d_m - hi_m, lo_m - d_m), 0.0).max(initial=0.0))
