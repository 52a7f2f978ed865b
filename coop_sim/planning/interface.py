"""The planner contract: what every trajectory planner takes and returns.

A planner is one part of a run, chosen by name (:mod:`coop_sim.planning.registry`): the controller
builds it once per run and asks it for a plan on every controller tick. It is given the road
(``corridor``), its parameters (``config``: its registered parameter dataclass), the ego's desired
speed (m/s) and the QP solver it must use (:class:`coop_sim.planning.solver.Solver`); per tick
the ego's state, the lateral plan the ego is following (None: keeping its lane), the prediction
(each changer's probability per ego behaviour, its crossing window, the compositions with their
probabilities) and the tracked vehicles. It returns a :class:`~coop_sim.planning.planner.TickPlan`:
the chosen candidate (behaviour and lateral plan), every candidate's cost and status, the plan's
knots in s over the horizon, the status (``ok``, ``least_risk``, ``emergency``, ``failed``) and the
solve time. A planner never reads who predicted a change (the prediction carries no source).

The controller also reads a few of ``config``'s fields itself (``brake_light_mps2``,
``alternatives_period_s``, ``least_risk``): a planner's parameter dataclass is
:class:`~coop_sim.planning.inputs.PlannerConfig` or has those fields.
"""

from __future__ import annotations

from typing import Any, Protocol

from coop_sim.perception.tracker import Track
from coop_sim.planning.inputs import EgoState
from coop_sim.planning.lateral import LateralPlan
from coop_sim.planning.planner import TickPlan
from coop_sim.planning.qp import QPLimits
from coop_sim.planning.solver import Solver
from coop_sim.prediction.predictor import Prediction
from coop_sim.world.road import Corridor


class TrajectoryPlanner(Protocol):
    """A planner: built once per run, asked for a plan every controller tick."""

    def __init__(self, corridor: Corridor, config: Any, desired_speed_mps: float, solver: Solver) -> None: ...

    @property
    def limits(self) -> QPLimits:
        """The ego's comfort limits the plans keep (speed m/s, acceleration m/s^2, jerk m/s^3)."""
        ...

    def plan(
        self, ego: EgoState, current: LateralPlan | None, prediction: Prediction, tracks: list[Track], alternatives: bool = True
    ) -> TickPlan:
        """This tick's plan; ``alternatives=False``: replan only what the ego is doing (keep or continue)."""
        ...
