"""The Clarabel adapter: the only module of coop-sim that imports clarabel.

Returns the status with the solution: an infeasible or failed solve comes back with a plausible
looking ``x`` (zeros), so callers must check ``ok``.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import clarabel
import numpy as np

from coop_sim.qp import QPInstance

_OK = {"Solved", "AlmostSolved"}


@dataclass(frozen=True, slots=True)
class SolveResult:
    status: str
    ok: bool
    x: np.ndarray
    cost: float
    """Objective plus the instance's constant (inf when not ok)."""
    iterations: int
    solve_time_ms: float


def _settings() -> clarabel.DefaultSettings:
    s = clarabel.DefaultSettings()
    s.verbose = False
    return s


_SETTINGS = _settings()


def solve(qp: QPInstance) -> SolveResult:
    t = qp.template
    t0 = time.perf_counter()
    cones = [clarabel.ZeroConeT(t.n_eq), clarabel.NonnegativeConeT(t.n_ineq)]
    solver = clarabel.DefaultSolver(t.P, qp.q, t.A, qp.b, cones, _SETTINGS)
    sol = solver.solve()
    status = str(sol.status).split(".")[-1]
    ok = status in _OK
    x = np.asarray(sol.x)
    cost = float(sol.obj_val) + qp.constant if ok else float("inf")
    return SolveResult(status, ok, x, cost, int(sol.iterations), (time.perf_counter() - t0) * 1e3)
