"""Hand-built inputs shared by the unit tests: a corridor, vehicles, tracks, predictions, snapshots.

Road frame as in :mod:`coop_sim.world.types`: the corridor starts at the world origin, so
``x = s`` and ``y = d``; lane ``k``'s centre is at ``d = 3.5 k`` m.
"""

from __future__ import annotations

from coop_sim.perception.tracker import Track
from coop_sim.prediction.predictor import ALTERNATIVES, Composition, Prediction
from coop_sim.world.road import Corridor
from coop_sim.world.types import Signals, VehicleState, WorldSnapshot

LANE_W = 3.5
HIGHWAY = Corridor(
    x0_m=0.0, y0_m=0.0, lane_width_m=LANE_W, main_lanes=3, length_m=3000.0, has_ramp=False, lane_end_s_m={0: 3000.0, 1: 3000.0, 2: 3000.0}
)
ONE_LANE = Corridor(x0_m=0.0, y0_m=0.0, lane_width_m=LANE_W, main_lanes=1, length_m=3000.0, has_ramp=False, lane_end_s_m={0: 3000.0})
#: (length, width) in metres, as sumo_nets/vtypes.add.xml
SIZE = {"ego": (4.8, 1.9), "car": (4.5, 1.8), "sports_car": (4.4, 1.9), "truck": (16.5, 2.55), "van": (5.5, 2.0)}
EGO_LENGTH_M = SIZE["ego"][0]
NO_SIGNALS = Signals()


def vehicle(
    vid: str,
    s: float,
    lane: int = 0,
    speed: float = 25.0,
    vtype: str | None = None,
    *,
    d: float | None = None,
    accel: float = 0.0,
    on_ramp: bool = False,
    signals: Signals = NO_SIGNALS,
) -> VehicleState:
    """A vehicle with its centre at road (s, d) (d defaults to the lane centre)."""
    vtype = vtype or ("ego" if vid == "ego" else "car")
    length, width = SIZE[vtype]
    d = lane * LANE_W if d is None else d
    return VehicleState(
        vehicle_id=vid, vtype=vtype, x_m=s, y_m=d, yaw_rad=0.0, s_m=s, d_m=d, lane=lane, on_ramp=on_ramp,
        speed_mps=speed, accel_mps2=accel, length_m=length, width_m=width, signals=signals,
    )  # fmt: skip


def snapshot(t: float, ego: VehicleState | None, *others: VehicleState, step: int | None = None, collisions=()) -> WorldSnapshot:
    return WorldSnapshot(
        step=round(t * 10) if step is None else step,
        t_s=t,
        ego=ego,
        others=tuple(sorted(others, key=lambda v: v.vehicle_id)),
        collisions=tuple(collisions),
    )


def track(vid: str, s: float, lane: int, speed: float, vtype: str = "car", *, lat_speed: float = 0.0, accel: float = 0.0) -> Track:
    """A confirmed track on the centre of ``lane``."""
    length, width = SIZE[vtype]
    return Track(vid, vtype, s, lane * LANE_W, speed, accel, lat_speed, lane, length, width, True, 5.0, 0.0)


def prediction(t: float = 0.0, changes: tuple[tuple[str, str], ...] = ()) -> Prediction:
    """A prediction with one composition of probability 1 for every ego behaviour: the vehicles of
    ``changes`` ((vehicle_id, "left" | "right")) change lanes, every other one keeps its lane."""
    comp = (Composition(behaviours=changes, probability=1.0),)
    return Prediction(t_s=t, vehicles={b: {} for b in ALTERNATIVES}, compositions=dict.fromkeys(ALTERNATIVES, comp))
