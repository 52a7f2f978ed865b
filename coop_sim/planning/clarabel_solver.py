"""The Clarabel adapter: the only module of coop-sim that imports clarabel.

Implements :class:`~coop_sim.planning.solver.Solver`; returns the status with the solution (an
infeasible or failed solve comes back with a plausible looking ``x``, so callers check ``ok``).
"""

from __future__ import annotations

import time

import clarabel
import numpy as np

from coop_sim.planning.qp import QPInstance, TreeInstance
from coop_sim.planning.solver import SolveResult

_OK = {"Solved", "AlmostSolved"}


def _settings() -> clarabel.DefaultSettings:
    s = clarabel.DefaultSettings()
    s.verbose = False
    return s


_SETTINGS = _settings()


def solve(qp: QPInstance | TreeInstance) -> SolveResult:
    t0 = time.perf_counter()
    cones = [clarabel.ZeroConeT(qp.n_eq), clarabel.NonnegativeConeT(qp.n_ineq)]
    solver = clarabel.DefaultSolver(qp.P, qp.q, qp.A, qp.b, cones, _SETTINGS)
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
