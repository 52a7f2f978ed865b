"""Motif-based lane-change prediction, conditioned on the ego's alternatives, with scene compositions.

For every tracked vehicle and lane-change direction, *situation motifs* map context features to a
probability with smooth functions (logistic sigmoids ``sig(x) = 1 / (1 + exp(-x))``):

* **closing** (overtaking, to the left only: overtaking on the right is forbidden on German and
  most European motorways, and SUMO's drivers do not do it either): the vehicle is faster than its
  leader and will have to brake soon. ``t_brake`` is the time until its gap shrinks to the gap it
  wants behind the leader (``DESIRED_HEADWAY_S`` x leader speed + ``STANDSTILL_GAP_M``) at the
  current speed difference ``dv``:
  ``p = sig((dv - CLOSING_DV_MPS) / CLOSING_DV_WIDTH) * sig((CLOSING_T_BRAKE_S - t_brake) / CLOSING_T_WIDTH)``
* **merge-end** (optional, off by default like the paper's system): a vehicle on a lane that ends
  (the acceleration lane) near its end: ``p = sig((MERGE_T_END_S - t_end) / MERGE_T_WIDTH)`` with
  ``t_end`` the time to the lane end at the current speed.
* **lateral motion**: the vehicle already moves sideways towards the target lane:
  ``p = sig((vd * dir - LATERAL_SPEED_MPS) / LATERAL_WIDTH)``, except in the direction it has just
  come from another lane (within ``SETTLING_S``, while still moving): it is settling onto the
  centre of the lane it entered, not starting another change.

The intention motifs (closing, merge-end) are multiplied by the **gap acceptance** on the target
lane (front and rear time gaps, rear TTC), the lateral motif is not (a vehicle already moving has
accepted its gap). Motifs combine by noisy-OR; ``p_left + p_right <= 1`` and ``p_keep`` is the rest.

**Conditioning on the ego**: the gap features are evaluated with the ego placed in the lane its
alternative leads to (keep: its lane; left/right: the neighbouring lane), so an ego that moves
away opens the gap and raises P(cut-in | ego behaviour).

**Human injection** (:class:`Injections`) sets the injected direction to 1.0 for every alternative.
"""

from __future__ import annotations

import bisect
import itertools
import math
from dataclasses import dataclass, field
from typing import NamedTuple

from coop_sim.frames import Corridor
from coop_sim.perception import Track
from coop_sim.types import VehicleState

ALTERNATIVES = ("keep", "left", "right")
_DIR = {"keep": 0, "left": 1, "right": -1}

# --- closing motif. A driver who wants to keep his speed leaves the lane before he must brake:
# a lane change takes about 3 s (SUMO's and Toledo & Zohar 2007's typical duration) and the
# decision comes a few seconds before that, hence a 6 s horizon; 1.5 m/s below which a slower
# leader is not worth overtaking (drivers tolerate small speed differences).
CLOSING_DV_MPS = 1.5
CLOSING_DV_WIDTH = 0.5
CLOSING_T_BRAKE_S = 6.0
CLOSING_T_WIDTH = 1.5
#: Following gap a driver wants behind a leader: IDM-like time headway and standstill gap
#: (Treiber & Kesting, Traffic Flow Dynamics, 2013: T = 1.0-1.5 s, s0 = 2 m).
DESIRED_HEADWAY_S = 1.2
STANDSTILL_GAP_M = 2.0
# --- merge-end motif: vehicles on an acceleration lane merge in its last seconds.
MERGE_T_END_S = 6.0
MERGE_T_WIDTH = 1.0
# --- lateral motion: lane keeping wanders below about 0.2 m/s; a lane change of 3.5 m in 3 s moves
# at about 1.2 m/s.
LATERAL_SPEED_MPS = 0.5
LATERAL_WIDTH = 0.12
#: ... unless it crossed into its lane from that side within this time and has not yet stopped
#: moving sideways (it is settling onto the centre: a lateral move of 3 s is half done at the line).
SETTLING_S = 2.5
# --- gap acceptance. Critical gaps estimated for motorway lane changes are around 1 s for the
# lead gap and somewhat more for the lag gap (Toledo, Koutsopoulos & Ben-Akiva 2003; Ahmed 1999);
# the aggressive cut-ins this tool studies accept less, so the thresholds are permissive.
LEAD_GAP_S = 0.5
LAG_GAP_S = 0.6
GAP_WIDTH_S = 0.15
LAG_TTC_S = 3.0
LAG_TTC_WIDTH_S = 0.75


def sig(x: float) -> float:
    if x >= 0:
        return 1.0 / (1.0 + math.exp(-x))
    e = math.exp(x)
    return e / (1.0 + e)


@dataclass(frozen=True, slots=True, kw_only=True)
class PredictionConfig:
    merge_end_motif: bool = False
    display_threshold: float = 0.5
    """A lane change at or above this probability is shown (HMI arrow) and makes an injection redundant."""
    relevance_range_m: float = 150.0
    """Vehicles farther than this from the ego are not part of scene compositions."""
    max_composition_vehicles: int = 4
    max_compositions: int = 4
    min_change_probability: float = 0.05
    """Vehicles whose lane change is less likely than this are assumed to keep their lane."""
    injection_timeout_s: float = 10.0

    def __post_init__(self) -> None:
        if not 0.0 < self.display_threshold <= 1.0:
            raise ValueError(f"prediction.display_threshold must be in (0, 1] (got {self.display_threshold})")
        if self.max_compositions < 1 or self.max_composition_vehicles < 0:
            raise ValueError("prediction.max_compositions must be >= 1 and max_composition_vehicles >= 0")
        if not self.injection_timeout_s > 0:
            raise ValueError(f"prediction.injection_timeout_s must be > 0 (got {self.injection_timeout_s})")


class VehiclePrediction(NamedTuple):
    vehicle_id: str
    p_left: float
    p_right: float
    injected: bool = False

    @property
    def p_keep(self) -> float:
        return max(0.0, 1.0 - self.p_left - self.p_right)

    def p(self, behaviour: str) -> float:
        return self.p_left if behaviour == "left" else self.p_right if behaviour == "right" else self.p_keep


@dataclass(frozen=True, slots=True, kw_only=True)
class Composition:
    """A joint behaviour of the relevant vehicles (the others keep their lane) and its probability."""

    behaviours: tuple[tuple[str, str], ...]
    """(vehicle_id, "keep" | "left" | "right") of the relevant vehicles."""
    probability: float

    def changers(self) -> dict[str, int]:
        """vehicle_id -> direction (+1 left, -1 right) of the vehicles that change lanes."""
        return {vid: _DIR[b] for vid, b in self.behaviours if b != "keep"}


@dataclass(frozen=True, slots=True, kw_only=True)
class Prediction:
    t_s: float
    vehicles: dict[str, dict[str, VehiclePrediction]]
    """ego alternative -> vehicle_id -> prediction."""
    compositions: dict[str, tuple[Composition, ...]]
    """ego alternative -> the most likely compositions, probabilities summing to 1."""


class _Agent(NamedTuple):
    vid: str
    lane: int
    s: float
    length: float
    speed: float


# --------------------------------------------------------------------------- injections


@dataclass(slots=True)
class Injection:
    vehicle_id: str
    direction: int
    t_s: float
    origin_lane: int
    redundant: bool


@dataclass(slots=True)
class Injections:
    """Human-injected lane changes: P = 1 in the given direction until released."""

    active: dict[str, Injection] = field(default_factory=dict)

    def inject(self, vehicle_id: str, direction: int, t_s: float, origin_lane: int, redundant: bool) -> Injection:
        if direction not in (-1, 1):
            raise ValueError(f"direction must be +1 (left) or -1 (right), got {direction}")
        inj = Injection(vehicle_id, direction, t_s, origin_lane, redundant)
        self.active[vehicle_id] = inj
        return inj

    def cancel(self, vehicle_id: str) -> Injection | None:
        return self.active.pop(vehicle_id, None)

    def release_due(
        self, t_s: float, tracks: dict[str, Track], ego: VehicleState, corridor: Corridor, config: PredictionConfig
    ) -> list[tuple[Injection, str]]:
        """Injections that end now, with the reason: done, overtaken, irrelevant, gone, timeout."""
        out = []
        for vid, inj in list(self.active.items()):
            tr = tracks.get(vid)
            reason = None
            if tr is None:
                reason = "gone"
            elif tr.lane == inj.origin_lane + inj.direction:
                # crossed the line: the change is done (held longer, the injection would predict a
                # second change from the new lane)
                reason = "done"
            elif tr.lat_speed_mps * inj.direction < -LATERAL_SPEED_MPS:
                reason = "contradicted"
            elif tr.front_s_m < ego.s_m - 0.5 * ego.length_m:
                reason = "overtaken"
            elif abs(tr.s_m - ego.s_m) > config.relevance_range_m:
                reason = "irrelevant"
            elif t_s - inj.t_s >= config.injection_timeout_s:
                reason = "timeout"
            if reason is not None:
                del self.active[vid]
                out.append((inj, reason))
        return out


# --------------------------------------------------------------------------- the predictor


def _lanes(agents: list[_Agent]) -> dict[int, tuple[list[float], list[_Agent]]]:
    """Per lane: the agents sorted by s, and their s values (for bisection)."""
    by_lane: dict[int, list[_Agent]] = {}
    for a in agents:
        by_lane.setdefault(a.lane, []).append(a)
    out = {}
    for lane, items in by_lane.items():
        items.sort(key=lambda a: (a.s, a.vid))
        out[lane] = ([a.s for a in items], items)
    return out


def _around(lanes: dict[int, tuple[list[float], list[_Agent]]], lane: int, s: float, skip: str) -> tuple[_Agent | None, _Agent | None]:
    """The nearest agents ahead of (or level with) and behind ``s`` on ``lane``, ``skip`` excluded."""
    entry = lanes.get(lane)
    if entry is None:
        return None, None
    keys, items = entry
    i = bisect.bisect_left(keys, s)
    n = len(items)
    j = i
    while j < n and items[j].vid == skip:
        j += 1
    k = i - 1
    while k >= 0 and items[k].vid == skip:
        k -= 1
    return (items[j] if j < n else None), (items[k] if k >= 0 else None)


def _nearer(current: _Agent | None, candidate: _Agent, s: float, ahead: bool) -> _Agent | None:
    if ahead:
        return candidate if candidate.s >= s and (current is None or candidate.s < current.s) else current
    return candidate if candidate.s < s and (current is None or candidate.s > current.s) else current


def closing_probability(speed_mps: float, leader_speed_mps: float, gap_m: float) -> float:
    """Closing motif: faster than the leader, with ``t_brake`` to the desired gap within the horizon."""
    dv = speed_mps - leader_speed_mps
    if dv <= 0.0:
        return 0.0  # continuous: t_brake -> inf as dv -> 0+
    desired = DESIRED_HEADWAY_S * leader_speed_mps + STANDSTILL_GAP_M
    t_brake = max(gap_m - desired, 0.0) / dv
    return sig((dv - CLOSING_DV_MPS) / CLOSING_DV_WIDTH) * sig((CLOSING_T_BRAKE_S - t_brake) / CLOSING_T_WIDTH)


def gap_acceptance(speed_mps: float, s_m: float, length_m: float, front: _Agent | None, rear: _Agent | None) -> float:
    """Probability that the gap on the target lane between ``front`` and ``rear`` is acceptable."""
    p = 1.0
    if front is not None:
        gap = (front.s - 0.5 * front.length) - (s_m + 0.5 * length_m)
        if gap <= 0.0:
            return 0.0
        p *= sig((gap / max(speed_mps, 1.0) - LEAD_GAP_S) / GAP_WIDTH_S)
    if rear is not None:
        gap = (s_m - 0.5 * length_m) - (rear.s + 0.5 * rear.length)
        if gap <= 0.0:
            return 0.0
        p *= sig((gap / max(rear.speed, 1.0) - LAG_GAP_S) / GAP_WIDTH_S)
        closing = rear.speed - speed_mps
        if closing > 0.0:
            p *= sig((gap / closing - LAG_TTC_S) / LAG_TTC_WIDTH_S)
    return p


class Predictor:
    """Per controller tick: tracks + ego -> :class:`Prediction` (pure apart from the injections)."""

    def __init__(self, corridor: Corridor, config: PredictionConfig) -> None:
        self.corridor = corridor
        self.config = config
        self.injections = Injections()
        self._lane: dict[str, int] = {}
        self._entered: dict[str, tuple[int, float]] = {}
        """vehicle_id -> (direction it came from, time) of its last lane change."""

    def _settling_direction(self, tr: Track, t_s: float) -> int:
        """+1/-1 while the vehicle settles after entering its lane moving left/right, else 0."""
        last = self._lane.get(tr.vehicle_id)
        self._lane[tr.vehicle_id] = tr.lane
        if last is not None and last != tr.lane:
            self._entered[tr.vehicle_id] = (1 if tr.lane > last else -1, t_s)
        entry = self._entered.get(tr.vehicle_id)
        if entry is None:
            return 0
        direction, t_entry = entry
        if t_s - t_entry > SETTLING_S or tr.lat_speed_mps * direction < 0.2:
            del self._entered[tr.vehicle_id]
            return 0
        return direction

    def predict(self, t_s: float, ego: VehicleState, tracks: list[Track]) -> Prediction:
        """The prediction of this tick (call once per tick, in time order: it remembers lane entries)."""
        cfg = self.config
        corridor = self.corridor
        confirmed = [t for t in tracks if t.confirmed]
        lanes = _lanes([_Agent(t.vehicle_id, t.lane, t.s_m, t.length_m, t.speed_mps) for t in confirmed])
        ego_lane = corridor.lane_of_d(ego.d_m)
        ego_agents = {alt: _Agent("ego", ego_lane + _DIR[alt], ego.s_m, ego.length_m, ego.speed_mps) for alt in ALTERNATIVES}
        per_alt: dict[str, dict[str, VehiclePrediction]] = {alt: {} for alt in ALTERNATIVES}
        for tr in confirmed:
            inj = self.injections.active.get(tr.vehicle_id)
            if inj is not None:
                forced = VehiclePrediction(tr.vehicle_id, 1.0 if inj.direction == 1 else 0.0, 1.0 if inj.direction == -1 else 0.0, True)
                for alt in ALTERNATIVES:
                    per_alt[alt][tr.vehicle_id] = forced
                continue
            # a vehicle that has just crossed into this lane keeps moving the same way while it settles
            # onto the lane centre: that is the end of its change, not a new one
            settling = self._settling_direction(tr, t_s)
            lat_left = 0.0 if settling == 1 else sig((tr.lat_speed_mps - LATERAL_SPEED_MPS) / LATERAL_WIDTH)
            lat_right = 0.0 if settling == -1 else sig((-tr.lat_speed_mps - LATERAL_SPEED_MPS) / LATERAL_WIDTH)
            leader, _ = _around(lanes, tr.lane, tr.s_m, tr.vehicle_id)
            left_lane, right_lane = tr.lane + 1, tr.lane - 1
            left = _around(lanes, left_lane, tr.s_m, tr.vehicle_id) if left_lane < corridor.main_lanes else None
            right = _around(lanes, right_lane, tr.s_m, tr.vehicle_id) if right_lane >= 0 else None
            end = corridor.lane_end_s_m.get(tr.lane, math.inf)
            merge = 0.0
            if cfg.merge_end_motif and end < corridor.length_m - 1.0:
                merge = sig((MERGE_T_END_S - (end - tr.front_s_m) / max(tr.speed_mps, 1.0)) / MERGE_T_WIDTH)
            done: dict[tuple[object, ...], VehiclePrediction] = {}
            for alt in ALTERNATIVES:
                e = ego_agents[alt]
                lead = _nearer(leader, e, tr.s_m, True) if e.lane == tr.lane else leader
                lf = left
                if lf is not None and e.lane == left_lane:
                    lf = (_nearer(lf[0], e, tr.s_m, True), _nearer(lf[1], e, tr.s_m, False))
                rg = right
                if rg is not None and e.lane == right_lane:
                    rg = (_nearer(rg[0], e, tr.s_m, True), _nearer(rg[1], e, tr.s_m, False))
                key = (lead, lf, rg)
                pred = done.get(key)
                if pred is None:
                    pred = done[key] = self._vehicle(tr, lead, lf, rg, merge, lat_left, lat_right)
                per_alt[alt][tr.vehicle_id] = pred
        near = {t.vehicle_id for t in confirmed if abs(t.s_m - ego.s_m) <= cfg.relevance_range_m}
        compositions = {alt: self._compositions(per_alt[alt], near) for alt in ALTERNATIVES}
        return Prediction(t_s=t_s, vehicles=per_alt, compositions=compositions)

    @staticmethod
    def _vehicle(
        tr: Track,
        lead: _Agent | None,
        left: tuple[_Agent | None, _Agent | None] | None,
        right: tuple[_Agent | None, _Agent | None] | None,
        merge: float,
        lat_left: float,
        lat_right: float,
    ) -> VehiclePrediction:
        """The motifs of one vehicle given its neighbours (``left``/``right``: front and rear on that
        lane, None where there is no lane)."""
        intent = merge
        if lead is not None:
            gap = (lead.s - 0.5 * lead.length) - tr.front_s_m
            intent = 1.0 - (1.0 - intent) * (1.0 - closing_probability(tr.speed_mps, lead.speed, gap))
        p_left = 0.0
        if left is not None:
            p_gap = gap_acceptance(tr.speed_mps, tr.s_m, tr.length_m, left[0], left[1]) if intent > 0.0 else 0.0
            p_left = 1.0 - (1.0 - intent * p_gap) * (1.0 - lat_left)
        # no intention motif to the right (overtaking on the right is not allowed); only motion
        p_right = lat_right if right is not None else 0.0
        total = p_left + p_right
        if total > 1.0:
            p_left, p_right = p_left / total, p_right / total
        return VehiclePrediction(tr.vehicle_id, p_left, p_right)

    def _compositions(self, preds: dict[str, VehiclePrediction], near: set[str]) -> tuple[Composition, ...]:
        cfg = self.config
        relevant = sorted(
            (p for vid, p in preds.items() if vid in near and p.p_left + p.p_right >= cfg.min_change_probability),
            key=lambda p: (-(p.p_left + p.p_right), p.vehicle_id),
        )[: cfg.max_composition_vehicles]
        if not relevant:
            return (Composition(behaviours=(), probability=1.0),)
        options = [[(p.vehicle_id, b, p.p(b)) for b in ALTERNATIVES if p.p(b) > 0.0] for p in relevant]
        joint = []
        for combo in itertools.product(*options):
            prob = math.prod(c[2] for c in combo)
            joint.append((prob, tuple((c[0], c[1]) for c in combo)))
        joint.sort(key=lambda item: (-item[0], item[1]))
        kept = joint[: cfg.max_compositions]
        total = sum(p for p, _ in kept)
        return tuple(Composition(behaviours=b, probability=p / total) for p, b in kept)
