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
class Event:
    """A discrete event of a run (``events.parquet``): typed fields for what its kind carries (None
    where it carries nothing), ``detail`` as readable text for the rest."""

    t_s: float
    kind: str
    vehicle_id: str
    detail: str = ""
    direction: str | None = None
    """"left" or "right": of a lane change, a selection, an injection."""
    reason: str | None = None
    """Why: a press's feedback reason, an injection's release, a rejection."""
    other_vehicle_id: str | None = None
    """The other vehicle: a collision's partner."""
    from_lane: int | None = None
    to_lane: int | None = None
    seq: int | None = None
    """A button press's sequence number at its source."""
    device_t_s: float | None = None
    """A button press's time on its device's clock."""
    e_v: float | None = None
    """A selection's e_v = sin(alpha) of the selected vehicle (Eq. 1) ..."""
    e_runner_up: float | None = None
    """... and of the runner-up."""
    n_samples: int | None = None
    """Gaze samples a selection used."""
    p_system: float | None = None
    """An injection: the system's own probability of that lane change when the driver pressed."""
    redundant: bool | None = None
    """An injection the system already predicted (p_system at or above the display threshold)."""
    lateral_move_t_s: float | None = None
    """indicator_on: when the lateral move starts."""


@dataclass(frozen=True, slots=True, kw_only=True)
class LeaderInfo:
    """The vehicle ahead in the same corridor lane and the surrogate safety measures to it."""

    leader_id: str
    gap_m: float
    """Bumper-to-bumper gap."""
    ttc_s: float
    """gap / closing speed; inf when not closing (SUMO SSM definition)."""
    thw_s: float
    """gap / follower speed; inf when standing."""
    drac_mps2: float
    """0.5 * dv^2 / gap when closing, else 0 (SUMO SSM definition)."""
