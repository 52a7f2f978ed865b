"""The lane-based leader of an actor's trigger, and SUMO's SSM definitions, on hand-built scenes."""

from __future__ import annotations

import pytest

from coop_sim.world.ssm import leader_of, measures
from tests.unit.builders import LANE_W, vehicle

EGO = vehicle("ego", 300.0, 1, 30.0)


def test_the_lane_leader_is_the_nearest_vehicle_occupying_the_lane() -> None:
    far = vehicle("far", 360.0, 1, 20.0)
    cutting = vehicle("cut", 330.0, 2, 20.0, d=5.9)  # right side at 5.0 m: 0.25 m inside lane 1, less than LANE_OVERLAP_M
    lead = leader_of(EGO, [far, cutting], LANE_W)
    assert lead is not None and lead.leader_id == "far"
    deeper = vehicle("cut", 330.0, 2, 20.0, d=5.4)  # 0.75 m inside lane 1
    assert leader_of(EGO, [far, deeper], LANE_W).leader_id == "cut"  # type: ignore[union-attr]
    assert leader_of(EGO, [far], LANE_W, lane=2) is None


def test_measures_that_do_not_exist_are_none() -> None:
    standing = measures(vehicle("ego", 300.0, 1, 0.0), vehicle("x", 330.0, 1, 10.0), 25.0)
    assert standing.ttc_s is None and standing.thw_s is None and standing.drac_mps2 == 0.0
    closing = measures(EGO, vehicle("x", 330.0, 1, 20.0), 25.0)
    assert closing.ttc_s == pytest.approx(2.5) and closing.thw_s == pytest.approx(25.0 / 30.0)
    assert closing.drac_mps2 == pytest.approx(0.5 * 100.0 / 25.0)
