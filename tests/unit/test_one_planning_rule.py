"""One planning rule for every predicted lane change: the planner reads a change's probability and
crossing window, never who predicted it.

The property: a scene in which the system itself predicts a change with P = 1 and the same scene
with that change injected by the driver give the same QPs and the same solutions. The crossing
windows come from the situation (``prediction.motifs.crossing_window``) and an injection leaves
them as they are, so the two predictions differ in the ``injected`` flag only.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from coop_sim.perception.tracker import Track
from coop_sim.planning.clarabel_solver import ClarabelSolver
from coop_sim.planning.inputs import EgoState, PlannerConfig
from coop_sim.planning.joint import JointPlanner
from coop_sim.planning.planner import Planner
from coop_sim.planning.qp import QPInstance
from coop_sim.planning.solver import SolveResult
from coop_sim.prediction.motifs import LANE_CHANGE_S, CrossingWindow, crossing_window
from coop_sim.prediction.predictor import Prediction, PredictionConfig, Predictor
from tests.unit.builders import EGO_LENGTH_M, HIGHWAY, LANE_W, SIZE, prediction, track, vehicle


class RecordingSolver:
    """Clarabel, recording every QP it is given (its q, b and, for a tree, its weights)."""

    def __init__(self) -> None:
        self.inner = ClarabelSolver()
        self.keys: list[bytes] = []

    def solve(self, qp: QPInstance) -> SolveResult:
        self.keys.append(qp.key())
        return self.inner.solve(qp)


def plan(pred: Prediction, ego: EgoState, tracks: list[Track], make: type[Planner] = Planner):
    solver = RecordingSolver()
    tick = make(HIGHWAY, PlannerConfig(), 30.0, solver).plan(ego, None, pred, tracks)
    return tick, solver.keys


def as_the_systems_own(pred: Prediction) -> Prediction:
    """The same prediction as the system's own (every ``injected`` flag off)."""
    vehicles = {alt: {vid: p._replace(injected=False) for vid, p in preds.items()} for alt, preds in pred.vehicles.items()}
    return Prediction(t_s=pred.t_s, vehicles=vehicles, compositions=pred.compositions)


others = st.lists(
    st.tuples(
        st.sampled_from(["car", "truck", "van", "sports_car"]),
        st.floats(-40.0, 120.0),  # s relative to the ego
        st.integers(0, 2),
        st.floats(15.0, 35.0),  # speed
        st.floats(-0.2, 0.2),  # lateral speed: lane keeping
    ),
    max_size=4,
)


@pytest.mark.parametrize("make", [Planner, JointPlanner], ids=["longitudinal", "joint"])
@settings(max_examples=25, deadline=None)
@given(
    target=st.tuples(st.floats(-10.0, 90.0), st.integers(0, 2), st.floats(15.0, 35.0)),
    direction=st.sampled_from([1, -1]),
    rest=others,
    ego_speed=st.floats(20.0, 35.0),
)
def test_a_change_the_system_predicts_with_p_1_and_the_same_change_injected_are_planned_alike(
    make, target, direction, rest, ego_speed
) -> None:
    rel, lane, speed = target
    if not 0 <= lane + direction <= 2:
        direction = -direction
    ego_lane = 1
    tracks = [track("target", 500.0 + rel, lane, speed)]
    tracks += [
        Track(f"v{k}", vt, 500.0 + r, ln * LANE_W, v, 0.0, lat, ln, *SIZE[vt], True, 5.0, 0.0) for k, (vt, r, ln, v, lat) in enumerate(rest)
    ]
    ego_vehicle = vehicle("ego", 500.0, ego_lane, ego_speed)
    predictor = Predictor(HIGHWAY, PredictionConfig())
    own = predictor.predict(0.0, ego_vehicle, tracks)
    predictor.injections.inject("target", direction, 0.0, lane, redundant=False)
    injected = predictor.predict(0.0, ego_vehicle, tracks)
    for alt in own.vehicles:
        mine, theirs = own.vehicles[alt]["target"], injected.vehicles[alt]["target"]
        assert theirs.injected and theirs.p("left" if direction > 0 else "right") == 1.0
        assert (mine.window_left, mine.window_right) == (theirs.window_left, theirs.window_right), "an injection changes P only"
    ego = EgoState(t_s=0.0, s_m=500.0, d_m=ego_lane * LANE_W, v_mps=ego_speed, a_mps2=0.0, length_m=EGO_LENGTH_M, lane=ego_lane)
    tick_injected, qps_injected = plan(injected, ego, tracks, make)
    tick_own, qps_own = plan(as_the_systems_own(injected), ego, tracks, make)
    assert qps_injected == qps_own, "the same QPs"
    assert len(tick_injected.all) == len(tick_own.all)
    for a, b in zip(tick_injected.all, tick_own.all, strict=True):
        assert a.candidate == b.candidate and a.expected_cost == b.expected_cost and a.ok == b.ok
        for (comp_a, res_a), (comp_b, res_b) in zip(a.results, b.results, strict=True):
            assert comp_a == comp_b
            np.testing.assert_array_equal(res_a.x, res_b.x)
    assert tick_injected.jerk_first_mps3 == tick_own.jerk_first_mps3


# --------------------------------------------------------------------------- the windows


def test_a_vehicle_moving_towards_the_line_crosses_when_its_motion_says() -> None:
    assert crossing_window(1, 0.8, 1.2, math.inf) == pytest.approx(CrossingWindow(1.5, 1.5))
    assert crossing_window(-1, -1.0, 0.5, math.inf) == CrossingWindow(0.5, 0.5)


def test_a_change_not_begun_crosses_from_half_a_lateral_move_on_up_to_what_the_situation_allows() -> None:
    half = 0.5 * LANE_CHANGE_S
    assert crossing_window(1, 0.0, 1.75, math.inf) == CrossingWindow(half, math.inf), "nothing limits it"
    assert crossing_window(1, 0.0, 1.75, 9.0) == CrossingWindow(half, 9.0 - half), "its move ends where its lane does"
    assert crossing_window(1, 0.0, 1.75, math.inf, t_brake_s=4.0) == CrossingWindow(half, 4.0), "it leaves before it must brake"
    assert crossing_window(-1, 0.0, 1.75, math.inf, t_brake_s=4.0) == CrossingWindow(half, math.inf), "overtaking is to the left only"
    assert crossing_window(1, 0.0, 1.75, 2.0) == CrossingWindow(half, half), "too late already: as soon as it can"
    assert crossing_window(1, -0.8, 1.75, math.inf) == CrossingWindow(half, math.inf), "moving the other way: not begun"


def test_the_prediction_gives_every_vehicle_the_window_of_its_situation() -> None:
    # a car closing on a truck (the closing motif's time to its desired gap: 45 - (1.2 x 22 + 2) = 16.6 m at 8 m/s)
    tracks = [track("car", 400.0, 0, 30.0), track("truck", 400.0 + 45.0 + 10.5, 0, 22.0, "truck")]
    pred = Predictor(HIGHWAY, PredictionConfig()).predict(0.0, vehicle("ego", 200.0, 1, 28.0), tracks)
    car = pred.vehicles["keep"]["car"]
    assert car.p_left > 0.9
    assert car.window_left == CrossingWindow(0.5 * LANE_CHANGE_S, pytest.approx((45.0 - 28.4) / 8.0))
    assert car.window_right.latest_s == math.inf
    assert pred.vehicles["keep"]["truck"].window_left.latest_s == math.inf, "the truck closes on nobody"


def test_a_predicted_change_not_begun_is_planned_over_its_window_whoever_predicted_it() -> None:
    # the system's own prediction, P = 0.6: its "left" composition spreads over the window's three
    # crossing times, as an injection's does
    from coop_sim.prediction.predictor import Composition, VehiclePrediction

    car = track("car", 345.0, 0, 22.0)
    vp = VehiclePrediction("car", 0.6, 0.0, CrossingWindow(1.5, 6.0), CrossingWindow(1.5, math.inf))
    comps = (Composition(behaviours=(("car", "left"),), probability=0.6), Composition(behaviours=(("car", "keep"),), probability=0.4))
    base = prediction()
    pred = Prediction(t_s=0.0, vehicles={alt: {"car": vp} for alt in base.vehicles}, compositions=dict.fromkeys(base.vehicles, comps))
    ego = EgoState(t_s=0.0, s_m=300.0, d_m=LANE_W, v_mps=30.0, a_mps2=0.0, length_m=EGO_LENGTH_M, lane=1)
    tick, _ = plan(pred, ego, [car])
    keep = next(r for r in tick.all if r.candidate.name == "keep")
    assert len(keep.results) == 4, "three crossing times of the left change, one branch where it keeps its lane"


@pytest.mark.parametrize("make", [Planner, JointPlanner], ids=["longitudinal", "joint"])
@settings(max_examples=15, deadline=None)
@given(
    target=st.tuples(st.floats(-10.0, 90.0), st.floats(15.0, 35.0)),
    direction=st.sampled_from([1, -1]),
    rest=others,
    ego_speed=st.floats(20.0, 35.0),
)
def test_the_systems_own_prediction_at_p_1_and_an_injection_of_it_give_the_same_plans(make, target, direction, rest, ego_speed) -> None:
    """Run, not edited: a vehicle swerving towards the ego's lane (6 m/s sideways) is one the
    system's own motifs predict at P = 1 exactly; injecting the same change from that moment on
    changes its ``injected`` flag only, and both predictions, each as the predictor made it, give
    the same QPs and solutions."""
    rel, speed = target
    lane = 1 - direction  # beside the ego's lane 1, moving towards it
    tracks = [Track("target", "car", 500.0 + rel, lane * LANE_W, speed, 0.0, 6.0 * direction, lane, *SIZE["car"], True, 5.0, 0.0)]
    tracks += [
        Track(f"v{k}", vt, 500.0 + r, ln * LANE_W, v, 0.0, lat, ln, *SIZE[vt], True, 5.0, 0.0) for k, (vt, r, ln, v, lat) in enumerate(rest)
    ]
    ego_vehicle = vehicle("ego", 500.0, 1, ego_speed)
    predictor = Predictor(HIGHWAY, PredictionConfig())
    own = predictor.predict(0.0, ego_vehicle, tracks)
    side = "left" if direction > 0 else "right"
    for alt in own.vehicles:
        assert own.vehicles[alt]["target"].p(side) == 1.0 and not own.vehicles[alt]["target"].injected, "the system's own P = 1"
    predictor.injections.inject("target", direction, 0.0, lane, redundant=True)
    injected = predictor.predict(0.0, ego_vehicle, tracks)
    assert all(injected.vehicles[alt]["target"].p(side) == 1.0 and injected.vehicles[alt]["target"].injected for alt in injected.vehicles)
    ego = EgoState(t_s=0.0, s_m=500.0, d_m=LANE_W, v_mps=ego_speed, a_mps2=0.0, length_m=EGO_LENGTH_M, lane=1)
    tick_injected, qps_injected = plan(injected, ego, tracks, make)
    tick_own, qps_own = plan(own, ego, tracks, make)
    assert qps_injected == qps_own, "the same QPs"
    for a, b in zip(tick_injected.all, tick_own.all, strict=True):
        assert a.candidate == b.candidate and a.expected_cost == b.expected_cost and a.ok == b.ok
        for (_, res_a), (_, res_b) in zip(a.results, b.results, strict=True):
            np.testing.assert_array_equal(res_a.x, res_b.x)
