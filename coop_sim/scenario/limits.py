"""What SUMO enforces of each vehicle type, checked on a resolved scenario before SUMO starts.

The limits are read from the vehicle types SUMO is given (``sumo_nets/vtypes.add.xml``, read here
with the standard library: the scenario layer sits below the SUMO adapters). Each check says what
SUMO would do with the value, which field to change and to what:

- a vehicle inserted faster than its type's ``maxSpeed``: SUMO refuses the insertion ("departure
  speed too high", an exception in the middle of the run);
- a desired speed above it: SUMO would quietly lift the type's limit for that vehicle (a truck
  whose type is limited to 25 m/s driving 30);
- a vehicle longer than the room its lane has where it is placed: its front or rear off the road;
- a scripted vehicle (no lane changes of its own) placed so close behind a slower one that even its
  type's ``emergencyDecel``, the most SUMO lets it brake, cannot stop it: a collision at the start
  that the scenario did not ask for.
"""

from __future__ import annotations

import functools
import xml.etree.ElementTree as ET
from dataclasses import dataclass
from pathlib import Path

from coop_sim.contracts.errors import ScenarioError
from coop_sim.scenario.model import ActorSpec, EgoSpec, ManoeuvreSpec
from coop_sim.scenario.networks import VTYPES_FILE, NetworkInfo

#: SUMO's default ``maxSpeed`` (m/s) of the vehicle classes a type may leave it to (SUMO's vehicle
#: type documentation, "Abstract Vehicle Class" defaults; a test compares them with libsumo).
VCLASS_MAX_SPEED_MPS: dict[str, float] = {"passenger": 200 / 3.6, "delivery": 200 / 3.6, "truck": 130 / 3.6}


@dataclass(frozen=True, slots=True, kw_only=True)
class VehicleLimits:
    """One ``<vType>``'s limits, SI units."""

    vtype: str
    length_m: float
    max_speed_mps: float
    emergency_decel_mps2: float
    decel_mps2: float = 4.5
    """The braking its car-following model plans with (``decel``; SUMO's default 4.5)."""
    tau_s: float = 1.0
    """Its car-following model's time headway (``tau``; SUMO's default 1 s)."""
    min_gap_m: float = 2.5
    """Its standing gap to its leader (``minGap``; SUMO's default 2.5 m)."""


@functools.cache
def vehicle_limits(vtypes_file: Path = VTYPES_FILE) -> dict[str, VehicleLimits]:
    """The limits of every ``<vType>`` of an additional file, by type id."""
    out = {}
    for t in ET.parse(vtypes_file).getroot().iter("vType"):
        vtype, vclass = t.get("id", ""), t.get("vClass", "passenger")
        max_speed = t.get("maxSpeed")
        out[vtype] = VehicleLimits(
            vtype=vtype,
            length_m=float(t.get("length", "5.0")),
            max_speed_mps=float(max_speed) if max_speed is not None else VCLASS_MAX_SPEED_MPS.get(vclass, float("inf")),
            emergency_decel_mps2=float(t.get("emergencyDecel", "9.0")),
            decel_mps2=float(t.get("decel", "4.5")),
            tau_s=float(t.get("tau", "1.0")),
            min_gap_m=float(t.get("minGap", "2.5")),
        )
    return out


@dataclass(frozen=True, slots=True, kw_only=True)
class _Placed:
    """A vehicle as the scenario starts it; ``where`` is its table (``ego``, ``actors[1]``)."""

    where: str
    vehicle_id: str
    vtype: str
    lane: int
    s_m: float
    speed_mps: float
    desired_speed_mps: float
    scripted: bool
    """No lane changes of its own: it can only brake."""


def check_vehicle_limits(
    origin: str, net: NetworkInfo, ego: EgoSpec, actors: tuple[ActorSpec, ...], manoeuvres: tuple[ManoeuvreSpec, ...]
) -> None:
    """Raise a :class:`ScenarioError` naming the field and the fix if a vehicle breaks its type's limits."""
    limits = vehicle_limits()
    placed = [_Placed(where="ego", vehicle_id="ego", vtype="ego", lane=ego.lane, s_m=ego.s_m, speed_mps=ego.speed_mps,
                      desired_speed_mps=ego.desired_speed_mps, scripted=False)]  # fmt: skip
    placed += [_Placed(where=f"actors[{i}]", vehicle_id=a.actor_id, vtype=a.vtype, lane=a.lane, s_m=a.s_m, speed_mps=a.speed_mps,
                       desired_speed_mps=a.desired_speed_mps, scripted=not a.lane_changes) for i, a in enumerate(actors)]  # fmt: skip
    for v in placed:
        lim = _limits_of(limits, v.vtype, v.where, origin)
        what = f"the {v.vtype} type's maxSpeed ({lim.max_speed_mps:g} m/s in {VTYPES_FILE.name})"
        if v.speed_mps > lim.max_speed_mps + 1e-9:
            raise ScenarioError(
                f"{origin}: {v.where}.speed_mps: {v.speed_mps:g} m/s is above {what}: SUMO refuses to insert {v.vehicle_id!r} faster; "
                f"use speed_mps <= {lim.max_speed_mps:g}"
            )
        if v.desired_speed_mps > lim.max_speed_mps + 1e-9:
            raise ScenarioError(
                f"{origin}: {v.where}.desired_speed_mps: {v.desired_speed_mps:g} m/s is above {what}; "
                f"use desired_speed_mps <= {lim.max_speed_mps:g}"
            )
        if v.lane >= 0 and not lim.length_m / 2 <= v.s_m <= net.length_m - lim.length_m / 2:
            raise ScenarioError(
                f"{origin}: {v.where}: the {lim.length_m:g} m {v.vtype} centred at s = {v.s_m:.1f} m does not fit on the "
                f"{net.length_m:.0f} m road; move it (s_m or rel_s_m) at least {lim.length_m / 2:g} m from either end"
            )
    for m in manoeuvres:
        actor = next(a for a in actors if a.actor_id == m.actor_id)
        lim = limits[actor.vtype]
        if m.desired_speed_mps is not None and m.desired_speed_mps > lim.max_speed_mps + 1e-9:
            raise ScenarioError(
                f"{origin}: manoeuvres[{m.index}].desired_speed_mps: {m.desired_speed_mps:g} m/s is above the {actor.vtype} type's "
                f"maxSpeed ({lim.max_speed_mps:g} m/s in {VTYPES_FILE.name}); use desired_speed_mps <= {lim.max_speed_mps:g}"
            )
    for v in placed:
        _check_stopping(origin, limits, v, placed)


def _limits_of(limits: dict[str, VehicleLimits], vtype: str, where: str, origin: str) -> VehicleLimits:
    if vtype not in limits:
        raise ScenarioError(f"{origin}: {where}: vehicle type {vtype!r} is not in {VTYPES_FILE}; use one of {', '.join(limits)}")
    return limits[vtype]


def _check_stopping(origin: str, limits: dict[str, VehicleLimits], v: _Placed, placed: list[_Placed]) -> None:
    """A scripted vehicle closing on the next vehicle ahead on its lane must be able to stop behind it."""
    ahead = [o for o in placed if o.lane == v.lane and o.s_m > v.s_m]
    if not v.scripted or not ahead:
        return
    lead = min(ahead, key=lambda o: o.s_m)
    if v.speed_mps <= lead.speed_mps:
        return
    gap_m = lead.s_m - v.s_m - (limits[v.vtype].length_m + limits[lead.vtype].length_m) / 2
    decel = limits[v.vtype].emergency_decel_mps2
    need_m = (v.speed_mps**2 - lead.speed_mps**2) / (2 * decel)
    if gap_m < need_m:
        raise ScenarioError(
            f"{origin}: {v.where}: {v.vehicle_id!r} at {v.speed_mps:g} m/s starts {gap_m:.1f} m behind {lead.vehicle_id!r} at "
            f"{lead.speed_mps:g} m/s and cannot stop behind it even at its type's emergencyDecel {decel:g} m/s^2 (needs "
            f"{need_m:.1f} m): SUMO would run it into {lead.vehicle_id!r}; widen the gap (rel_s_m) or lower its speed_mps"
        )
