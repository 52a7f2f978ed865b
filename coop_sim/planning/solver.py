"""The solver seam: a QP instance in, a status and a solution out.

:class:`~coop_sim.planning.clarabel_solver.ClarabelSolver` is the real one; tests may pass any
object with this ``solve``. An infeasible or failed solve comes back with a plausible looking ``x``
(zeros), so callers must check ``ok``.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol

import numpy as np

from coop_sim.planning.qp import QPInstance, TreeInstance


@dataclass(frozen=True, slots=True)
class SolveResult:
    status: str
    ok: bool
    x: np.ndarray
    cost: float
    """Objective plus the instance's constant (inf when not ok)."""
    iterations: int
    solve_time_ms: float


class Solver(Protocol):
    def solve(self, qp: QPInstance | TreeInstance) -> SolveResult: ...
