"""The ``automated`` controller: prediction -> planning -> behaviour selection -> execution.

Takes the ego from SUMO. On every controller tick it plans (:mod:`coop_sim.planning.planner`) from its own
kinematic state (speed and acceleration are the controller's, the position is where SUMO put the
ego); between ticks and within the step it follows the selected plan with the plan's first-interval
jerk. The indicator is on from the decision to change lanes (3 s before the lateral move) to the end
of the move; the brake light while decelerating.
"""

from __future__ import annotations

import dataclasses
import math
import time
from typing import Any

from coop_sim.contracts import events
from coop_sim.contracts.direction import label
from coop_sim.contracts.events import EventKind
from coop_sim.planning.clarabel_solver import ClarabelSolver
from coop_sim.planning.fallback import fallback_accel, integrate
from coop_sim.planning.inputs import EgoState, PlannerConfig
from coop_sim.planning.interface import TrajectoryPlanner
from coop_sim.planning.lateral import Candidate, LateralPlan
from coop_sim.planning.planner import TickPlan
from coop_sim.planning.registry import DEFAULT_PLANNER, PlannerChoice, choose
from coop_sim.planning.solver import Solver
from coop_sim.prediction.foresight import ForesightOutput
from coop_sim.scenario.model import Scenario
from coop_sim.world.road import Corridor
from coop_sim.world.types import EGO_ID, ControlRecord, EgoCommand, Event, Signals, WorldSnapshot


class AutomatedController:
    name = "automated"
    takes_ego = True
    reports_lane_changes = True
    """It emits the ego's lane_change_start/end itself (when the planned lateral move starts/ends)."""

    def __init__(self, config: PlannerConfig | None = None, solver: Solver | None = None, planner: PlannerChoice | None = None) -> None:
        """``planner``: the planner (a registered name and its parameters) instead of the scenario's
        (``config``: the default planner with these parameters); ``solver``: the QP solver (None: a
        fresh Clarabel solver per run)."""
        if planner is None and config is not None:
            planner = PlannerChoice(name=DEFAULT_PLANNER, config=config)
        self._given_planner = planner
        self.planner_choice: PlannerChoice | None = planner
        """The planner this controller drives with (the scenario's once set up, unless one was given)."""
        self.config = planner.config if planner is not None else PlannerConfig()
        self._own_solver = solver is None
        self.solver = solver or ClarabelSolver()
        self._events: list[Event] = []
        self._record = ControlRecord()

    def setup(self, scenario: Scenario, corridor: Corridor) -> None:
        self.corridor = corridor
        self.dt_s = scenario.step_length_s
        if self._own_solver:  # a new one per run: what the last run's solvers were set up with cannot matter
            self.solver = ClarabelSolver()
        spec = scenario.planner
        choice = self._given_planner or choose(spec.name or DEFAULT_PLANNER, dict(spec.values))
        self.planner_choice, self.config = choice, choice.config
        self.planner: TrajectoryPlanner = choice.build(corridor, scenario.ego.desired_speed_mps, self.solver)
        self.desired_speed_mps = scenario.ego.desired_speed_mps
        self.v_mps = scenario.ego.speed_mps
        self.a_mps2 = 0.0
        self.jerk_mps3 = 0.0
        self.lane = scenario.ego.lane
        self.lateral: LateralPlan | None = None
        self.fallback = False
        self.hazard = False
        """Hazard lights (both indicators): on in the minimum-risk manoeuvre."""
        self._fallback_reason = ""
        self._emergency = False
        self._alternatives_due_t_s = -math.inf
        self._changers: frozenset[tuple[str, int]] = frozenset()
        self._moving = False

    def drain_events(self) -> list[Event]:
        out, self._events = self._events, []
        return out

    def record(self) -> ControlRecord:
        return self._record

    def _lane_now(self, t_s: float) -> int:
        if self.lateral is None:
            return self.lane
        return self.lateral.lane_at(t_s)

    def step(self, snapshot: WorldSnapshot, foresight: ForesightOutput | None) -> EgoCommand:
        ego = snapshot.ego
        assert ego is not None
        t = snapshot.t_s
        if self.lateral is not None and t >= self.lateral.end_t_s:
            self.lane = self.lateral.to_lane
            if self._moving:
                lat = self.lateral
                detail = f"lane {lat.origin_lane} -> {self.lane}"
                self._lane_change(
                    EventKind.LANE_CHANGE_END, t, detail, direction=label(lat.direction), from_lane=lat.origin_lane, to_lane=self.lane
                )
            self.lateral = None
            self._moving = False
        if foresight is not None and math.isclose(foresight.t_s, t):
            self._tick(snapshot, foresight)
        else:
            self._record = dataclasses.replace(self._record, plan_status="following", solve_time_ms=0.0, plan_time_ms=0.0, qps_solved=0)
        if self.lateral is not None and self.lateral.kind == "change" and not self._moving and t >= self.lateral.move_start_t_s - 1e-9:
            # the ego's lane change starts when its planned lateral move does (not when it is first
            # visible), as this step's plan has it
            lat, side = self.lateral, label(self.lateral.direction)
            self._lane_change(
                EventKind.LANE_CHANGE_START,
                t,
                f"{side} from lane {lat.origin_lane}",
                direction=side,
                from_lane=lat.origin_lane,
                to_lane=lat.to_lane,
            )
            self._moving = True
        s, v, a = integrate(ego.s_m, self.v_mps, self.a_mps2, self.jerk_mps3, self.dt_s)
        # the brake light follows the step's mean deceleration (what the speed does over the step)
        mean_accel = (v - self.v_mps) / self.dt_s
        self.v_mps, self.a_mps2 = v, a
        t_next = t + self.dt_s
        if self.lateral is None:
            d, d_rate = self.corridor.lane_centre_d(self.lane), 0.0
        else:
            d, d_rate = self.lateral.d_at(t_next, self.corridor), self.lateral.d_rate_at(t_next, self.corridor)
        x, y = self.corridor.to_world(s, d)
        yaw = math.atan2(d_rate, max(v, 0.1))
        direction = self.lateral.direction if self.lateral is not None and t_next < self.lateral.end_t_s else 0
        signals = Signals(
            indicator_left=direction > 0 or self.hazard,
            indicator_right=direction < 0 or self.hazard,
            brake_light=mean_accel < self.config.brake_light_mps2,
        )
        return EgoCommand(x_m=x, y_m=y, yaw_rad=yaw, speed_mps=v, signals=signals)

    def _tick(self, snapshot: WorldSnapshot, foresight: ForesightOutput) -> None:
        ego = snapshot.ego
        assert ego is not None
        t = snapshot.t_s
        lat = self.lateral
        state = EgoState(
            t_s=t, s_m=ego.s_m, d_m=ego.d_m, v_mps=self.v_mps, a_mps2=self.a_mps2, length_m=ego.length_m, lane=self._lane_now(t),
            d_rate_mps=lat.d_rate_at(t, self.corridor) if lat is not None else 0.0,
            d_accel_mps2=lat.d_accel_at(t, self.corridor) if lat is not None else 0.0,
        )  # fmt: skip
        tracks = list(foresight.tracks.values())
        changers = frozenset(
            item for comps in foresight.prediction.compositions.values() for comp in comps for item in comp.changers().items()
        )
        # the alternatives are replanned on their period, and at once when the predicted changes did
        # (a new one, the driver's or the system's, or one gone)
        alternatives = t >= self._alternatives_due_t_s - 1e-9 or self.fallback or changers != self._changers
        self._changers = changers
        t0 = time.perf_counter()
        tick = self.planner.plan(state, self.lateral, foresight.prediction, tracks, alternatives=alternatives)
        plan_ms = (time.perf_counter() - t0) * 1e3
        if alternatives:
            self._alternatives_due_t_s = t + self.config.alternatives_period_s
        lim = self.planner.limits
        lr = self.config.least_risk
        if tick.status != "ok":
            if tick.status == "least_risk":
                # the same optimisation within the physical limits restores safety: follow it
                cand = tick.chosen.candidate if tick.chosen is not None else None
                self._adopt(cand, t)
                self.jerk_mps3 = max(-tick.jerk_limit_mps3, min(tick.jerk_limit_mps3, tick.jerk_first_mps3))
                how = (
                    f"an evasive lane change {label(cand.lateral.direction)}" if cand is not None and cand.evasive else "least-risk braking"
                )
                reason, emergency = "no safe plan", False
            elif tick.status == "emergency":
                # not even that: full braking at the physical limit, with an evasive move if it leaves less of the conflict
                evade = tick.chosen.candidate if tick.chosen is not None else None
                self._adopt(evade, t)
                self.jerk_mps3 = max(-lr.jerk_mps3, min(lr.jerk_mps3, (-lr.decel_mps2 - self.a_mps2) / self.dt_s))
                how = f"evasive lane change {label(evade.lateral.direction)}, emergency braking" if evade else "emergency braking"
                reason, emergency = "no safe plan", True
            else:
                # no solution at all (solver failures): follow the leader as a careful driver would
                a_target = fallback_accel(state, tracks, self.corridor, self.desired_speed_mps)
                self.jerk_mps3 = max(-lim.j_max_mps3, min(lim.j_max_mps3, (a_target - self.a_mps2) / self.dt_s))
                how, reason, emergency = "", "no feasible plan", False
            if reason == "no safe plan":
                # never ease off while the need stays above the comfort bound
                if tick.need_mps2 > lr.comfort_decel_mps2 and self.fallback:
                    self.jerk_mps3 = min(self.jerk_mps3, 0.0)
                slack = min((r.safety_slack_m for r in tick.all if r.solved), default=math.inf)
                headway = (
                    f", {tick.headway_need_mps2:.2f} with the {lim.t_safe_s:g} s headway" if tick.headway_need_mps2 > tick.need_mps2 else ""
                )
                detail = f"no safe plan: safety bound violated by {slack:.2f} m at best; need {tick.need_mps2:.2f} m/s^2{headway}; {how}"
            else:
                detail = f"all {len(tick.all)} candidates failed"
            self.hazard = emergency
            if not self.fallback or reason != self._fallback_reason or (emergency and not self._emergency):
                self._events.append(events.fallback(t, EGO_ID, detail, reason))
            self._emergency = emergency
            self._fallback_reason = reason
            self.fallback = True
            status, behaviour, cost = "fallback", "keep" if self.lateral is None else self.lateral.behaviour, math.nan
        else:
            self.fallback = False
            self.hazard = False
            self._emergency = False
            self._fallback_reason = ""
            assert tick.chosen is not None
            self._adopt(tick.chosen.candidate, t)
            self.jerk_mps3 = max(-lim.j_max_mps3, min(lim.j_max_mps3, tick.jerk_first_mps3))
            status = "ok"
            behaviour = self.lateral.behaviour if self.lateral is not None else "keep"
            cost = tick.chosen.expected_cost
        self._record = self._control_record(tick, t, behaviour=behaviour, status=status, cost=cost, plan_ms=plan_ms)

    def _adopt(self, cand: Candidate | None, t: float) -> None:
        """Take up a candidate's lateral plan: a new lane change (its indicator), an abort, or what
        the ego is doing already."""
        if cand is None:
            return
        if cand.new_lane_change:
            self._events.append(events.indicator_on(t, EGO_ID, label(cand.lateral.direction), cand.lateral.move_start_t_s))
            self.lateral = cand.lateral
        elif cand.name == "abort":
            back = cand.lateral.origin_lane
            self._lane_change(EventKind.LANE_CHANGE_ABORT, t, f"back to lane {back}", to_lane=back)
            if self._moving:
                self._lane_change(EventKind.LANE_CHANGE_END, t, f"aborted, back on lane {back}", to_lane=back, reason="aborted")
            self._moving = False
            self.lateral = cand.lateral
        elif cand.lateral.profile is not None:
            self.lateral = cand.lateral  # an optimised profile, re-planned from where the ego is

    def _control_record(self, tick: TickPlan, t: float, *, behaviour: str, status: str, cost: float, plan_ms: float) -> ControlRecord:
        """What this tick reports: its behaviour and status, and the plan's knots in road coordinates."""
        times, s_plan = tick.times_s, tick.s_plan_m
        mid = len(times) // 2
        lat = self.lateral
        centre = self.corridor.lane_centre_d(self.lane)
        return ControlRecord(
            behaviour=behaviour,
            plan_status=status,
            solve_time_ms=tick.solve_time_ms,
            plan_time_ms=plan_ms,
            qps_solved=tick.qps_solved,
            plan_cost=cost,
            plan_v_end_mps=float(tick.v_plan_mps[-1]),
            plan_s_mid_m=float(s_plan[mid]),
            plan_d_mid_m=lat.d_at(t + times[mid], self.corridor) if lat else centre,
            plan_s_end_m=float(s_plan[-1]),
            plan_d_end_m=lat.d_at(t + times[-1], self.corridor) if lat else centre,
            # the plan's knots (the HMI's trajectory arrow)
            plan_s_m=tuple(float(x) for x in s_plan),
            plan_d_m=tuple(lat.d_at(t + tk, self.corridor) for tk in times) if lat else (centre,) * len(times),
        )

    def _lane_change(self, kind: EventKind, t_s: float, detail: str, **fields: Any) -> None:
        """The ego's lane-change start, end or abort (the controller, not the detector, reports them)."""
        self._events.append(events.lane_change(kind, t_s, EGO_ID, detail, **fields))
