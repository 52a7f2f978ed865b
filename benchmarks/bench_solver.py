"""Clarabel with and without iterative refinement on the QPs of one dense run, measured in this one run.

The QPs the planner solves in a ``bg_traffic`` automated run are recorded (a recording solver in the
controller), then solved again with the planner's settings (refinement off) and with Clarabel's
default (refinement on), alternating, best of N each. Prints the time per QP of each, their ratio,
the largest difference of the planned positions, speeds and accelerations, and the statuses.

    python benchmarks/bench_solver.py [--scenario bg_traffic] [--repeats 3]
"""

from __future__ import annotations

import argparse
import collections
import time

import numpy as np

from coop_sim.control.automated import AutomatedController
from coop_sim.cosim.runs import run_mode
from coop_sim.planning import clarabel_solver
from coop_sim.planning.qp import QPInstance, TreeInstance
from coop_sim.planning.solver import SolveResult
from coop_sim.scenario import loader


class Recording:
    """The planner's solver, keeping every QP it is given."""

    def __init__(self) -> None:
        self.qps: list[QPInstance | TreeInstance] = []

    def solve(self, qp: QPInstance | TreeInstance) -> SolveResult:
        self.qps.append(qp)
        return clarabel_solver.solve(qp)


def solve_all(qps: list[QPInstance | TreeInstance], options: object) -> tuple[float, list[SolveResult]]:
    t0 = time.perf_counter()
    out = [clarabel_solver.solve(qp, options) for qp in qps]  # type: ignore[arg-type]
    return time.perf_counter() - t0, out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--scenario", default="bg_traffic")
    ap.add_argument("--repeats", type=int, default=3)
    args = ap.parse_args()
    rec = Recording()
    run_mode(loader.load(args.scenario), "automated", controller=AutomatedController(solver=rec))
    ours, default = clarabel_solver.settings(), clarabel_solver.settings(refinement=True)
    t_ours, t_default = [], []
    for _ in range(args.repeats):  # alternating, best of each: a shared machine's noise only adds time
        t, res_ours = solve_all(rec.qps, ours)
        t_ours.append(t)
        t, res_default = solve_all(rec.qps, default)
        t_default.append(t)
    n = len(rec.qps)
    worst = 0.0
    for qp, a, b in zip(rec.qps, res_ours, res_default, strict=True):
        if a.ok and b.ok:
            base = qp.template.base if isinstance(qp, TreeInstance) else qp.template
            states = np.arange(0, 3 * (base.n_knots + 1))  # s, v, a of the first (or only) branch
            worst = max(worst, float(np.max(np.abs(a.x[states] - b.x[states]))))
    statuses = collections.Counter((a.status, b.status) for a, b in zip(res_ours, res_default, strict=True))
    print(f"{n} QPs of {args.scenario} automated (best of {args.repeats}):")
    print(f"  refinement off (the planner's): {1e3 * min(t_ours) / n:.3f} ms per QP")
    print(f"  refinement on (Clarabel's default): {1e3 * min(t_default) / n:.3f} ms per QP")
    print(f"  -> off / on time x{min(t_ours) / min(t_default):.2f}; largest difference of a planned s, v or a: {worst:.1e}")
    print(f"  statuses (off, on): {dict(statuses)}")


if __name__ == "__main__":
    main()
