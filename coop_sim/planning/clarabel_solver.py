"""The Clarabel adapter: the only module of coop-sim that imports clarabel.

Implements :class:`~coop_sim.planning.solver.Solver`; returns the status with the solution (an
infeasible or failed solve comes back with a plausible looking ``x``, so callers check ``ok``).
"""

from __future__ import annotations

import dataclasses
import time

import clarabel
import numpy as np

from coop_sim.planning.qp import QPInstance, TreeInstance
from coop_sim.planning.solver import SolveResult

_OK = {"Solved", "AlmostSolved"}


def settings(refinement: bool = False) -> clarabel.DefaultSettings:
    """The planner's Clarabel settings (``refinement=True``: Clarabel's default, for comparison)."""
    s = clarabel.DefaultSettings()
    s.verbose = False
    # Iterative refinement of each KKT solve off: on these small, well-scaled problems it costs a
    # third of the solve time (0.71 -> 0.47 ms per QP on the 803 QPs of a bg_traffic run). The
    # termination tests are on the true residuals: every one of those QPs still ends Solved, their
    # planned states differ by at most about 1e-3 (m, m/s, m/s^2; up to 3e-2 on random
    # slack-heavy QPs, objectives within 1e-8 relative), the executed acceleration of s1, s2, s3 and
    # bg_traffic runs by at most 5e-5 m/s^2, with identical events. benchmarks/bench_solver.py.
    s.iterative_refinement_enable = refinement
    return s


_SETTINGS = settings()
_REFINED = settings(refinement=True)


def solve(qp: QPInstance | TreeInstance, options: clarabel.DefaultSettings | None = None) -> SolveResult:
    """Solve with ``options``; None: the planner's settings, and a solve that does not succeed is
    done again with refinement on (Clarabel's default), so leaving it off never costs a plan."""
    if options is not None:
        return _solve(qp, options)
    res = _solve(qp, _SETTINGS)
    if res.ok:
        return res
    again = _solve(qp, _REFINED)
    return dataclasses.replace(again, solve_time_ms=res.solve_time_ms + again.solve_time_ms)


def _solve(qp: QPInstance | TreeInstance, options: clarabel.DefaultSettings) -> SolveResult:
    t0 = time.perf_counter()
    cones = [clarabel.ZeroConeT(qp.n_eq), clarabel.NonnegativeConeT(qp.n_ineq)]
    solver = clarabel.DefaultSolver(qp.P, qp.q, qp.A, qp.b, cones, options)
    sol = solver.solve()
    status = str(sol.status).split(".")[-1]
    ok = status in _OK
    x = np.asarray(sol.x)
    cost = float(sol.obj_val) + qp.constant if ok else float("inf")
    return SolveResult(status, ok, x, cost, int(sol.iterations), (time.perf_counter() - t0) * 1e3)


class ClarabelSolver:
    """:func:`solve` as a :class:`~coop_sim.planning.solver.Solver`."""

    def solve(self, qp: QPInstance | TreeInstance) -> SolveResult:
        return solve(qp)
