"""Where the other vehicles will be: predicted positions and lane occupancy over the horizon, and
the bounds they put on the ego's position for one lateral plan and scene composition."""

from __future__ import annotations

import math

import numpy as np

from coop_sim.perception.tracker import Track
from coop_sim.planning.inputs import EgoState
from coop_sim.planning.lateral import LateralPlan
from coop_sim.prediction.predictor import Composition
from coop_sim.world.road import Corridor

#: A vehicle changing lanes occupies both lanes from this long before to this long after it
#: crosses the line (half of a 3 s lateral move, conservatively rounded up).
OCCUPY_BOTH_S = 0.8
#: Predicted lateral move of another vehicle that has not started yet (SUMO's lane-change duration).
OTHER_LANE_CHANGE_S = 3.0
#: Time headway the target-lane follower needs behind the ego when the ego moves in front of it.
FOLLOWER_HEADWAY_S = 0.6
#: Other vehicles are predicted with their estimated acceleration for this long, then at constant
#: speed (a constant-acceleration model is only good for a short time; a car braking behind a truck
#: keeps braking for a while, one accelerating away keeps going).
CONSTANT_ACCEL_S = 2.0


def predict_positions(s_m: float, v_mps: float, a_mps2: float, times: np.ndarray) -> np.ndarray:
    """Constant acceleration for ``CONSTANT_ACCEL_S`` (never reversing), constant speed after."""
    v = max(v_mps, 0.0)
    t_a = CONSTANT_ACCEL_S if a_mps2 >= 0.0 else min(CONSTANT_ACCEL_S, v / -a_mps2 if a_mps2 < 0 else CONSTANT_ACCEL_S)
    ta = np.minimum(times, t_a)
    v_after = v + a_mps2 * t_a
    return s_m + v * ta + 0.5 * a_mps2 * ta * ta + v_after * (times - ta)


class Occupancy:
    """Predicted positions and lane occupancy of the tracked vehicles over the horizon's knots."""

    def __init__(self, t0_s: float, ego: EgoState, tracks: list[Track], times: np.ndarray, corridor: Corridor) -> None:
        self.times = times[1:]  # knots 1..N, relative
        self.corridor = corridor
        self.ego = ego
        self.tracks = [t for t in tracks if t.confirmed and not math.isnan(t.s_m)]
        self.pos = {t.vehicle_id: predict_positions(t.s_m, t.speed_mps, t.accel_mps2, self.times) for t in self.tracks}
        self.by_id = {t.vehicle_id: t for t in self.tracks}
        self._cache: dict[tuple[str, int], tuple[int, int, np.ndarray, np.ndarray]] = {}

    def lanes_of(self, tr: Track, direction: int) -> tuple[int, int, np.ndarray, np.ndarray]:
        """(origin lane, target lane, mask in origin, mask in target) over the knots."""
        key = (tr.vehicle_id, direction)
        hit = self._cache.get(key)
        if hit is not None:
            return hit
        lane = tr.lane
        if direction == 0:
            ones = np.ones(len(self.times), dtype=bool)
            out = (lane, lane, ones, ones)
        else:
            target = lane + direction
            line_d = self.corridor.lane_centre_d(lane) + 0.5 * direction * self.corridor.lane_width_m
            lat = tr.lat_speed_mps * direction
            if lat > 0.3:  # already moving: time to the line at the current lateral speed
                t_cross = max((line_d - tr.d_m) * direction, 0.0) / lat
            else:
                t_cross = 0.5 * OTHER_LANE_CHANGE_S
            out = (lane, target, self.times < t_cross + OCCUPY_BOTH_S, self.times >= t_cross - OCCUPY_BOTH_S)
        self._cache[key] = out
        return out

    def bounds(self, lateral: LateralPlan, composition: Composition, t0_s: float) -> tuple[np.ndarray, np.ndarray]:
        """Leader (upper) and follower (lower) bounds on the ego's centre at knots 1..N."""
        ego = self.ego
        abs_t = t0_s + self.times
        ego_lane = np.array([lateral.lane_at(t) for t in abs_t])
        upper = np.full(len(self.times), np.inf)
        lower = np.full(len(self.times), -np.inf)
        changers = composition.changers()
        follower_lane = lateral.to_lane if lateral.kind == "change" and lateral.to_lane != lateral.origin_lane else None
        intruding = abs_t >= lateral.move_start_t_s
        for tr in self.tracks:
            o_lane, t_lane, in_o, in_t = self.lanes_of(tr, changers.get(tr.vehicle_id, 0))
            occ_ego = (in_o & (ego_lane == o_lane)) | (in_t & (ego_lane == t_lane))
            half = 0.5 * (tr.length_m + ego.length_m)
            if tr.s_m > ego.s_m:
                if occ_ego.any():
                    bound = self.pos[tr.vehicle_id] - half
                    upper = np.where(occ_ego, np.minimum(upper, bound), upper)
            elif follower_lane is not None:
                occ_f = intruding & ((in_o & (o_lane == follower_lane)) | (in_t & (t_lane == follower_lane)))
                if occ_f.any():
                    bound = self.pos[tr.vehicle_id] + half + FOLLOWER_HEADWAY_S * max(tr.speed_mps, 0.0)
                    lower = np.where(occ_f, np.maximum(lower, bound), lower)
        return upper, lower
