"""Depart speeds secure behind the leader (SUMO's Krauss secure gap), so nothing brakes at insertion."""

from __future__ import annotations

import pytest

from coop_sim.scenario.departure import Start, brake_gap_m, depart_speeds_mps, secure_gap_m

DT = 0.1


def _start(vid: str, s_m: float, speed: float, *, length: float = 4.4, decel: float = 6.0, tau: float = 0.8, driven: bool = True) -> Start:
    return Start(vid, 0, s_m, length, speed, decel, tau, 1.5, driven)


def test_equal_speeds_need_the_headway_only() -> None:
    # s2 seed 5 as SUMO reported it: getSecureGap 18.62 m for the sports car behind the truck at 23.28 m/s
    car, truck = _start("car", 0.0, 23.28), _start("truck", 30.0, 23.28, length=16.5, decel=4.0, tau=1.5)
    assert secure_gap_m(car, 23.28, truck, 23.28, DT) == pytest.approx(0.8 * 23.28)


def test_a_follower_too_close_for_its_speed_departs_slower_and_secure() -> None:
    truck = _start("truck", 400.0, 23.28, length=16.5, decel=4.0, tau=1.5)
    car = _start("car", 400.0 - 12.34 - 1.5 - 0.5 * (16.5 + 4.4), 23.28)  # 12.34 m beyond minGap: SUMO braked it at 6 m/s^2
    speeds = depart_speeds_mps([truck, car], DT)
    gap = 12.34
    assert speeds["truck"] == 23.28
    assert speeds["car"] < 23.28
    assert secure_gap_m(car, speeds["car"], truck, 23.28, DT) <= gap < secure_gap_m(car, speeds["car"] + 0.02, truck, 23.28, DT)


def test_a_secure_start_and_the_ego_keep_their_speeds() -> None:
    lead = _start("lead", 200.0, 20.0)
    ego = _start("ego", 150.0, 30.0, driven=False)
    far = _start("far", 50.0, 25.0)
    assert depart_speeds_mps([lead, ego, far], DT) == {"lead": 20.0, "ego": 30.0, "far": 25.0}


def test_brake_gap_is_about_v_squared_over_2b() -> None:
    assert brake_gap_m(30.0, 4.5, 0.0, DT) == pytest.approx(30.0**2 / 9.0, rel=0.02)
    assert brake_gap_m(30.0, 4.5, 1.0, DT) - brake_gap_m(30.0, 4.5, 0.0, DT) == pytest.approx(30.0)
