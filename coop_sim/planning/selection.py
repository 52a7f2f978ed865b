"""Behaviour selection: the candidate with the least expected cost, with commitment (hysteresis).

A candidate's expected cost is the composition-probability-weighted sum of its QP costs (a failed
solve costs ``FAILED_COST``) plus its behaviour costs. The committed behaviour (keep lane, or
continue the lane change in progress) stays unless another is cheaper by ``hysteresis``.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from coop_sim.planning.lateral import Candidate
from coop_sim.planning.solver import SolveResult
from coop_sim.prediction.predictor import Composition

#: Cost of a candidate whose QP failed or was infeasible (any feasible plan is cheaper).
FAILED_COST = 1.0e7


@dataclass(frozen=True, slots=True, kw_only=True)
class CandidateResult:
    candidate: Candidate
    expected_cost: float
    results: tuple[tuple[Composition, SolveResult], ...]
    ok: bool
    """Solved and safe: no branch violates its safety bound beyond the tolerance."""
    solved: bool = True
    """The solver found a solution (it may still be unsafe)."""
    safety_slack_m: float = 0.0
    """The largest safety-bound violation of the solution (m; inf when not solved)."""
    safety_bounds_m: tuple[np.ndarray, ...] = field(default=(), repr=False)
    """Per branch, the safety row's bound on the ego's centre at knots 1..N (the least-risk plan
    is judged against them when no candidate is safe)."""
    lateral_slack_m: float = 0.0
    """The joint planner's: how far the lateral profile leaves the lateral bounds of the
    longitudinal plan (m; the two halves agree when it is within the tolerance)."""
    lateral_cost: float = 0.0
    """The joint planner's: what the scene adds to the lateral manoeuvre's cost (its cost less the
    free manoeuvre's; in the expected cost)."""


def select_behaviour(results: list[CandidateResult], hysteresis: float) -> CandidateResult | None:
    """The selected candidate; None when every candidate failed (the fallback takes over)."""
    feasible = [r for r in results if r.ok]
    if not feasible:
        return None
    best = min(feasible, key=lambda r: r.expected_cost)
    committed = next((r for r in feasible if r.candidate.name in ("keep", "continue")), None)
    if committed is not None and best is not committed and best.expected_cost > committed.expected_cost - hysteresis:
        return committed
    return best
