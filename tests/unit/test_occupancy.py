"""The planner's bounds: all vehicles at once (``Occupancy.bounds``) give exactly what one vehicle at
a time (``bounds_reference`` below, the rules as first written) gives, on random scenes:
vehicles in every lane ahead and behind, changers (moving and not), crossing times of their windows,
the ego keeping, changing or aborting, keep-right rules on and off."""

from __future__ import annotations

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from coop_sim.perception.tracker import Track
from coop_sim.planning.inputs import EgoState
from coop_sim.planning.lateral import LateralPlan
from coop_sim.planning.occupancy import EGO_WIDTH_M, FOLLOWER_HEADWAY_S, LATERAL_CLEARANCE_M, NO_PASSING_MIN_SPEED_MPS, Occupancy
from coop_sim.prediction.predictor import Composition
from tests.unit.builders import HIGHWAY, LANE_W, SIZE

TIMES = 0.5 * np.arange(17)


def bounds_reference(
    occ: Occupancy, lateral: LateralPlan, composition: Composition, t0_s: float, crossings: dict[str, float] | None = None
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """:meth:`bounds` one vehicle at a time, as written first (the tests check the two agree).

    ``crossings``: vehicle id -> crossing time (relative) of changers not moving yet. Such
    a vehicle is let in (the ego keeps behind it from its crossing on) when it will be ahead of the
    ego, or beside it, at its crossing time; one clearly behind the ego then merges behind it.
    """
    ego = occ.ego
    abs_t = t0_s + occ.times
    ego_d = np.array([lateral.d_at(t, occ.corridor) for t in abs_t])
    ego_half_width = 0.5 * EGO_WIDTH_M
    upper = np.full(len(occ.times), np.inf)
    comfort = np.full(len(occ.times), np.inf)
    lower = np.full(len(occ.times), -np.inf)
    changers = composition.changers()
    crossings = crossings or {}
    follower_lane = lateral.to_lane if lateral.kind == "change" and lateral.to_lane != lateral.origin_lane else None
    intruding = abs_t >= lateral.move_start_t_s
    for tr in occ.tracks:
        t_cross = crossings.get(tr.vehicle_id)
        direction = changers.get(tr.vehicle_id, 0)
        o_lane, t_lane, in_o, in_t = occ.lanes_of(tr, direction, t_cross)
        # overlapping across: the ego's and the vehicle's sides closer than the clearance
        d_veh = occ.lateral_path(tr, direction, t_cross)
        occ_ego = np.abs(ego_d - d_veh) < ego_half_width + 0.5 * tr.width_m + LATERAL_CLEARANCE_M
        half = 0.5 * (tr.length_m + ego.length_m)
        lead = tr.s_m > ego.s_m
        if not lead and t_cross is not None:
            k = min(int(np.searchsorted(occ.times, t_cross)), len(occ.times) - 1)
            lead = occ.pos[tr.vehicle_id][k] > ego.s_m + max(ego.v_mps, 0.0) * occ.times[k] - half
        if occ.no_passing_on_the_right and tr.s_m > ego.s_m and max(tr.speed_mps, 0.0) >= NO_PASSING_MIN_SPEED_MPS:
            # no passing on the right: while it is to the left of the ego, the ego's centre stays
            # behind its centre (the safety row's headway term taken out at the ego's speed)
            left_of_ego = d_veh - ego_d >= ego_half_width + 0.5 * tr.width_m + LATERAL_CLEARANCE_M
            if left_of_ego.any():
                bound = occ.pos[tr.vehicle_id] + occ.t_safe_s * max(ego.v_mps, 0.0)
                upper = np.where(left_of_ego, np.minimum(upper, bound), upper)
        if lead:
            if occ_ego.any():
                bound = occ.pos[tr.vehicle_id] - half - occ.standstill_gap_m
                upper = np.where(occ_ego, np.minimum(upper, bound), upper)
                comfort = np.where(occ_ego, np.minimum(comfort, bound), comfort)
        elif follower_lane is not None:
            occ_f = intruding & ((in_o & (o_lane == follower_lane)) | (in_t & (t_lane == follower_lane)))
            if occ_f.any():
                bound = occ.pos[tr.vehicle_id] + half + FOLLOWER_HEADWAY_S * max(tr.speed_mps, 0.0)
                lower = np.where(occ_f, np.maximum(lower, bound), lower)
    return upper, comfort, lower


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


@settings(max_examples=100, deadline=None)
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
    slow = bounds_reference(occ, plan, comp, 10.0, crossings)
    for got, want, name in zip(fast, slow, ("upper", "comfort", "lower"), strict=True):
        np.testing.assert_array_equal(got, want, err_msg=name)
