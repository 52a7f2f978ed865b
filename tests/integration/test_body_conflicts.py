"""Conflicts on the vehicles' bodies in real SUMO runs of s2: none between bodies that stay 1 m or
more apart laterally, and the post-encroachment time of the cut-in."""

from __future__ import annotations

import math

import pytest

from coop_sim.control.automated import AutomatedController
from coop_sim.cosim.runs import run_mode
from coop_sim.planning.registry import choose
from coop_sim.results.footprints import half_extent_d_m, heading_rad
from coop_sim.scenario import loader

#: The issue's bound: no conflict between bodies this far apart laterally (m).
APART_M = 1.0
#: How long after a step its conflict may take to bring the bodies within APART_M (s): its TTC and
#: a second for the move across that the path predicted.
MARGIN_S = 1.0


def lateral_gaps(result) -> dict[tuple[int, str], float]:
    """(step, vehicle) -> the lateral gap between the ego's body and that vehicle's, as recorded."""
    ego, veh = result.recorder.ego, result.recorder.vehicles
    at = {k: i for i, k in enumerate(ego["step"])}
    prev: dict[str, tuple[float, float]] = {}
    out = {}
    for k, t, vid, d, v, ln, w in zip(veh["step"], veh["t_s"], veh["vehicle_id"], veh["d_m"], veh["speed_mps"], veh["length_m"],
                                      veh["width_m"], strict=True):  # fmt: skip
        i = at.get(k)
        vd = (d - prev[vid][1]) / (t - prev[vid][0]) if vid in prev and t > prev[vid][0] else 0.0
        prev[vid] = (t, d)
        if i is not None:
            out[(k, vid)] = abs(d - ego["d_m"][i]) - 0.95 - float(half_extent_d_m(ln, w, heading_rad(v, vd)))
    return out


def conflicts_far_apart(result) -> list[tuple[float, str, float]]:
    """Each step with a conflict (a TTC, or a DRAC above 0) whose bodies stay APART_M or more apart
    laterally from then until its TTC and MARGIN_S later: (t, leader, the least lateral gap then)."""
    ego = result.recorder.ego
    gaps = lateral_gaps(result)
    dt = ego["t_s"][1] - ego["t_s"][0]
    bad = []
    for k, t, lead, ttc, drac in zip(ego["step"], ego["t_s"], ego["leader_id"], ego["ttc_s"], ego["drac_mps2"], strict=True):
        if lead is None or (ttc is None and not drac):
            continue
        horizon = round(((ttc or 0.0) + MARGIN_S) / dt)
        least = min(gaps.get((k + j, lead), math.inf) for j in range(horizon + 1))
        if least >= APART_M:
            bad.append((t, lead, least))
    return bad


@pytest.mark.parametrize(("mode", "seed"), [("cooperative", 3), ("automated", 0), ("reactive", 0)])
def test_no_conflict_between_bodies_a_metre_or_more_apart_laterally(mode: str, seed: int) -> None:
    result = run_mode(loader.load("s2_sports_car", seed=seed), mode)
    bad = conflicts_far_apart(result)
    steps = sum(1 for t in result.recorder.ego["ttc_s"] if t is not None)
    print(f"\ns2 {mode} seed {seed}: {steps} steps with a TTC, min TTC {result.summary['min_ttc_s']}, "
          f"min PET {result.summary['min_pet_s']}, far apart: {len(bad)}")  # fmt: skip
    assert not bad, bad[:5]


def test_s2_cooperative_seed_3_is_no_conflict_its_bodies_never_within_a_metre() -> None:
    """The issue's case: by lanes a TTC of 0.03 s and a DRAC of 150 m/s^2 between bodies 1.6 m or
    more apart sideways whenever they were level; by bodies no conflict at all."""
    # the run the issue measured: the longitudinal planner's (the joint one passes the sports car
    # closer sideways, 0.7 m at least, as its 0.5 m clearance allows)
    longitudinal = AutomatedController(planner=choose("longitudinal"))
    result = run_mode(loader.load("s2_sports_car", seed=3), "cooperative", controller=longitudinal)
    gaps = lateral_gaps(result)
    ego, veh = result.recorder.ego, result.recorder.vehicles
    s_of = {k: s for k, s in zip(ego["step"], ego["s_m"], strict=True)}
    level = [g for (k, vid), g in gaps.items() if vid == "sports_car" and abs(veh_s(veh, k, vid) - s_of[k]) < 10.0]
    assert level and min(level) >= APART_M, "the bodies stay apart whenever they are level"
    assert result.summary["min_ttc_s"] is None or not math.isfinite(result.summary["min_ttc_s"])


def veh_s(veh, step: int, vid: str) -> float:
    for k, v, s in zip(veh["step"], veh["vehicle_id"], veh["s_m"], strict=True):
        if k == step and v == vid:
            return s
    return math.inf


def test_the_cut_in_ahead_of_the_ego_has_a_post_encroachment_time() -> None:
    """s2 reactive: the sports car pulls out ahead of the ego, which keeps its lane."""
    result = run_mode(loader.load("s2_sports_car"), "reactive")
    ego = result.recorder.ego
    pets = [(t, v, p) for t, v, p in zip(ego["t_s"], ego["pet_vehicle_id"], ego["pet_s"], strict=True) if v is not None]
    print(f"\nencroachments: {pets}")
    assert any(v == "sports_car" and p is not None and p > 0.0 for _, v, p in pets)
    assert result.summary["min_pet_s"] == min(p for _, _, p in pets if p is not None)
