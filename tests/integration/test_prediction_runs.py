"""Prediction in real libsumo runs: the paper's premise over variant families, injections in the results."""

import math
from pathlib import Path

import pytest

from coop_sim.apps.batch import run_batch
from coop_sim.apps.sweep import run_sweep
from coop_sim.evaluation import prediction_quality as eval_prediction
from coop_sim.evaluation.dataset import Dataset
from tests.helpers import events_of, read

REPO = Path(__file__).resolve().parents[2]


@pytest.fixture(scope="module")
def quality(tmp_path_factory):
    """The evaluation's runs as make eval-prediction makes them (fewer seeds), then its reader."""
    out = tmp_path_factory.mktemp("eval")
    assert run_batch(["s1_truck_overtake", "s2_sports_car", "s3_ramp_merge"], ["reactive"], 4, out, 2) == 0
    sweep = (REPO / "sweeps" / "evaluations" / "merge_end_motif.toml").read_text()
    assert "seeds = 21" in sweep
    (out / "motif.toml").write_text(sweep.replace("seeds = 21", "seeds = 4"))
    assert run_sweep(out / "motif.toml", out, 2) == 0
    assert run_batch(["bg_traffic"], ["reactive"], 1, out, 2) == 0
    return eval_prediction.evaluate(Dataset.open(out))


def test_s1_is_predicted_well_before_the_car_crosses_into_the_egos_lane(quality) -> None:
    # SUMO's car pulls out when its model accepts the gap to the ego; where SUMO's ego keeps its lane
    # and passes it, the car pulls in behind the ego, and the prediction conditioned on the ego
    # keeping its lane rises only as the ego passes: before the crossing, not before the move
    for r in quality["lead"]["s1_truck_overtake"]:
        assert r.before_crossing_s >= 1.0, r


@pytest.mark.parametrize("family", ["s2_sports_car", "s3_ramp_merge"])
def test_s2_and_s3_are_not_predicted_before_the_cut_in(quality, family) -> None:
    # the paper's premise: no overtaking motif covers them; the system sees them only once they move
    for r in quality["lead"][family]:
        assert r.before_cut_in_s < 0, r
        assert 0 < r.before_crossing_s < 2.0, "the lateral motion is seen before the lane line is crossed"


def test_merge_end_motif_predicts_s3_before_the_van_crosses(quality) -> None:
    # the optional merge-end motif fires in the van's last seconds before its lane ends; the van of s3
    # merges early (about 130 m before the end), so it is foreseen before its line crossing, not
    # before it starts to move
    for r in quality["lead"]["s3_ramp_merge + merge-end motif"]:
        assert r.before_crossing_s >= 0.5, r


def test_false_alarms_on_background_traffic_are_rare(quality) -> None:
    alarms, hits, minutes, _ = quality["false_alarms"][0]
    assert minutes > 10
    assert alarms / minutes < 0.2
    assert hits > 0, "background lane changes are predicted (at least by their lateral motion)"


def test_tracked_estimates_beside_the_ground_truth(nominal_runs) -> None:
    _, out = nominal_runs.get("s1_truck_overtake", "reactive")
    veh = read(out, "vehicles")
    errors = [abs(e - s) for e, s, c in zip(veh["est_s_m"], veh["s_m"], veh["track_confirmed"], strict=True) if e is not None and c]
    assert len(errors) > 300
    assert max(errors) < 0.5, "noise-free sensor: the confirmed track is within 0.5 m of the truth"


def test_scripted_injection_appears_in_the_results(run_to) -> None:
    _, out = run_to("s2_sports_car", overrides=['injections=[{vehicle = "sports_car", at_s = 2.0}]'])
    ev = events_of(out)
    inj = [e for e in ev if e["kind"] == "injection"]
    assert len(inj) == 1 and inj[0]["vehicle_id"] == "sports_car" and inj[0]["t_s"] == pytest.approx(2.0)
    assert inj[0]["detail"].startswith("left (system p = 0.0"), "not redundant: the system did not predict it"
    rel = [e for e in ev if e["kind"] == "injection_released"]
    assert len(rel) == 1 and rel[0]["detail"] == "left: done"
    # held until the sports car has finished its lane change: in the ego's lane and settled there
    end = next(e["t_s"] for e in ev if e["kind"] == "lane_change_end" and e["vehicle_id"] == "sports_car")
    assert end - 0.5 <= rel[0]["t_s"] <= end + 1.5
    veh = read(out, "vehicles")
    held = [
        (lane, p, i)
        for t, v, lane, p, i in zip(veh["t_s"], veh["vehicle_id"], veh["lane"], veh["p_change_left"], veh["injected"], strict=True)
        if v == "sports_car" and 2.0 <= t < rel[0]["t_s"]
    ]
    assert held and all(i for _, _, i in held), "injected until released"
    assert all(p == 1.0 for lane, p, _ in held if lane == 0), "the change predicted while it is in its lane"
    assert all(p == 0.0 for lane, p, _ in held if lane == 1), "in the ego's lane, settling: no second change"
    before = [p for t, v, p in zip(veh["t_s"], veh["vehicle_id"], veh["p_change_left"], strict=True) if v == "sports_car" and 1.0 < t < 2.0]
    assert before and max(before) < 0.1
    summary = read(out, "summary")
    assert summary["interventions"] == [1] and summary["interventions_redundant"] == [0]


def test_injection_of_a_vehicle_in_the_ego_lane_is_rejected(run_to) -> None:
    _, out = run_to("s1_truck_overtake", overrides=["actors.car.lane=1", 'injections=[{vehicle = "car", at_s = 1.0}]'])
    ev = events_of(out)
    rejected = [e for e in ev if e["kind"] == "injection_rejected"]
    assert len(rejected) == 1 and "ego's lane" in rejected[0]["detail"]
    assert not [e for e in ev if e["kind"] == "injection"]


def test_the_prediction_is_conditioned_on_what_the_ego_does(nominal_runs) -> None:
    """s4: the car behind the slow truck needs a 1 s gap in the ego's lane. Before it moves, its
    cut-in is unlikely with the ego keeping its lane just behind it and likely were the ego to move
    left; SUMO's own driver leaves the gap and the car cuts in early; the car waits for its gap
    (the ego at least 1 s away, or gone from the lane) whatever our ego does. With the longitudinal
    planner, whose ego moves left here; the joint planner's keeps its lane behind the car (its lane
    change costs more), so the car's cut-in comes as in the reactive run and the last line does
    not apply to it."""
    auto, auto_dir = nominal_runs.get("s4_gap_dependent", "automated", planner="longitudinal")
    veh = read(auto_dir, "vehicles")
    early = [
        (k, lft)
        for t, v, k, lft in zip(veh["t_s"], veh["vehicle_id"], veh["p_left_if_keep"], veh["p_left_if_left"], strict=True)
        if v == "car" and t <= 3.0 and k is not None
    ]
    keep = sum(k for k, _ in early) / len(early)
    left = sum(lft for _, lft in early) / len(early)
    assert left > 0.5 > keep + 0.2, (keep, left)
    cut = next(e for e in events_of(auto_dir) if e["kind"] == "cut_in_start" and e["vehicle_id"] == "car")
    ego = read(auto_dir, "ego")
    i = min(range(len(ego["t_s"])), key=lambda k: abs(ego["t_s"][k] - cut["t_s"]))
    car = next(
        (s, v) for t, vid, s, v in zip(veh["t_s"], veh["vehicle_id"], veh["s_m"], veh["speed_mps"], strict=True)
        if vid == "car" and abs(t - cut["t_s"]) < 1e-6
    )  # fmt: skip
    if abs(ego["d_m"][i] - 3.5) >= 0.5 * 3.5:  # the ego's centre has left the lane the car changes to
        gap_s = math.inf
    elif car[0] > ego["s_m"][i]:  # the ego behind it: its lag gap at the ego's speed
        gap_s = ((car[0] - 2.25) - (ego["s_m"][i] + 2.4)) / max(ego["speed_mps"][i], 1.0)
    else:  # the ego ahead: its lead gap at its own speed
        gap_s = ((ego["s_m"][i] - 2.4) - (car[0] + 2.25)) / max(car[1], 1.0)
    assert gap_s >= 1.0 - 0.05, "it pulled out only once the ego left it a 1 s gap"
    _, reactive_dir = nominal_runs.get("s4_gap_dependent", "reactive")
    cut_reactive = next(e for e in events_of(reactive_dir) if e["kind"] == "cut_in_start" and e["vehicle_id"] == "car")
    assert abs(cut_reactive["t_s"] - cut["t_s"]) >= 0.5, "what the ego does decides when the car cuts in"
