"""Where the other vehicles will be: predicted positions and lane occupancy over the horizon, and
the bounds they put on the ego's position for one lateral plan and scene composition."""

from __future__ import annotations

import math

import numpy as np

from coop_sim.perception.tracker import Track
from coop_sim.planning.inputs import EgoState
from coop_sim.planning.lateral import LateralPlan
from coop_sim.prediction.motifs import LANE_CHANGE_S, MOVING_LAT_SPEED_MPS, CrossingWindow
from coop_sim.prediction.predictor import Composition
from coop_sim.world.road import Corridor

#: A vehicle changing lanes occupies both lanes from this long before to this long after it
#: crosses the line (half of a 3 s lateral move, conservatively rounded up).
OCCUPY_BOTH_S = 0.8
#: Time headway the target-lane follower needs behind the ego when the ego moves in front of it.
FOLLOWER_HEADWAY_S = 0.6
#: Other vehicles are predicted with their estimated acceleration decaying with this time constant
#: (a momentary braking blip is not held for seconds; a car braking behind a truck still loses
#: ``a * ACCEL_DECAY_S`` of speed), bounded to ``PREDICTED_ACCEL_MPS2``, never reversing.
ACCEL_DECAY_S = 1.5
PREDICTED_ACCEL_MPS2 = (-6.0, 3.0)


def predict_positions(s_m: np.ndarray, v_mps: np.ndarray, a_mps2: np.ndarray, times: np.ndarray) -> np.ndarray:
    """Positions (vehicles x ``times``) with each vehicle's acceleration decaying as
    ``a exp(-t / ACCEL_DECAY_S)`` (bounded), never reversing: a stopping vehicle stays where it stops."""
    v = np.maximum(np.asarray(v_mps, dtype=float), 0.0)[:, None]
    a = np.clip(np.asarray(a_mps2, dtype=float), *PREDICTED_ACCEL_MPS2)[:, None]
    s = np.asarray(s_m, dtype=float)[:, None]
    tau = ACCEL_DECAY_S
    t = np.broadcast_to(times, (len(s), len(times)))
    stops = (a < 0.0) & (v + a * tau < 0.0)  # stops at t_stop, where v + a tau (1 - exp(-t/tau)) = 0
    if stops.any():
        with np.errstate(divide="ignore", invalid="ignore"):
            t_stop = np.where(stops, -tau * np.log(1.0 + v / np.where(stops, a * tau, -1.0)), np.inf)
        t = np.minimum(t, t_stop)
    return s + v * t + a * tau * (t - tau * (1.0 - np.exp(-t / tau)))


#: The gap a predicted follower keeps behind its leader: the closing motif's desired headway and
#: standstill gap (Treiber & Kesting 2013: T = 1.0-1.5 s, s0 = 2 m).
FOLLOW_HEADWAY_S = 1.2
FOLLOW_STANDSTILL_M = 2.0
#: The ego's width (m) for the lateral overlap (``sumo_nets/vtypes.add.xml``: 1.9 m).
EGO_WIDTH_M = 1.9
#: Crossing times a predicted change not begun yet is planned for: spread evenly over its crossing
#: window (the prediction's, within the horizon), from the earliest to the latest. Three: the
#: earliest (what the executed interval must hedge), the latest, and one between them, so a
#: window's middle is not left out; each one more is another copy of the QP per branch.
WINDOW_BRANCHES = 3
#: The deceleration (m/s^2) the ego eases off at to let a vehicle beside it in: its window opens
#: once that has made room. The comfortable deceleration of ordinary highway driving (the IDM's
#: comfortable deceleration b = 1.5 m/s^2 for highways, Treiber & Kesting, Traffic Flow Dynamics,
#: 2013), so the earliest crossing asks no more of the ego than easing off.
LET_IN_DECEL_MPS2 = 1.5
#: The keep-right rule's exception (German StVO section 7 (2a)): where the traffic on the left
#: moves slower than 60 km/h, passing it on the right is allowed. A vehicle ahead to the ego's
#: left slower than this does not hold the ego back (a broken-down car, a queue).
NO_PASSING_MIN_SPEED_MPS = 60.0 / 3.6
#: Lateral clearance (m) between the ego's side and another vehicle's below which the two overlap
#: (they occupy the same stretch of road across): the ego must keep behind a leader it overlaps.
LATERAL_CLEARANCE_M = 0.5


def _smoothstep(tau: np.ndarray) -> np.ndarray:
    t = np.clip(tau, 0.0, 1.0)
    return t * t * t * (10.0 - 15.0 * t + 6.0 * t * t)


class Occupancy:
    """Predicted positions and lane occupancy of the tracked vehicles over the horizon's knots."""

    def __init__(
        self,
        t0_s: float,
        ego: EgoState,
        tracks: list[Track],
        times: np.ndarray,
        corridor: Corridor,
        standstill_gap_m: float = 0.0,
        *,
        no_passing_on_the_right: bool = False,
        t_safe_s: float = 0.0,
    ) -> None:
        """``no_passing_on_the_right``: a vehicle ahead in a lane to the ego's left bounds the ego too
        (it may draw level, not pass: keep-right rules as on European motorways); ``t_safe_s``: the
        QP's safety time headway, taken out of that bound."""
        self.times = times[1:]  # knots 1..N, relative
        self.corridor = corridor
        self.ego = ego
        self.standstill_gap_m = standstill_gap_m
        self.no_passing_on_the_right = no_passing_on_the_right
        self.t_safe_s = t_safe_s
        # every track counts, confirmed or not: the first measurement of a stopped car is reason to
        # brake (the prediction's compositions use confirmed tracks only)
        self.tracks = [t for t in tracks if math.isfinite(t.s_m) and math.isfinite(t.speed_mps)]
        tr = self.tracks
        self._s0 = np.array([t.s_m for t in tr])
        self._length = np.array([t.length_m for t in tr])
        speed = np.array([t.speed_mps for t in tr])
        self._pos = predict_positions(self._s0, speed, np.array([t.accel_mps2 for t in tr]), self.times)
        self._follow_leaders(self._pos, speed)
        self.pos = {t.vehicle_id: self._pos[i] for i, t in enumerate(tr)}
        self.by_id = {t.vehicle_id: t for t in tr}
        self._cache: dict[tuple[str, int, float | None], tuple[int, int, np.ndarray, np.ndarray]] = {}
        self._ego_d_cache: dict[tuple[LateralPlan, float], np.ndarray] = {}
        self._arrays(speed)

    def _follow_leaders(self, pos: np.ndarray, speed: np.ndarray) -> None:
        """A vehicle cannot drive through the one ahead of it in its lane: its predicted positions
        (rows of ``pos``, changed in place) are capped at its leader's, less the gap a driver keeps
        (``FOLLOW_HEADWAY_S`` at the leader's speed and a standstill gap, or the gap it has if that is
        less), front to back so a queue slows as one. A car closing on a slow truck is so predicted
        to slow to the truck's speed (and, if it cuts in, to be that slow: the cautious assumption for
        the ego). Every lane at once, one place in the queues at a time."""
        by_lane: dict[int, list[int]] = {}
        for i, t in enumerate(self.tracks):
            by_lane.setdefault(t.lane, []).append(i)
        queues = [sorted(rows, key=lambda i: -self.tracks[i].s_m) for rows in by_lane.values()]
        if not queues:
            return
        s, length = self._s0, self._length
        for place in range(1, max(len(q) for q in queues)):
            lead = np.array([q[place - 1] for q in queues if len(q) > place])
            tr = np.array([q[place] for q in queues if len(q) > place])
            half = 0.5 * (length[lead] + length[tr])
            desired = FOLLOW_STANDSTILL_M + FOLLOW_HEADWAY_S * np.maximum(speed[lead], 0.0)
            # one already closer than it would like keeps its gap (it follows, it does not stop)
            keep = np.minimum(desired, np.maximum(s[lead] - s[tr] - half, FOLLOW_STANDSTILL_M))
            capped = np.minimum(pos[tr], pos[lead] - half[:, None] - keep[:, None])
            # never backwards: a vehicle already too close holds its place rather than reversing
            pos[tr] = np.maximum.accumulate(np.maximum(capped, s[tr][:, None]), axis=1)

    def moving_towards(self, tr: Track, direction: int) -> bool:
        return tr.lat_speed_mps * direction > MOVING_LAT_SPEED_MPS

    def crossing_times(self, tr: Track, window: CrossingWindow) -> tuple[float, ...]:
        """Crossing times (relative) to plan for a predicted change of ``tr`` not begun yet, from its
        crossing window (the prediction's, whoever predicted it) within the horizon:
        ``WINDOW_BRANCHES`` of them from the earliest (for a vehicle beside the ego, not before there
        is room for it) to the latest."""
        early = max(window.earliest_s, self._gap_opens_s(tr))
        late = max(min(window.latest_s, float(self.times[-1])), early)
        if late - early < 1e-6:
            return (early,)
        return tuple(float(t) for t in np.linspace(early, late, WINDOW_BRANCHES))

    def _gap_opens_s(self, tr: Track) -> float:
        """When a vehicle beside (or not far enough ahead of) the ego can first be in front of it:
        the gap its crossing needs (half the lengths, the standstill gap and the safety headway),
        opened by the two speeds and the ego easing off at ``LET_IN_DECEL_MPS2``. A vehicle beside
        the ego cannot cut in now: it crosses once there is room."""
        ego = self.ego
        v = max(ego.v_mps, 0.0)
        gap0 = (tr.s_m - 0.5 * tr.length_m) - (ego.s_m + 0.5 * ego.length_m)
        needed = self.standstill_gap_m + self.t_safe_s * v
        if gap0 >= needed:
            return 0.0
        dv = tr.speed_mps - v
        a = LET_IN_DECEL_MPS2
        # needed - gap0 = dv t + a t^2 / 2, the positive root
        deficit = needed - gap0
        return float((-dv + math.sqrt(dv * dv + 2.0 * a * deficit)) / a)

    def lanes_of(self, tr: Track, direction: int, t_cross_s: float | None = None) -> tuple[int, int, np.ndarray, np.ndarray]:
        """(origin lane, target lane, mask in origin, mask in target) over the knots; ``t_cross_s``
        (relative) overrides the predicted crossing time of a vehicle not moving yet."""
        key = (tr.vehicle_id, direction, t_cross_s)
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
            if lat > MOVING_LAT_SPEED_MPS:  # already moving: time to the line at the current lateral speed
                t_cross = max((line_d - tr.d_m) * direction, 0.0) / lat
            elif t_cross_s is not None:
                t_cross = t_cross_s
            else:
                t_cross = 0.5 * LANE_CHANGE_S
            out = (lane, target, self.times < t_cross + OCCUPY_BOTH_S, self.times >= t_cross - OCCUPY_BOTH_S)
        self._cache[key] = out
        return out

    def lateral_path(self, tr: Track, direction: int, t_cross_s: float | None = None) -> np.ndarray:
        """The vehicle's predicted lateral position ``d`` at knots 1..N: where it is for a vehicle
        keeping its lane; for a changer already moving, at its lateral speed until the target lane's
        centre; for one not moving yet, a lateral move of ``LANE_CHANGE_S`` centred on its
        crossing time (``t_cross_s``, default: starting now)."""
        if direction == 0:
            return np.full(len(self.times), tr.d_m)
        target_d = self.corridor.lane_centre_d(tr.lane + direction)
        lat = tr.lat_speed_mps * direction
        if lat > MOVING_LAT_SPEED_MPS:
            return tr.d_m + direction * np.minimum(lat * self.times, abs(target_d - tr.d_m))
        t_cross = 0.5 * LANE_CHANGE_S if t_cross_s is None else t_cross_s
        start = t_cross - 0.5 * LANE_CHANGE_S
        return tr.d_m + (target_d - tr.d_m) * _smoothstep((self.times - start) / LANE_CHANGE_S)

    def _arrays(self, speed: np.ndarray) -> None:
        """The rest of the tracks as arrays (one row each), for :meth:`bounds`."""
        tr = self.tracks
        n = len(self.times)
        self._d0 = np.array([t.d_m for t in tr])
        self._width = np.array([t.width_m for t in tr])
        self._half = 0.5 * (self._length + self.ego.length_m)
        self._speed = np.maximum(speed, 0.0)
        self._lane = np.array([t.lane for t in tr], dtype=int)
        self._row = {t.vehicle_id: i for i, t in enumerate(tr)}
        # what every call of bounds() needs, whatever the lateral plan and composition
        v_ego = max(self.ego.v_mps, 0.0)
        self._ahead = self._s0 > self.ego.s_m
        self._d_rows = np.repeat(self._d0[:, None], n, axis=1)
        self._reach = 0.5 * EGO_WIDTH_M + 0.5 * self._width[:, None] + LATERAL_CLEARANCE_M
        self._leader_bound = self._pos - self._half[:, None] - self.standstill_gap_m
        self._no_passing_bound = self._pos + self.t_safe_s * v_ego
        self._follower_bound = self._pos + self._half[:, None] + FOLLOWER_HEADWAY_S * self._speed[:, None]

    def _ego_d(self, lateral: LateralPlan, abs_t: np.ndarray) -> np.ndarray:
        """The ego's lateral position at the knots for a lateral plan (the same for each of its compositions)."""
        key = (lateral, float(abs_t[0]))
        hit = self._ego_d_cache.get(key)
        if hit is None:
            hit = self._ego_d_cache[key] = lateral.d_along(abs_t, self.corridor)
        return hit

    def bounds(
        self, lateral: LateralPlan, composition: Composition, t0_s: float, crossings: dict[str, float] | None = None
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Leader (upper: safety, and comfort) and follower (lower) bounds on the ego's centre at knots 1..N.

        ``crossings``: vehicle id -> crossing time (relative) of changers not moving yet (a time of
        their crossing window). Such a vehicle is let in (the ego keeps behind it from its crossing on)
        when it will be ahead of the ego, or beside it, at its crossing time; one clearly behind the
        ego then merges behind it. Every branch is costed as any future is: a vehicle in the ego's
        lane in it is a leader there, with the safety and the comfort rows, however it got there (the
        uncertainty is in the branches' weights, not in which rows apply). Every vehicle at once
        (arrays of vehicles x knots); the unit tests check it against the rules applied one vehicle
        at a time.
        """
        ego = self.ego
        n_knots = len(self.times)
        upper = np.full(n_knots, np.inf)
        comfort = np.full(n_knots, np.inf)
        lower = np.full(n_knots, -np.inf)
        if not self.tracks:
            return upper, comfort, lower
        abs_t = t0_s + self.times
        ego_d = self._ego_d(lateral, abs_t)
        crossings = crossings or {}
        follower_lane = lateral.to_lane if lateral.kind == "change" and lateral.to_lane != lateral.origin_lane else None
        n = len(self.tracks)
        changers = [(i, vid, d) for vid, d in composition.changers().items() if (i := self._row.get(vid)) is not None]
        d_veh = self._d_rows.copy() if changers else self._d_rows
        o_lane, t_lane = self._lane.copy(), self._lane.copy()
        in_o = np.ones((n, n_knots), dtype=bool)
        in_t = np.ones((n, n_knots), dtype=bool)
        lead = self._ahead.copy()
        for i, vid, direction in changers:
            tr = self.tracks[i]
            t_cross = crossings.get(vid)
            o_lane[i], t_lane[i], in_o[i], in_t[i] = self.lanes_of(tr, direction, t_cross)
            d_veh[i] = self.lateral_path(tr, direction, t_cross)
        for vid, t_cross in crossings.items():
            i = self._row.get(vid)
            if i is None:
                continue
            if not lead[i]:
                k = min(int(np.searchsorted(self.times, t_cross)), n_knots - 1)
                lead[i] = self._pos[i, k] > ego.s_m + max(ego.v_mps, 0.0) * self.times[k] - self._half[i]
        reach = self._reach
        occ_ego = np.abs(ego_d[None, :] - d_veh) < reach
        if self.no_passing_on_the_right:
            # no passing on the right: while it is to the left of the ego, the ego's centre stays
            # behind its centre (the safety row's headway term taken out at the ego's speed)
            left_of_ego = (d_veh - ego_d[None, :] >= reach) & (self._ahead & (self._speed >= NO_PASSING_MIN_SPEED_MPS))[:, None]
            upper = np.minimum(upper, np.where(left_of_ego, self._no_passing_bound, np.inf).min(axis=0))
        lead_k = np.repeat(lead[:, None], n_knots, axis=1)
        if lateral.profile is not None:
            # an optimised profile moves the ego next to vehicles over seconds: a vehicle that will
            # be ahead of the ego (at its present speed) is a leader from then on, so a car passing
            # the ego in the target lane is one once it is ahead, not a follower for ever; one ahead
            # now stays one (the plan never counts on overrunning it)
            ahead_k = np.logical_or.accumulate(self._pos > (ego.s_m + max(ego.v_mps, 0.0) * self.times)[None, :], axis=1)
            lead_k |= ahead_k
        leading = occ_ego & lead_k
        bound = self._leader_bound
        upper = np.minimum(upper, np.where(leading, bound, np.inf).min(axis=0))
        comfort = np.minimum(comfort, np.where(leading, bound, np.inf).min(axis=0))
        if follower_lane is not None and lateral.profile is not None:
            # an optimised lateral profile: a vehicle behind bounds the ego while their bodies
            # overlap sideways on the plans, one the ego moves next to (not one behind it in its lane now)
            beside_now = np.abs(ego.d_m - self._d0) < reach[:, 0]
            occ_f = ~lead_k & occ_ego & ~beside_now[:, None]
            lower = np.maximum(lower, np.where(occ_f, self._follower_bound, -np.inf).max(axis=0))
        elif follower_lane is not None:
            intruding = abs_t >= lateral.move_start_t_s
            occ_f = (
                ~lead[:, None]
                & intruding[None, :]
                & ((in_o & (o_lane == follower_lane)[:, None]) | (in_t & (t_lane == follower_lane)[:, None]))
            )
            lower = np.maximum(lower, np.where(occ_f, self._follower_bound, -np.inf).max(axis=0))
        return upper, comfort, lower

    def _vehicle_d(self, composition: Composition, crossings: dict[str, float]) -> np.ndarray:
        """Every vehicle's predicted lateral position at the knots (vehicles x knots) in a
        composition: where it is, or along its predicted change."""
        d_veh = self._d_rows
        for vid, direction in composition.changers().items():
            i = self._row.get(vid)
            if i is None:
                continue
            if d_veh is self._d_rows:
                d_veh = self._d_rows.copy()
            d_veh[i] = self.lateral_path(self.tracks[i], direction, crossings.get(vid))
        return d_veh

    def lateral_bounds(
        self,
        composition: Composition,
        crossings: dict[str, float] | None,
        s_ego_m: np.ndarray,
        v_ego_mps: np.ndarray,
        tolerance_m: float = 0.0,
        towards: int = 0,
    ) -> tuple[np.ndarray, np.ndarray]:
        """(lower, upper) bounds on the ego's lateral position at knots 1..N for a longitudinal plan
        (its positions and speeds at the knots): the joint planner's lateral half of the bounds
        :meth:`bounds` gives the longitudinal one.

        A vehicle bounds the ego sideways at a knot where the ego would be too close to it
        longitudinally: within the safety gap behind it (the leader row's standstill gap and safety
        headway, :meth:`bounds`) or within the follower gap ahead of it (``FOLLOWER_HEADWAY_S``),
        each less ``tolerance_m`` (a plan on its longitudinal bound is clear). The ego then stays on
        its side of the vehicle: its body ``LATERAL_CLEARANCE_M`` clear of the vehicle's, and, for a
        vehicle on the side the ego moves ``towards`` (+1 left, -1 right), its centre no nearer the
        vehicle's lane than the centre of the lane next to it (a lane change waits at the lane's
        centre, it does not edge towards a car beside it). Which side is where the two are now; a vehicle
        the ego overlaps sideways now is the longitudinal bounds' (a leader, or a follower), not
        this one's."""
        n_knots = len(self.times)
        lo = np.full(n_knots, -np.inf)
        hi = np.full(n_knots, np.inf)
        if not self.tracks:
            return lo, hi
        d_veh = self._vehicle_d(composition, crossings or {})
        clear_behind = s_ego_m[None, :] + self.t_safe_s * np.maximum(v_ego_mps, 0.0)[None, :] <= self._leader_bound + tolerance_m
        clear_ahead = s_ego_m[None, :] >= self._follower_bound - tolerance_m
        close = ~(clear_behind | clear_ahead)
        reach = self._reach
        d0 = self.ego.d_m
        left = (self._d0 - d0 >= reach[:, 0])[:, None] & close
        right = (d0 - self._d0 >= reach[:, 0])[:, None] & close
        w = self.corridor.lane_width_m
        lane_d = np.round(d_veh / w) * w  # the centre of the lane each vehicle is in at each knot
        upper = np.minimum(d_veh - reach, lane_d - w) if towards > 0 else d_veh - reach
        lower = np.maximum(d_veh + reach, lane_d + w) if towards < 0 else d_veh + reach
        hi = np.where(left, upper, np.inf).min(axis=0)
        lo = np.where(right, lower, -np.inf).max(axis=0)
        return lo, hi
