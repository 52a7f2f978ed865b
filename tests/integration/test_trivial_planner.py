"""Adding a planner takes one module and one registration line: this file is the module (a planner
that holds its speed and does what the ego is doing), the ``register`` line below is the line, and
a real run chooses it by name and records it."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from coop_sim.apps.runner import Outputs, RunSpec, execute
from coop_sim.perception.tracker import Track
from coop_sim.planning.inputs import EgoState, PlannerConfig
from coop_sim.planning.lateral import LateralPlan, candidates
from coop_sim.planning.planner import TickPlan
from coop_sim.planning.qp import QPLimits
from coop_sim.planning.registry import register
from coop_sim.planning.selection import CandidateResult
from coop_sim.planning.solver import Solver
from coop_sim.prediction.predictor import Prediction
from coop_sim.results import parquet_io
from coop_sim.world.road import Corridor


class CruisePlanner:
    """Holds the ego's speed (zero jerk) and keeps doing what it does; ignores every other vehicle."""

    def __init__(self, corridor: Corridor, config: PlannerConfig, desired_speed_mps: float, solver: Solver) -> None:
        self.corridor, self.config = corridor, config

    @property
    def limits(self) -> QPLimits:
        return QPLimits()

    def plan(
        self, ego: EgoState, current: LateralPlan | None, prediction: Prediction, tracks: list[Track], alternatives: bool = True
    ) -> TickPlan:
        chosen = CandidateResult(candidate=candidates(ego, current, self.corridor, self.config)[0], expected_cost=0.0, results=(), ok=True)
        times = np.arange(1, self.config.horizon_knots + 1) * self.config.knot_dt_s
        return TickPlan(
            chosen=chosen, all=(chosen,), qps_solved=0, solve_time_ms=0.0, jerk_first_mps3=0.0,
            times_s=times, s_plan_m=ego.s_m + ego.v_mps * times, v_plan_mps=np.full(times.shape, ego.v_mps),
        )  # fmt: skip


register("cruise", "holds its speed, keeps its lane (a test's planner)", CruisePlanner, PlannerConfig)


def test_a_run_chooses_the_added_planner_by_name_and_records_it(tmp_path: Path) -> None:
    overrides = ('planner.name="cruise"', "duration_s=3", "planner.horizon_knots=6")
    execute(RunSpec("s1_truck_overtake", "automated", 0, overrides, Outputs(directory=tmp_path)))
    summary = parquet_io.read_columns(tmp_path / "summary.parquet", ["planner", "planner_params", "planner_fallbacks", "collisions"])
    assert summary["planner"] == ["cruise"] and '"horizon_knots":6' in summary["planner_params"][0]
    assert summary["planner_fallbacks"] == [0] and summary["collisions"] == [0]
    ego = parquet_io.read_columns(tmp_path / "ego.parquet", ["speed_mps", "plan_status", "qps_solved"])
    # the cruise planner drove: the speed held at the start's 27 m/s (the desired speed is 30 m/s), no QP solved
    assert np.ptp(ego["speed_mps"][1:]) < 0.01 and abs(ego["speed_mps"][-1] - 27.0) < 0.01
    assert set(ego["plan_status"]) <= {"ok", "following", None} and max(q or 0 for q in ego["qps_solved"]) == 0
