"""The shared vocabulary of coop-sim: frozen step data passed between the stages.

Frame and units everywhere inside the package: SI units, world x/y in metres, pose at the vehicle
*centre*, yaw in radians counter-clockwise from +x. Road coordinates along the corridor: ``s_m``
(longitudinal, metres from the corridor start) and ``d_m`` (lateral, metres left of the centre of
main lane 0). Lanes are corridor lanes: 0 is the rightmost main lane, -1 the entrance ramp and its
acceleration lane. SUMO's own conventions never leave :mod:`coop_sim.world.road` and
:mod:`coop_sim.sim.sumo`.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import NamedTuple

from coop_sim.contracts.events import Event

__all__ = [
    "CONTROL_RECORD_COLUMNS",
    "EGO_ID",
    "ControlRecord",
    "EgoCommand",
    "Event",
    "LeaderInfo",
    "Signals",
    "VehicleState",
    "WorldSnapshot",
]

EGO_ID = "ego"


@dataclass(frozen=True, slots=True, kw_only=True)
class Signals:
    """Light state of a vehicle."""

    indicator_left: bool = False
    indicator_right: bool = False
    brake_light: bool = False


class VehicleState(NamedTuple):
    """Ground truth of one vehicle at one step (centre pose).

    A NamedTuple rather than a frozen dataclass: about 50 of these are made every step, and a
    frozen dataclass's ``__init__`` (one ``object.__setattr__`` per field) cost 10 % of the loop.
    Equally immutable; construct it with keywords.
    """

    vehicle_id: str
    vtype: str
    x_m: float
    y_m: float
    yaw_rad: float
    s_m: float
    d_m: float
    lane: int
    """Corridor lane (0 = rightmost main lane, -1 = ramp / acceleration lane)."""
    on_ramp: bool
    """True on a ramp edge (before the acceleration lane), where ``d_m`` is not a lane offset."""
    speed_mps: float
    accel_mps2: float
    length_m: float
    width_m: float
    signals: Signals = Signals()
    decel_mps2: float = 4.5
    """The braking its type allows in normal driving (SUMO's vType ``decel``, positive): a vehicle
    braking harder is braking in an emergency (:mod:`coop_sim.sim.sim_warnings`)."""

    @property
    def front_s_m(self) -> float:
        return self.s_m + 0.5 * self.length_m

    @property
    def rear_s_m(self) -> float:
        return self.s_m - 0.5 * self.length_m


@dataclass(frozen=True, slots=True, kw_only=True)
class WorldSnapshot:
    """Everything the simulation reports after one step."""

    step: int
    t_s: float
    ego: VehicleState | None
    """None before the ego is inserted or after it left the network."""
    others: tuple[VehicleState, ...]
    """Other vehicles within the world range of the ego, sorted by id."""
    collisions: tuple[tuple[str, str], ...] = ()
    """New collisions this step as (collider, victim) pairs, de-duplicated across steps."""
    teleports: tuple[str, ...] = ()
    """Vehicles the simulator started to teleport this step (it gave up on their blocked move)."""
    emergency_stops: tuple[str, ...] = ()
    """Vehicles the simulator stopped in an emergency this step (a stop they could not make)."""
    ego_led: tuple[str, ...] = ()
    """The other vehicles whose leader in the simulator's car following is the ego this step: the
    only ones whose braking the ego imposes (a vehicle braking for someone else, or for its own
    lane-change wishes beside the ego, is not braking behind the ego)."""
    braking_leaders: tuple[tuple[str, str], ...] = ()
    """(vehicle, its leader or "") of every other vehicle braking harder than its ``decel_mps2``
    this step: whom the simulator made it brake for."""

    def by_id(self) -> dict[str, VehicleState]:
        out = {v.vehicle_id: v for v in self.others}
        if self.ego is not None:
            out[self.ego.vehicle_id] = self.ego
        return out


@dataclass(frozen=True, slots=True, kw_only=True)
class EgoCommand:
    """What a controller asks of the ego for the next step (centre pose, world frame)."""

    x_m: float
    y_m: float
    yaw_rad: float
    speed_mps: float
    signals: Signals


@dataclass(frozen=True, slots=True, kw_only=True)
class ControlRecord:
    """What the controller reports of one step (the plan columns of ``ego.parquet``); None where it
    has nothing to say (a controller that does not plan, or before its first plan)."""

    behaviour: str | None = None
    """The ego behaviour it executes ("keep", "left", "right")."""
    plan_status: str | None = None
    """"ok", "fallback", or "following" between controller ticks."""
    solve_time_ms: float | None = None
    plan_time_ms: float | None = None
    qps_solved: int | None = None
    plan_cost: float | None = None
    """The chosen plan's expected cost (NaN in the fallback)."""
    plan_v_end_mps: float | None = None
    plan_s_mid_m: float | None = None
    plan_d_mid_m: float | None = None
    plan_s_end_m: float | None = None
    plan_d_end_m: float | None = None
    plan_s_m: tuple[float, ...] | None = None
    """The plan's knots along the road (the HMI's trajectory arrow) ..."""
    plan_d_m: tuple[float, ...] | None = None
    """... and across it."""


#: The columns a :class:`ControlRecord` fills, in ``ego.parquet`` order.
CONTROL_RECORD_COLUMNS = tuple(ControlRecord.__dataclass_fields__)


@dataclass(frozen=True, slots=True, kw_only=True)
class LeaderInfo:
    """The vehicle ahead (:mod:`coop_sim.world.ssm`) and the surrogate safety measures to it."""

    leader_id: str
    gap_m: float
    """Bumper-to-bumper gap (0 when the footprints overlap)."""
    ttc_s: float | None
    """gap / closing speed; None when not closing (SUMO SSM definition)."""
    thw_s: float | None
    """gap / follower speed; None when standing."""
    drac_mps2: float | None
    """0.5 * dv^2 / gap when closing, else 0 (SUMO SSM definition); None when closing at gap 0."""
