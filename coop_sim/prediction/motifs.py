"""Situation motifs: context features of one vehicle -> the probability of its lane change.

Pure functions with their constants (each with its source); the predictor
(:mod:`coop_sim.prediction.predictor`) combines them per vehicle and ego alternative.
"""

from __future__ import annotations

import bisect
import math
from typing import NamedTuple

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
#: ... and it has settled once its lateral speed is below this: 0.1 m/s leaves the lateral motif at
#: about 3 % (below ``min_change_probability``); at 0.2 m/s a residual settling drift still gave 8 %.
SETTLED_LAT_SPEED_MPS = 0.1
# --- gap acceptance. Critical gaps estimated for motorway lane changes are around 1 s for the
# lead gap and somewhat more for the lag gap (Toledo, Koutsopoulos & Ben-Akiva 2003; Ahmed 1999);
# the aggressive cut-ins this tool studies accept less, so the thresholds are permissive.
LEAD_GAP_S = 0.5
LAG_GAP_S = 0.6
GAP_WIDTH_S = 0.15
LAG_TTC_S = 3.0
LAG_TTC_WIDTH_S = 0.75


def sig(x: float) -> float:
    """The logistic function 1 / (1 + exp(-x)), without overflow."""
    if x >= 0:
        return 1.0 / (1.0 + math.exp(-x))
    e = math.exp(x)
    return e / (1.0 + e)


class Agent(NamedTuple):
    vid: str
    lane: int
    s: float
    length: float
    speed: float


def lanes_of(agents: list[Agent]) -> dict[int, tuple[list[float], list[Agent]]]:
    """Per lane: the agents sorted by s, and their s values (for bisection)."""
    by_lane: dict[int, list[Agent]] = {}
    for a in agents:
        by_lane.setdefault(a.lane, []).append(a)
    out = {}
    for lane, items in by_lane.items():
        items.sort(key=lambda a: (a.s, a.vid))
        out[lane] = ([a.s for a in items], items)
    return out


def around(lanes: dict[int, tuple[list[float], list[Agent]]], lane: int, s: float, skip: str) -> tuple[Agent | None, Agent | None]:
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


def nearer(current: Agent | None, candidate: Agent, s: float, ahead: bool) -> Agent | None:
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


def gap_acceptance(speed_mps: float, s_m: float, length_m: float, front: Agent | None, rear: Agent | None) -> float:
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
