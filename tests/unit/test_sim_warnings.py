"""SUMO's warnings as events: emergency braking episodes measured from the acceleration, teleports,
emergency stops; the braking the ego imposes on its followers."""

from __future__ import annotations

import dataclasses

import pytest

from coop_sim.results.metrics import summarise
from coop_sim.results.recording import imposed_braking
from coop_sim.sim.sim_warnings import SimWarnings
from tests.unit.builders import snapshot, vehicle

DT = 0.1


def _van(accel: float):
    return vehicle("van", 400.0, 0, 20.0, "van", accel=accel)._replace(decel_mps2=4.5)


def test_braking_beyond_the_types_decel_is_one_episode_with_its_peak_and_leader() -> None:
    w = SimWarnings(DT)
    out = []
    for i, a in enumerate([-2.0, -4.5, -6.0, -8.0, -7.0, -3.0, -1.0]):
        snap = dataclasses.replace(snapshot(0.1 * (i + 1), None, _van(a)), braking_leaders=(("van", "ego"),) if a < -4.51 else ())
        out += w.update(snap)
    assert [e.kind for e in out] == ["emergency_braking"], "-4.5 is its normal limit, not beyond"
    ev = out[0]
    assert ev.t_s == pytest.approx(0.3) and ev.decel_mps2 == pytest.approx(8.0) and ev.duration_s == pytest.approx(0.3)
    assert ev.other_vehicle_id == "ego" and ev.vehicle_id == "van"


def test_an_episode_still_open_at_the_end_is_reported_and_the_ego_is_never_watched() -> None:
    w = SimWarnings(DT)
    ego = vehicle("ego", 300.0, 1, 30.0, accel=-9.0)
    assert w.update(snapshot(0.1, ego, _van(-6.0))) == []
    (ev,) = w.finish()
    assert ev.vehicle_id == "van" and ev.other_vehicle_id is None and ev.duration_s == pytest.approx(0.1)


def test_teleports_and_emergency_stops_become_events() -> None:
    snap = dataclasses.replace(snapshot(2.0, None), teleports=("bg0001",), emergency_stops=("bg0002",))
    assert [(e.kind, e.vehicle_id) for e in SimWarnings(DT).update(snap)] == [("teleport", "bg0001"), ("emergency_stop", "bg0002")]


def test_imposed_braking_counts_only_vehicles_whose_leader_is_the_ego() -> None:
    behind = vehicle("behind", 270.0, 1, 30.0, accel=-2.0)
    left = vehicle("left", 280.0, 2, 30.0, accel=-5.0)
    ego = vehicle("ego", 300.0, 1, 30.0)
    snap = dataclasses.replace(snapshot(1.0, ego, behind, left), ego_led=("behind",))
    assert imposed_braking(snap) == ("behind", 2.0), "the left lane's car brakes for someone else: not the ego's doing"
    assert imposed_braking(dataclasses.replace(snap, ego_led=("behind", "left"))) == ("left", 5.0)
    assert imposed_braking(snapshot(1.0, ego)) == (None, None)


def test_the_summary_counts_them() -> None:
    ego = {
        "t_s": [0.1, 0.2, 0.3], "speed_mps": [30.0] * 3, "accel_mps2": [0.0] * 3, "ttc_s": [None] * 3, "thw_s": [None] * 3,
        "drac_mps2": [None] * 3, "imposed_vehicle_id": [None, "car", "car"], "imposed_decel_mps2": [None, 1.5, 3.0],
    }  # fmt: skip
    kinds = ["emergency_braking", "emergency_braking", "teleport"]
    events = {"t_s": [0.1, 0.2, 0.3], "kind": kinds, "vehicle_id": ["car", "van", "bg1"], "other_vehicle_id": ["ego", None, None],
              "redundant": [None] * 3}  # fmt: skip
    m = summarise(ego, events, DT)
    assert (m["max_imposed_decel_mps2"], m["max_imposed_vehicle_id"]) == (3.0, "car")
    assert (m["emergency_brakings"], m["emergency_brakings_for_ego"], m["teleports"], m["emergency_stops"]) == (2, 1, 1, 0)
