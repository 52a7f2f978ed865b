"""The planner's Clarabel set-up against Clarabel's default, on the QPs of one dense run, measured in this one run.

The QPs the planner solves in a ``bg_traffic`` automated run are recorded (a recording solver in the
controller), then solved again three ways, alternating, best of N each:

- Clarabel's default: a fresh solver per QP, iterative refinement on (the planner before);
- a fresh solver per QP, refinement off;
- the planner's: :class:`~coop_sim.planning.clarabel_solver.ClarabelSolver`, refinement off and
  its solvers kept and updated from one QP to the next of the same shape and finite bounds.

Prints the time per QP of each, the ratios to the default, the largest difference of a planned
position, speed or acceleration (of the plain QP, or the
most probable branch of a contingency plan) and of the objective, and the statuses.

    python benchmarks/bench_solver.py [--scenario bg_traffic] [--repeats 3]
"""

from __future__ import annotations

import argparse
import collections
import time
from collections.abc import Callable

import numpy as np

from coop_sim.control.automated import AutomatedController
from coop_sim.cosim.runs import run_mode
from coop_sim.planning import clarabel_solver
from coop_sim.planning.qp import QPInstance, TreeInstance
from coop_sim.planning.solver import SolveResult
from coop_sim.scenario import loader

QP = QPInstance | TreeInstance


class Recording:
    """The planner's solver, keeping every QP it is given."""

    def __init__(self) -> None:
        self.qps: list[QP] = []
        self.solver = clarabel_solver.ClarabelSolver()

    def solve(self, qp: QP) -> SolveResult:
        self.qps.append(qp)
        return self.solver.solve(qp)


def timed(qps: list[QP], solve: Callable[[QP], SolveResult]) -> tuple[float, list[SolveResult]]:
    t0 = time.perf_counter()
    out = [solve(qp) for qp in qps]
    return time.perf_counter() - t0, out


def states(qp: QP) -> np.ndarray:
    """The s, v, a the planner uses: of the only branch, or of a contingency plan's most probable
    one (whose first interval is the shared, executed one); a branch of tiny weight is nearly free
    after its first interval and its tail is no figure of merit."""
    if isinstance(qp, TreeInstance):
        base, k = qp.template.base, int(np.argmax(qp.weights))
        return k * base.n_vars + np.arange(0, 3 * (base.n_knots + 1))
    return np.arange(0, 3 * (qp.template.n_knots + 1))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--scenario", default="bg_traffic")
    ap.add_argument("--repeats", type=int, default=3)
    args = ap.parse_args()
    rec = Recording()
    run_mode(loader.load(args.scenario), "automated", controller=AutomatedController(solver=rec))
    qps = rec.qps
    default, unrefined = clarabel_solver.settings(refinement=True), clarabel_solver.settings()
    # each a maker of the solve function, called once per round (the planner's solver is new in
    # every round, as in every run)
    ways: dict[str, Callable[[], Callable[[QP], SolveResult]]] = {
        "Clarabel's default (fresh, refinement on)": lambda: lambda qp: clarabel_solver.solve(qp, default),
        "fresh, refinement off": lambda: lambda qp: clarabel_solver.solve(qp, unrefined),
        "the planner's (kept and updated, refinement off)": lambda: clarabel_solver.ClarabelSolver().solve,
    }
    times: dict[str, list[float]] = {k: [] for k in ways}
    results: dict[str, list[SolveResult]] = {}
    for _ in range(args.repeats):  # alternating, best of each: a shared machine's noise only adds time
        for name, make in ways.items():
            t, results[name] = timed(qps, make())
            times[name].append(t)
    names = list(ways)
    ref = results[names[0]]
    print(f"{len(qps)} QPs of {args.scenario} automated (best of {args.repeats}):")
    for name in names:
        worst_x = worst_obj = 0.0
        for qp, a, b in zip(qps, results[name], ref, strict=True):
            if a.ok and b.ok:
                idx = states(qp)
                worst_x = max(worst_x, float(np.max(np.abs(a.x[idx] - b.x[idx]))))
                worst_obj = max(worst_obj, abs(a.cost - b.cost) / max(1.0, abs(b.cost)))
        ms = 1e3 * min(times[name]) / len(qps)
        ratio = min(times[name]) / min(times[names[0]])
        statuses = dict(collections.Counter(r.status for r in results[name]))
        print(
            f"  {name}: {ms:.3f} ms per QP, x{ratio:.2f} the default's time; against the default: planned s, v, a within {worst_x:.1e}, objective within {worst_obj:.1e} (relative); {statuses}"
        )


if __name__ == "__main__":
    main()
