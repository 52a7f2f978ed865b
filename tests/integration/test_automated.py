"""The automated mode end to end on the paper's scenarios (real libsumo, real Clarabel)."""

import math

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from coop_sim.cosim.runs import run_mode
from coop_sim.planning.inputs import EgoState, PlannerConfig
from coop_sim.planning.lateral import candidates, smoothstep
from coop_sim.scenario import loader as scenario
from coop_sim.world.road import Corridor
from tests.helpers import events_of, first_event, read

HIGHWAY = Corridor(x0_m=0.0, y0_m=0.0, lane_width_m=3.5, main_lanes=3, length_m=3000.0, has_ramp=False, lane_end_s_m={})


def test_lateral_profile_and_candidates() -> None:
    assert smoothstep(0.0) == 0.0 and smoothstep(1.0) == 1.0 and smoothstep(0.5) == pytest.approx(0.5)
    cfg = PlannerConfig()
    ego = EgoState(t_s=10.0, s_m=500.0, d_m=3.5, v_mps=28.0, a_mps2=0.0, length_m=4.8, lane=1)
    names = [c.name for c in candidates(ego, None, HIGHWAY, cfg)]
    assert names == ["keep", "change_left", "change_right"]
    change = next(c for c in candidates(ego, None, HIGHWAY, cfg) if c.name == "change_left").lateral
    assert change.move_start_t_s == pytest.approx(13.0), "the lateral move starts 3 s after the decision (indicator)"
    assert change.crossing_t_s == pytest.approx(15.0) and change.lane_at(14.9) == 1 and change.lane_at(15.0) == 2
    assert change.d_at(13.0, HIGHWAY) == pytest.approx(3.5) and change.d_at(17.0, HIGHWAY) == pytest.approx(7.0)
    during = EgoState(t_s=14.0, s_m=530.0, d_m=4.0, v_mps=28.0, a_mps2=0.0, length_m=4.8, lane=1)
    assert [c.name for c in candidates(during, change, HIGHWAY, cfg)] == ["continue", "abort"]
    after = EgoState(t_s=15.5, s_m=560.0, d_m=6.0, v_mps=28.0, a_mps2=0.0, length_m=4.8, lane=2)
    assert [c.name for c in candidates(after, change, HIGHWAY, cfg)] == ["continue"], "no abort after the line"
    left_lane = EgoState(t_s=1.0, s_m=500.0, d_m=7.0, v_mps=28.0, a_mps2=0.0, length_m=4.8, lane=2)
    assert [c.name for c in candidates(left_lane, None, HIGHWAY, cfg)] == ["keep", "change_right"]


@pytest.fixture(scope="module")
def s1(nominal_runs):
    return nominal_runs.get("s1_truck_overtake", "automated")


def test_s1_the_ego_moves_left_before_the_cut_in_with_the_indicator_3_s_ahead(s1) -> None:
    result, out = s1
    ev = events_of(out)
    ind = first_event(ev, "indicator_on", "ego")
    lc = first_event(ev, "lane_change_start", "ego")
    cut = first_event(ev, "cut_in_start", "car")
    assert lc["t_s"] - ind["t_s"] == pytest.approx(3.0, abs=0.11)
    assert lc["t_s"] < cut["t_s"], "the system predicted the cut-in and moved left before it"
    assert first_event(ev, "lane_change_end", "ego")["detail"] == "lane 1 -> 2"
    assert result.summary["peak_decel_mps2"] <= 1.0
    assert result.summary["collisions"] == 0
    ego = read(out, "ego")
    lit = [il for t, il in zip(ego["t_s"], ego["indicator_left"], strict=True) if ind["t_s"] + 0.15 <= t <= lc["t_s"]]
    assert lit and all(lit), "the indicator is on from the decision to the lateral move"
    assert set(ego["plan_status"]) <= {"ok", "following"}
    assert all(b in ("keep", "left", "right") for b in ego["behaviour"])


@pytest.mark.parametrize(("name", "min_decel"), [("s2_sports_car", 2.0), ("s3_ramp_merge", 2.0)])
def test_without_prediction_the_ego_must_brake(name: str, min_decel: float, nominal_runs) -> None:
    # the paper's premise: no motif covers the sports car (s2) or the van at the end of its lane (s3)
    result, _ = nominal_runs.get(name, "automated")
    assert result.summary["peak_decel_mps2"] >= min_decel
    assert result.summary["collisions"] == 0


def test_brake_light_mirrors_deceleration(nominal_runs) -> None:
    result, _ = nominal_runs.get("s2_sports_car", "automated")
    ego = result.recorder.ego
    for a, brake in zip(ego["accel_mps2"], ego["brake_light"], strict=True):
        if a < -0.6:
            assert brake
        if a > -0.4:
            assert not brake


def test_automated_runs_repeat_exactly_in_one_process() -> None:
    # a pending moveToXY must not leak into the next simulation of the process
    a = run_mode(scenario.load("s1_truck_overtake", seed=4), "automated").summary
    b = run_mode(scenario.load("s1_truck_overtake", seed=4), "automated").summary
    keys = [k for k in a if k not in ("wall_time_s", "real_time_factor")]
    assert [a[k] for k in keys] == pytest.approx([b[k] for k in keys], nan_ok=True)


@pytest.mark.parametrize("name", ["s1_truck_overtake", "s2_sports_car", "s3_ramp_merge"])
def test_no_collision_across_variants(name: str) -> None:
    for seed in (1, 2, 3):
        assert run_mode(scenario.load(name, seed=seed), "automated").summary["collisions"] == 0, seed


BASELINE: dict[str, dict] = {}


def following_thw(result) -> float:
    """The least time headway to a leader the ego overlaps across (NaN: never behind anyone)."""
    ego, veh = result.recorder.ego, result.recorder.vehicles
    where = {(round(t, 3), v): (d, w) for t, v, d, w in zip(veh["t_s"], veh["vehicle_id"], veh["d_m"], veh["width_m"], strict=True)}
    thw = [
        h
        for t, lead, h, d in zip(ego["t_s"], ego["leader_id"], ego["thw_s"], ego["d_m"], strict=True)
        if lead is not None and (lw := where.get((round(t, 3), lead))) is not None and abs(lw[0] - d) < 0.5 * (lw[1] + 1.9)
    ]
    return min(thw) if thw else math.nan


@settings(max_examples=6, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(
    name=st.sampled_from(["s2_sports_car", "s3_ramp_merge"]),
    actor=st.integers(0, 1),
    direction=st.sampled_from(["left", "right"]),
    at_s=st.floats(0.5, 12.0),
)
def test_human_input_cannot_make_the_car_unsafe(name, actor, direction, at_s) -> None:
    """Random injections (any vehicle, direction, time): no collision, no worse headway than automated.

    The headway counts only leaders the ego overlaps across (two vehicles changing lanes side by
    side, one into the lane the other leaves, are not following each other, though the lane-based
    ``min_thw_s`` of the summary counts them)."""
    sc = scenario.load(name)
    vehicle = sc.actors[actor].actor_id
    if name not in BASELINE:
        BASELINE[name] = following_thw(run_mode(sc, "automated"))
    result = run_mode(
        scenario.load(name, overrides=[f'injections=[{{vehicle = "{vehicle}", at_s = {at_s:.2f}, direction = "{direction}"}}]']),
        "automated",
    )
    assert result.summary["collisions"] == 0
    thw = following_thw(result)
    # NaN: never behind anyone (e.g. the ego moved to a free lane)
    assert math.isnan(thw) or thw >= min(BASELINE[name], 0.5) - 0.05


def stopped_car_ahead(gap_m: float) -> dict:
    """A stopped car ``gap_m`` ahead of the ego (bumper to bumper) in its lane, both other lanes
    taken by cars beside the ego: braking is the only way out."""
    return {
        "name": f"stopped_car_{gap_m:g}", "network": "highway3", "duration_s": 12.0,
        "ego": {"lane": 1, "s_m": 300.0, "speed_mps": 30.0, "desired_speed_mps": 30.0},
        "actors": [
            {"id": "stopped", "type": "car", "lane": 1, "rel_s_m": gap_m + 0.5 * (4.8 + 4.5), "speed_mps": 0.0, "desired_speed_mps": 1.0},
            {"id": "left", "type": "car", "lane": 2, "rel_s_m": 0.0, "speed_mps": 30.0, "desired_speed_mps": 30.0},
            {"id": "right", "type": "car", "lane": 0, "rel_s_m": -1.0, "speed_mps": 30.0, "desired_speed_mps": 30.0},
        ],
    }  # fmt: skip


@pytest.mark.parametrize("gap_m", [25.0, 60.0, 75.0])
def test_a_collision_that_can_be_avoided_is_avoided_wherever_sumos_driver_avoids_it(gap_m: float) -> None:
    """At 30 m/s a car needs about 50 m to stop at 9 m/s^2: at 25 m nobody can avoid the stopped
    car; at 60 m SUMO's own driver (emergency braking) does, and so must ours: with no safe plan it
    brakes as hard as it can, hazard lights on, and says so (planner_fallback)."""
    sc = scenario.from_dict(stopped_car_ahead(gap_m))
    sumo = run_mode(sc, "reactive").summary["collisions"]
    result = run_mode(sc, "automated")
    ours = result.summary["collisions"]
    if sumo == 0:
        assert ours == 0, f"SUMO's driver stops in {gap_m:g} m, ours must too"
    assert ours <= sumo
    ev = result.recorder.events
    fallbacks = [(r, d) for k, r, d in zip(ev["kind"], ev["reason"], ev["detail"], strict=True) if k == "planner_fallback"]
    if gap_m <= 60.0:
        assert fallbacks and fallbacks[0][0] == "no safe plan", "the planner knows it cannot plan a safe stop"
        ego = result.recorder.ego
        assert min(ego["accel_mps2"]) <= -8.5, "braking near the physical limit (9 m/s^2)"
        assert any(left and right for left, right in zip(ego["indicator_left"], ego["indicator_right"], strict=True)), "hazard lights"
    if gap_m >= 60.0:
        assert ours == 0


def test_the_cut_in_records_its_kinematic_need_beside_the_braking_applied(nominal_runs) -> None:
    """s2 nominal in real SUMO: the sports car's cut_in_start carries the need computed from the
    recorded states at that step, and the strongest braking from then on; the summary the run's
    largest need. The automated ego sees the car only once it moves: it brakes more than an ego
    that reacted at once would have needed."""
    from coop_sim.results.metrics import need_decel_mps2

    result, out = nominal_runs.get("s2_sports_car", "automated")
    ev = events_of(out)
    cut = first_event(ev, "cut_in_start", "sports_car")
    ego, veh = read(out, "ego"), read(out, "vehicles")
    i = ego["step"].index(cut["step"])
    car = next(
        {c: veh[c][k] for c in veh}
        for k in range(len(veh["step"]))
        if veh["step"][k] == cut["step"] and veh["vehicle_id"][k] == "sports_car"
    )
    gap = (car["s_m"] - car["length_m"] / 2) - (ego["s_m"][i] + 4.8 / 2)
    assert cut["cut_in_need_decel_mps2"] == pytest.approx(need_decel_mps2(gap, ego["speed_mps"][i], car["speed_mps"], car["accel_mps2"]))
    assert 1.0 < cut["cut_in_need_decel_mps2"] < 9.0
    assert cut["cut_in_decel_mps2"] == pytest.approx(max(0.0, -min(ego["accel_mps2"][i:])))
    assert result.summary["peak_need_decel_mps2"] == cut["cut_in_need_decel_mps2"]
    assert cut["cut_in_decel_mps2"] > cut["cut_in_need_decel_mps2"]
    others = [e for e in ev if e["kind"] != "cut_in_start"]
    assert all(e["cut_in_need_decel_mps2"] is None and e["cut_in_decel_mps2"] is None for e in others)
