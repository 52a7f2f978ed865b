"""The committed networks match what the code assumes of them (rebuilds: tests/integration/test_sumo_outputs.py)."""

import pytest

from coop_sim.scenario import networks as nets
from coop_sim.sim.sumo import SumoBackend


@pytest.mark.parametrize("name", sorted(nets.NETWORKS))
def test_network_registry_matches_the_net(name: str) -> None:
    info = nets.NETWORKS[name]
    with SumoBackend() as backend:
        corridor = backend.start(info, step_length_s=0.1, seed=0, world_range_m=300.0)
    assert corridor.main_lanes == info.main_lanes
    assert corridor.length_m == pytest.approx(info.length_m, abs=1.0)
    assert corridor.lane_width_m == pytest.approx(3.5)
    if info.accel_lane_s_m is None:
        assert -1 not in corridor.lane_end_s_m
    else:
        assert corridor.lane_end_s_m[-1] == pytest.approx(info.accel_lane_s_m[1], abs=0.5)
        assert 240.0 <= info.accel_lane_s_m[1] - info.accel_lane_s_m[0] <= 260.0, "about 250 m of acceleration lane"
