"""The planner's bounds: all vehicles at once (``Occupancy.bounds``) give exactly what one vehicle at
a time (``Occupancy.bounds_reference``, the rules as first written) gives, on random scenes:
vehicles in every lane ahead and behind, changers (moving and not), merge-window crossing times,
the ego keeping, changing or aborting, keep-right rules on and off."""

from __future__ import annotations

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from coop_sim.perception.tracker import Track
from coop_sim.planning.inputs import EgoState
from coop_sim.planning.lateral import LateralPlan
from coop_sim.planning.occupancy import Occupancy
from coop_sim.prediction.predictor import Composition
from tests.unit.builders import HIGHWAY, LANE_W, SIZE

TIMES = 0.5 * np.arange(17)

vehicle = st.tuples(
    st.sampled_from(["car", "truck", "van", "sports_car"]),
    st.floats(-120.0, 200.0),  # s relative to the ego
    st.integers(0, 2),  # lane
    st.floats(-0.6, 0.6),  # offset from the lane centre
    st.floats(0.0, 40.0),  # speed
    st.floats(-5.0, 2.0),  # acceleration
    st.floats(-1.2, 1.2),  # lateral speed
    st.sampled_from([0, 0, -1, 1]),  # in the composition: keep, right, left
    st.one_of(st.none(), st.floats(0.0, 8.0)),  # a merge-window crossing time
)


@settings(max_examples=300, deadline=None)
@given(
    vehicles=st.lists(vehicle, max_size=12),
    ego_lane=st.integers(0, 2),
    ego_speed=st.floats(0.0, 40.0),
    kind=st.sampled_from(["keep", "change_left", "change_right", "abort"]),
    move_start=st.floats(0.0, 4.0),
    no_passing=st.booleans(),
)
def test_all_vehicles_at_once_give_what_one_at_a_time_gives(vehicles, ego_lane, ego_speed, kind, move_start, no_passing) -> None:
    ego = EgoState(t_s=10.0, s_m=500.0, d_m=ego_lane * LANE_W, v_mps=ego_speed, a_mps2=0.0, length_m=SIZE["ego"][0], lane=ego_lane)
    tracks, changes, crossings = [], [], {}
    for k, (vtype, rel, lane, off, v, a, lat, direction, t_cross) in enumerate(vehicles):
        length, width = SIZE[vtype]
        vid = f"v{k}"
        tracks.append(Track(vid, vtype, 500.0 + rel, lane * LANE_W + off, v, a, lat, lane, length, width, True, 5.0, 0.0))
        if direction and 0 <= lane + direction <= 2:
            changes.append((vid, "left" if direction > 0 else "right"))
            if t_cross is not None:
                crossings[vid] = t_cross
        elif t_cross is not None and k % 3 == 0:
            crossings[vid] = t_cross  # a crossing time given for a vehicle the composition keeps
    to_lane = {"keep": ego_lane, "abort": ego_lane, "change_left": min(ego_lane + 1, 2), "change_right": max(ego_lane - 1, 0)}[kind]
    plan = LateralPlan(
        kind="change" if kind.startswith("change") else kind, origin_lane=ego_lane, to_lane=to_lane, from_d_m=ego.d_m,
        move_start_t_s=10.0 + move_start, duration_s=4.0, decided_t_s=10.0,
    )  # fmt: skip
    comp = Composition(behaviours=tuple(changes), probability=1.0)
    occ = Occupancy(10.0, ego, tracks, TIMES, HIGHWAY, 3.0, no_passing_on_the_right=no_passing, t_safe_s=0.5)
    fast = occ.bounds(plan, comp, 10.0, crossings)
    slow = occ.bounds_reference(plan, comp, 10.0, crossings)
    for got, want, name in zip(fast, slow, ("upper", "comfort", "lower"), strict=True):
        np.testing.assert_array_equal(got, want, err_msg=name)
