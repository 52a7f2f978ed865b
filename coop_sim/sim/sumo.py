"""The libsumo adapter: the only module of coop-sim that imports libsumo.

It starts SUMO on a network of ``sumo_nets/``, inserts vehicles at corridor positions, reads the
world through one context subscription around the ego each step, converts SUMO's conventions via
:mod:`coop_sim.sim.sumo_frames`, and actuates the ego. One simulation per process at a time (a libsumo
limit); ``close()`` and ``start()`` again run the next one in the same process.
"""

from __future__ import annotations

import math
import warnings
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

with warnings.catch_warnings():
    # libsumo ships its own Arrow and warns about a different pyarrow in the same process.
    warnings.simplefilter("ignore")
    import libsumo

from coop_sim.contracts.errors import BackendError
from coop_sim.scenario.networks import VTYPES_FILE, NetworkInfo
from coop_sim.sim import sumo_frames as frames
from coop_sim.sim.sim_warnings import brakes_beyond_its_type
from coop_sim.sim.sumo_files import EGO_LANECHANGE_FILE, EgoLaneChanges, LaneChange, output_options
from coop_sim.world.road import Corridor
from coop_sim.world.types import EGO_ID, EgoCommand, Signals, VehicleState, WorldSnapshot

tc = libsumo.constants

#: Lateral phase of every lane change (s). SUMO changes lanes in one step unless told otherwise;
#: 3 s is a typical highway lane-change duration (Toledo & Zohar 2007 report 2.5-5 s).
LANE_CHANGE_DURATION_S = 3.0

_VARS = (
    tc.VAR_POSITION,
    tc.VAR_ANGLE,
    tc.VAR_SPEED,
    tc.VAR_ACCELERATION,
    tc.VAR_LANE_ID,
    tc.VAR_TYPE,
    tc.VAR_SIGNALS,
)
_POS, _ANGLE, _SPEED, _ACCEL, _LANE, _TYPE, _SIG = _VARS
# SUMO signal bits (TraCI vehicle signalling)
_BLINKER_RIGHT = 1
_BLINKER_LEFT = 2
_BRAKELIGHT = 8


@dataclass(frozen=True, slots=True)
class _EdgeInfo:
    edge_id: str
    x_start_m: float
    x_end_m: float
    lanes: dict[int, tuple[int, float]]
    """corridor lane -> (SUMO lane index, x of the lane's start)."""


def signals_from_bits(bits: int) -> Signals:
    return Signals(
        indicator_left=bool(bits & _BLINKER_LEFT),
        indicator_right=bool(bits & _BLINKER_RIGHT),
        brake_light=bool(bits & _BRAKELIGHT),
    )


_SIGNALS = {bits: signals_from_bits(bits) for bits in range(16)}


def bits_from_signals(signals: Signals) -> int:
    return (
        (_BLINKER_LEFT if signals.indicator_left else 0)
        | (_BLINKER_RIGHT if signals.indicator_right else 0)
        | (_BRAKELIGHT if signals.brake_light else 0)
    )


def _finite(name: str, value: float) -> float:
    if not math.isfinite(value):
        raise ValueError(f"ego command {name} = {value}: not finite; refusing to pass it to SUMO")
    return float(value)


class SumoBackend:
    """libsumo in this process (a :class:`~coop_sim.sim.backend.Backend`). Use as a context manager
    or call ``close()``.

    ``outputs`` ({"fcd" | "ssm" | "lanechange": file}) makes SUMO write its own standard outputs
    (:mod:`coop_sim.sim.sumo_files`; the SSM device on every vehicle, within the world range); SUMO completes them at ``close()``. With ``lanechange``, the ego's lane changes while coop-sim
    moves it go to a file beside it.
    """

    def __init__(self, outputs: Mapping[str, Path] | None = None) -> None:
        self.outputs = dict(outputs or {})
        self.corridor: Corridor | None = None
        self._running = False
        self._dims: dict[str, tuple[float, float, str, float]] = {}
        self._lane_map: dict[str, int] = {}
        self._edges: list[_EdgeInfo] = []
        self._routes: dict[str, str] = {}
        self._seen_collisions: set[tuple[str, str]] = set()
        self._subscribed = False
        self._step = 0
        self._dt = 0.1
        self._range_m = 300.0
        self._move_pending = False
        self._ego_changes: EgoLaneChanges | None = None
        self._ego_lane: tuple[str, int] | None = None
        self._ego_width: float | None = None

    # ------------------------------------------------------------------ lifecycle
    def start(self, net: NetworkInfo, *, step_length_s: float, seed: int, world_range_m: float) -> Corridor:
        if self._running:
            raise BackendError("a SUMO simulation is already running in this backend; close() it first")
        cmd = [
            "sumo",
            "--net-file", str(net.net_file),
            "--additional-files", str(VTYPES_FILE),
            "--step-length", f"{step_length_s:g}",
            "--lanechange.duration", f"{LANE_CHANGE_DURATION_S:g}",
            "--seed", str(seed),
            "--collision.action", "warn",
            "--collision.check-junctions", "true",
            "--time-to-teleport", "-1",
            # scripted vehicles are placed exactly where the scenario says; only overlaps are refused
            "--insertion-checks", "collision",
            "--no-step-log", "true",
            "--no-warnings", "true",
            "--duration-log.disable", "true",
            *output_options(self.outputs, ssm_range_m=world_range_m),
        ]  # fmt: skip
        libsumo.start(cmd)
        self._running = True
        self._dt = step_length_s
        self._range_m = world_range_m
        self._step = 0
        self._subscribed = False
        self._seen_collisions = set()
        self._routes = {}
        if "lanechange" in self.outputs:
            self._ego_changes, self._ego_lane = EgoLaneChanges(self.outputs["lanechange"].with_name(EGO_LANECHANGE_FILE)), None
        self._ego_width = None
        self.corridor = self._read_corridor(net)
        return self.corridor

    def close(self) -> None:
        if self._running:
            if self._move_pending:
                # libsumo carries a moveToXY not yet executed into the *next* simulation of this
                # process (seen: a vehicle of the next run vanished at insertion); execute it here
                try:
                    libsumo.simulationStep()
                except (libsumo.TraCIException, libsumo.FatalTraCIError):
                    pass
            libsumo.close()
            self._running = False
            self._move_pending = False
            if self._ego_changes is not None:
                self._ego_changes.write()
                self._ego_changes = None

    def __enter__(self) -> SumoBackend:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    # ------------------------------------------------------------------ network
    def _read_corridor(self, net: NetworkInfo) -> Corridor:
        lane0 = libsumo.lane.getShape("main_0_0")
        width = libsumo.lane.getWidth("main_0_0")
        x0, y0 = lane0[0]
        main_edges = sorted(
            (e for e in libsumo.edge.getIDList() if e.startswith("main_")),
            key=lambda e: libsumo.lane.getShape(f"{e}_0")[0][0],
        )
        self._lane_map = {}
        self._ramp_lanes: set[str] = set()
        self._edges = []
        accel_end = accel_start = None
        ramp_sd: list[tuple[float, float]] = []
        corridor_end = x0
        proto = Corridor(
            x0_m=x0, y0_m=y0, lane_width_m=width, main_lanes=net.main_lanes, length_m=0.0, has_ramp=net.has_ramp, lane_end_s_m={}
        )
        for lane_id in libsumo.lane.getIDList():
            shape = libsumo.lane.getShape(lane_id)
            edge = libsumo.lane.getEdgeID(lane_id)
            if edge.startswith("ramp_"):
                self._lane_map[lane_id] = -1
                self._ramp_lanes.add(lane_id)
                if not lane_id.startswith(":"):
                    ramp_sd += [(x - x0, y - y0) for x, y in shape]
            else:
                self._lane_map[lane_id] = proto.lane_of_d(shape[-1][1] - y0)
        for edge in main_edges:
            lanes: dict[int, tuple[int, float]] = {}
            xs: list[float] = []
            for idx in range(libsumo.edge.getLaneNumber(edge)):
                lane_id = f"{edge}_{idx}"
                shape = libsumo.lane.getShape(lane_id)
                lanes[self._lane_map[lane_id]] = (idx, shape[0][0])
                xs += [shape[0][0], shape[-1][0]]
                if self._lane_map[lane_id] == -1:
                    accel_end = shape[-1][0] - x0
                    if accel_start is None:
                        accel_start = shape[0][0] - x0
            self._edges.append(_EdgeInfo(edge, min(xs), max(xs), lanes))
            corridor_end = max(corridor_end, max(xs))
        length = corridor_end - x0
        ends = {lane: length for lane in range(net.main_lanes)}
        starts = dict.fromkeys(range(net.main_lanes), 0.0)
        if accel_end is not None and accel_start is not None:
            ends[-1], starts[-1] = accel_end, accel_start
        return Corridor(
            x0_m=x0, y0_m=y0, lane_width_m=width, main_lanes=net.main_lanes, length_m=length, has_ramp=net.has_ramp,
            lane_end_s_m=ends, lane_start_s_m=starts, ramp_sd_m=tuple(sorted(ramp_sd)),
        )  # fmt: skip

    def _route_from(self, edge_id: str) -> str:
        if edge_id not in self._routes:
            last = self._edges[-1].edge_id
            route = libsumo.simulation.findRoute(edge_id, last).edges
            if not route:
                raise BackendError(f"no route from {edge_id} to {last}")
            route_id = f"route_{edge_id}"
            libsumo.route.add(route_id, list(route))
            self._routes[edge_id] = route_id
        return self._routes[edge_id]

    def _place(self, lane: int, front_s_m: float) -> tuple[str, int, float]:
        """Edge, SUMO lane index and lane position of a front bumper at ``front_s_m`` on ``lane``."""
        assert self.corridor is not None
        x_front = front_s_m + self.corridor.x0_m
        for edge in self._edges:
            if edge.x_start_m <= x_front < edge.x_end_m and lane in edge.lanes:
                idx, lane_x0 = edge.lanes[lane]
                return edge.edge_id, idx, max(0.0, x_front - lane_x0)
        raise BackendError(f"no lane {lane} at s = {front_s_m:.1f} m on this network")

    # ------------------------------------------------------------------ vehicles
    def add_vehicle(
        self,
        vehicle_id: str,
        vtype: str,
        *,
        lane: int,
        s_m: float,
        speed_mps: float,
        desired_speed_mps: float,
        lane_changes: bool = True,
        lane_change_model: tuple[tuple[str, float], ...] = (),
        min_gap_m: float | None = None,
    ) -> None:
        """Insert a vehicle with its *centre* at corridor position ``s_m`` on corridor ``lane``.

        The vehicle exists after the next ``step()`` (SUMO inserts during the step).
        """
        length = self._dimensions(vtype)[0]
        edge, idx, pos = self._place(lane, s_m + 0.5 * length)
        libsumo.vehicle.add(
            vehicle_id,
            self._route_from(edge),
            vtype,
            depart="now",
            departLane=str(idx),
            departPos=f"{pos:.3f}",
            departSpeed=f"{speed_mps:.3f}",
        )
        libsumo.vehicle.setMaxSpeed(vehicle_id, desired_speed_mps)
        if not lane_changes:
            # 0: no lane changes of SUMO's own; scripted changeLane requests are executed regardless of others
            libsumo.vehicle.setLaneChangeMode(vehicle_id, 0)
        if min_gap_m is not None:
            libsumo.vehicle.setMinGap(vehicle_id, min_gap_m)
        self.set_lane_change_model(vehicle_id, lane_change_model)

    def set_lane_change_model(self, vehicle_id: str, parameters: tuple[tuple[str, float], ...]) -> None:
        for key, value in parameters:
            libsumo.vehicle.setParameter(vehicle_id, f"laneChangeModel.{key}", f"{_finite(key, value):g}")

    def add_inflow_vehicle(self, vehicle_id: str, vtype: str, *, lane: int, speed_mps: float, min_gap_m: float) -> bool:
        """Insert a vehicle at the corridor start if the lane's first ``min_gap_m`` are free."""
        edge = self._edges[0]
        if lane not in edge.lanes:
            return False
        idx, _ = edge.lanes[lane]
        lane_id = f"{edge.edge_id}_{idx}"
        ids = libsumo.lane.getLastStepVehicleIDs(lane_id)
        if ids and min(libsumo.vehicle.getLanePosition(v) - libsumo.vehicle.getLength(v) for v in ids) < min_gap_m:
            return False
        if libsumo.simulation.getPendingVehicles():
            return False
        libsumo.vehicle.add(
            vehicle_id,
            self._route_from(edge.edge_id),
            vtype,
            depart="now",
            departLane=str(idx),
            departPos="0",
            departSpeed=f"{speed_mps:.3f}",
        )
        libsumo.vehicle.setMaxSpeed(vehicle_id, speed_mps)
        return True

    def pending_vehicles(self) -> tuple[str, ...]:
        return tuple(libsumo.simulation.getPendingVehicles())

    def _dimensions(self, vtype: str) -> tuple[float, float, str, float]:
        """(length, width, our type name, decel) of a SUMO type id. SUMO gives a vehicle whose parameters
        were changed (e.g. ``setMaxSpeed``) its own copy of its type, named ``type@vehicle``: the
        name is cut at the ``@`` so the rest of coop-sim sees ``truck``, not ``truck@truck``."""
        if vtype not in self._dims:
            base = vtype.partition("@")[0]  # the type's own dimensions (the ego's copy is narrowed at times)
            vt = libsumo.vehicletype
            self._dims[vtype] = (vt.getLength(base), vt.getWidth(base), base, vt.getDecel(vtype))
        return self._dims[vtype]

    def change_lane(self, vehicle_id: str, direction: int) -> None:
        """Force a lane change one lane left (+1) or right (-1), whatever the gaps (lane-change mode
        0 from now on: the vehicle makes no change of its own); it takes ``LANE_CHANGE_DURATION_S``."""
        libsumo.vehicle.setLaneChangeMode(vehicle_id, 0)
        idx = libsumo.vehicle.getLaneIndex(vehicle_id) + direction
        # the duration is how long the vehicle is held on the target lane afterwards
        libsumo.vehicle.changeLane(vehicle_id, idx, 3600.0)

    def set_desired_speed(self, vehicle_id: str, speed_mps: float) -> None:
        libsumo.vehicle.setMaxSpeed(vehicle_id, _finite("desired speed", speed_mps))

    def take_ego(self) -> None:
        """From now on the ego moves only by ``actuate_ego`` (SUMO's own models are switched off)."""
        libsumo.vehicle.setSpeedMode(EGO_ID, 0)
        libsumo.vehicle.setLaneChangeMode(EGO_ID, 0)
        if self._ego_changes is not None:
            self._ego_changes.moved_by_coop_sim = True

    def actuate_ego(self, cmd: EgoCommand) -> None:
        """Place the ego at the commanded centre pose (``moveToXY`` keepRoute=2) with speed and lights.

        Every value is checked finite first: SUMO would accept NaN and put the ego nowhere.
        """
        x = _finite("x_m", cmd.x_m)
        y = _finite("y_m", cmd.y_m)
        yaw = _finite("yaw_rad", cmd.yaw_rad)
        speed = _finite("speed_mps", cmd.speed_mps)
        if speed < 0:
            raise ValueError(f"ego command speed_mps = {speed}: negative")
        length = self._dimensions("ego")[0]
        self._thin_ego_across_lanes(y)
        xf, yf = frames.centre_to_front(x, y, yaw, length)
        libsumo.vehicle.moveToXY(EGO_ID, "", -1, xf, yf, frames.yaw_to_sumo_angle(yaw), 2)
        self._move_pending = True
        libsumo.vehicle.setSpeed(EGO_ID, speed)
        libsumo.vehicle.setSignals(EGO_ID, bits_from_signals(cmd.signals))

    def _thin_ego_across_lanes(self, y_m: float) -> None:
        """The ego's width in SUMO for this move (:func:`coop_sim.sim.sumo_frames.ego_width_in_sumo`)."""
        assert self.corridor is not None
        full = self._dimensions("ego")[1]
        width = frames.ego_width_in_sumo(y_m - self.corridor.y0_m, self.corridor, full)
        if width != (self._ego_width or full):
            libsumo.vehicle.setWidth(EGO_ID, width)
            self._ego_width = width

    # ------------------------------------------------------------------ stepping
    def advance(self) -> None:
        """One bare SUMO step, reading nothing (the reference of the loop-overhead benchmark)."""
        libsumo.simulationStep()
        self._move_pending = False
        self._step += 1

    def step(self) -> WorldSnapshot:
        try:
            libsumo.simulationStep()
            self._move_pending = False
        except (libsumo.TraCIException, libsumo.FatalTraCIError) as exc:
            if isinstance(exc, libsumo.TraCIException) and self._subscribed and EGO_ID not in libsumo.vehicle.getIDList():
                # the ego was removed (its context subscription fails the step): a world without
                # it, on which the loop ends the run as when the ego leaves
                self._move_pending = self._subscribed = False
                self._step += 1
                return WorldSnapshot(step=self._step, t_s=self._step * self._dt, ego=None, others=(), collisions=())
            raise BackendError(f"SUMO failed at t = {self._step * self._dt:.1f} s: {exc}") from exc
        self._step += 1
        ego_present = EGO_ID in libsumo.vehicle.getIDList() if not self._subscribed else True
        if not self._subscribed and ego_present:
            libsumo.vehicle.subscribeContext(EGO_ID, tc.CMD_GET_VEHICLE_VARIABLE, self._range_m, list(_VARS))
            self._subscribed = True
        results = libsumo.vehicle.getContextSubscriptionResults(EGO_ID) if self._subscribed else {}
        ego = None
        others = []
        for vid in sorted(results):
            state = self._state(vid, results[vid])
            if vid == EGO_ID:
                ego = state
                if self._ego_changes is not None:
                    self._note_ego_lane(results[vid][_LANE], state)
            else:
                others.append(state)
        sim = libsumo.simulation
        return WorldSnapshot(
            step=self._step, t_s=self._step * self._dt, ego=ego, others=tuple(others), collisions=self._new_collisions(),
            teleports=tuple(sim.getStartingTeleportIDList()), emergency_stops=tuple(sim.getEmergencyStoppingVehiclesIDList()),
            ego_led=self._ego_led() if ego is not None else (),
            braking_leaders=tuple((v.vehicle_id, self._leader(v.vehicle_id)) for v in others if brakes_beyond_its_type(v)),
        )  # fmt: skip

    def _ego_led(self) -> tuple[str, ...]:
        """The ego's followers on its lane and beside it (``getFollower``, ``getNeighbors``) whose
        own ``getLeader`` (SUMO's car following) is the ego now."""
        behind, _ = libsumo.vehicle.getFollower(EGO_ID, self._range_m)
        candidates = [behind] if behind else []
        for mode in (0b001, 0b000):  # getNeighbors: bit 0 left, bit 1 leaders (off: followers)
            candidates += [vid for vid, _ in libsumo.vehicle.getNeighbors(EGO_ID, mode)]
        return tuple(sorted({vid for vid in candidates if self._leader(vid) == EGO_ID}))

    @staticmethod
    def _leader(vehicle_id: str) -> str:
        return (libsumo.vehicle.getLeader(vehicle_id, 200.0) or ("",))[0]

    def _note_ego_lane(self, lane_id: str, ego: VehicleState) -> None:
        """Log the ego's lane change for SUMO's lane-change format (stamped, as SUMO stamps its own,
        with the start of the step that made it)."""
        last, self._ego_lane = self._ego_lane, (lane_id, ego.lane)
        assert self._ego_changes is not None
        if last is None or last[1] == ego.lane or not self._ego_changes.moved_by_coop_sim:
            return
        self._ego_changes.add(
            LaneChange(time_s=(self._step - 1) * self._dt, from_lane=last[0], to_lane=lane_id, direction=1 if ego.lane > last[1] else -1,
                       speed_mps=ego.speed_mps, pos_m=libsumo.vehicle.getLanePosition(EGO_ID))
        )  # fmt: skip

    def _state(self, vid: str, r: dict[int, Any]) -> VehicleState:
        # hot path (every vehicle, every step): static data cached, no repeated lookups
        corridor = self.corridor
        assert corridor is not None
        dims = self._dims.get(r[_TYPE]) or self._dimensions(r[_TYPE])
        length, vtype = dims[0], dims[2]
        xf, yf = r[_POS]
        x, y, yaw = frames.sumo_to_centre_pose(xf, yf, r[_ANGLE], length)
        s, d = x - corridor.x0_m, y - corridor.y0_m
        lane_id = r[_LANE]
        lane = self._lane_map.get(lane_id)
        if lane is None:
            lane = corridor.lane_of_d(d)
        bits = r[_SIG]
        signals = _SIGNALS.get(bits) or signals_from_bits(bits)
        return VehicleState(
            vehicle_id=vid,
            vtype=vtype,
            x_m=x,
            y_m=y,
            yaw_rad=yaw,
            s_m=s,
            d_m=d,
            lane=lane,
            on_ramp=lane_id in self._ramp_lanes,
            speed_mps=r[_SPEED],
            accel_mps2=r[_ACCEL],
            length_m=length,
            width_m=dims[1],
            signals=signals,
            decel_mps2=dims[3],
        )

    def _new_collisions(self) -> tuple[tuple[str, str], ...]:
        """Collisions first seen this step (SUMO reports a colliding pair every step it overlaps)."""
        new = []
        for c in libsumo.simulation.getCollisions():
            key = tuple(sorted((c.collider, c.victim)))
            if key not in self._seen_collisions:
                self._seen_collisions.add(key)  # type: ignore[arg-type]
                new.append((c.collider, c.victim))
        return tuple(new)

    def departures(self) -> list[dict[str, Any]]:
        """Every vehicle now in the simulation as a SUMO ``<vehicle>``'s attributes and its route's
        edges (what ``coop-sim export-sumocfg`` writes into a routes file)."""
        out = []
        for vid in sorted(libsumo.vehicle.getIDList()):
            out.append(
                {
                    "id": vid,
                    "type": libsumo.vehicle.getTypeID(vid).partition("@")[0],
                    "edges": list(libsumo.vehicle.getRoute(vid)[libsumo.vehicle.getRouteIndex(vid) :]),
                    "departLane": str(libsumo.vehicle.getLaneIndex(vid)),
                    "departPos": f"{libsumo.vehicle.getLanePosition(vid):.3f}",
                    "departSpeed": f"{libsumo.vehicle.getSpeed(vid):.3f}",
                    "maxSpeed": f"{libsumo.vehicle.getMaxSpeed(vid):.3f}",
                    "lane_change_mode": libsumo.vehicle.getLaneChangeMode(vid),
                }
            )
        return out

    def version(self) -> str:
        """The simulator's name and version (result-file metadata)."""
        return str(libsumo.getVersion()[1])
