"""In-memory recording of a run (pure Python): ego and vehicle time series and events.

Columns (:mod:`coop_sim.contracts.columns`) carry their unit in the name (``speed_mps``); a
value that does not exist is None (no leader, not closing). The ego's leader and its measures are
those of the bodies (:func:`coop_sim.results.conflicts.ego_conflict`: the nearest vehicle ahead
whose body overlaps the ego's laterally, or will on their paths); :mod:`coop_sim.results.run_files`
writes them. A loop observer (start, step, event, end).
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

from coop_sim.contracts.columns import BELIEF_COLUMNS, DERIVED_EVENT_COLUMNS, EGO_COLUMNS, EVENT_COLUMNS, VEHICLE_COLUMNS
from coop_sim.results.conflicts import ego_conflict, post_encroachment_times
from coop_sim.results.metrics import cut_in_columns
from coop_sim.world.types import CONTROL_RECORD_COLUMNS, ControlRecord, Event, VehicleState, WorldSnapshot


def imposed_braking(snapshot: WorldSnapshot) -> tuple[str | None, float | None]:
    """The hardest-braking vehicle whose leader is the ego at this step (``snapshot.ego_led``, the
    simulator's car following) and that braking (positive, 0 when none brakes); (None, None)
    without such a vehicle. Braking of a vehicle beside the ego or in the lane the ego moves to
    counts only once the ego is its leader: before that it brakes for someone else or for its own
    lane-change wishes (SUMO's LC2013 slows a driver to fall in behind a neighbour it cannot pass)."""
    by_id = {v.vehicle_id: v for v in snapshot.others}
    best: tuple[str | None, float | None] = (None, None)
    for vid in snapshot.ego_led:
        v = by_id.get(vid)
        if v is None:
            continue
        decel = max(0.0, -v.accel_mps2)
        if best[1] is None or decel > best[1]:
            best = (vid, decel)
    return best


class RunRecorder:
    """Observer that keeps every step of a run in column lists."""

    def __init__(self, lane_width_m: float) -> None:
        self.lane_width_m = lane_width_m
        self.ego: dict[str, list[Any]] = {c: [] for c in EGO_COLUMNS}
        self._states: list[VehicleState] = []
        self._t_of: list[float] = []
        self._step_of: list[int] = []
        self._step_at: dict[float, int] = {}
        """t_s -> step of every recorded step (events carry the time; their step is looked up)."""
        self._dt: float | None = None
        self._beliefs: list[Mapping[str, Mapping[str, Any]]] = []
        """Per recorded step: vehicle_id -> belief columns (shared dicts, built by the foresight stage)."""
        self._events: dict[str, list[Any]] = {c: [] for c in EVENT_COLUMNS if c != "step" and c not in DERIVED_EVENT_COLUMNS}
        self._ego_length_m = 0.0
        self._ego_width_m = 0.0
        self._prev_d: dict[str, float] = {}
        """vehicle_id -> its lateral position at the last recorded step (its lateral speed)."""
        self._prev_t: float | None = None
        self._at: dict[tuple[int, str], VehicleState] | None = None

    def on_start(self, scenario: Any, mode: str, corridor: Any) -> None:
        pass

    def on_end(self, end_reason: str) -> None:
        """The ego's post-encroachment times, from the whole run: on the row of each step at which a
        vehicle's body starts to overlap the ego's laterally, its PET and that vehicle (the first
        such vehicle of the step, by id, when several start then)."""
        ego: dict[str, Any] = {**self.ego, "length_m": self._ego_length_m, "width_m": self._ego_width_m}
        states = self._states
        vehicles: dict[str, Any] = {
            "step": self._step_of, "vehicle_id": [v.vehicle_id for v in states], "s_m": [v.s_m for v in states],
            "d_m": [v.d_m for v in states], "speed_mps": [v.speed_mps for v in states], "length_m": [v.length_m for v in states],
            "width_m": [v.width_m for v in states], "on_ramp": [v.on_ramp for v in states],
        }  # fmt: skip
        row = {step: k for k, step in enumerate(self.ego["step"])}
        for enc in post_encroachment_times(ego, vehicles):
            k = row.get(self._step_of_t(enc.t_s))  # type: ignore[arg-type]
            if k is not None and self.ego["pet_vehicle_id"][k] is None:
                self.ego["pet_s"][k], self.ego["pet_vehicle_id"][k] = enc.pet_s, enc.vehicle_id

    def on_event(self, event: Event) -> None:
        for c, values in self._events.items():
            values.append(getattr(event, c))

    def _step_of_t(self, t_s: float) -> int | None:
        step = self._step_at.get(t_s)
        if step is None and self._dt:
            step = round(t_s / self._dt)
        return step

    @property
    def events(self) -> dict[str, list[Any]]:
        """events.parquet columns in the order they came; ``step`` is the step of the event's time."""
        cols = {"step": [self._step_of_t(t) for t in self._events["t_s"]], **self._events}
        cols["cut_in_need_decel_mps2"], cols["cut_in_decel_mps2"] = cut_in_columns(
            cols, self.ego, self._vehicle_at, self._ego_length_m, self._ego_width_m
        )
        return {c: cols[c] for c in EVENT_COLUMNS}

    def _vehicle_at(self, step: int, vehicle_id: str) -> VehicleState | None:
        """The recorded state of a vehicle at a step (None: not recorded then)."""
        if self._at is None or len(self._at) != len(self._states):
            self._at = {(k, s.vehicle_id): s for s, k in zip(self._states, self._step_of, strict=True)}
        return self._at.get((step, vehicle_id))

    def on_step(self, snapshot: WorldSnapshot, record: ControlRecord, beliefs: Mapping[str, Mapping[str, Any]]) -> None:
        ego = snapshot.ego
        t = snapshot.t_s
        self._step_at[t] = snapshot.step
        if self._dt is None and snapshot.step > 0:
            self._dt = t / snapshot.step
        lateral = self._lateral_speeds(snapshot)
        if ego is not None:
            self._ego_length_m, self._ego_width_m = ego.length_m, ego.width_m
            plan_s, plan_d = record.plan_s_m, record.plan_d_m
            lead = ego_conflict(ego, snapshot.others, self.lane_width_m, lateral, plan_s_m=plan_s, plan_d_m=plan_d)
            row = {
                "step": snapshot.step, "t_s": t, "x_m": ego.x_m, "y_m": ego.y_m, "yaw_rad": ego.yaw_rad, "s_m": ego.s_m, "d_m": ego.d_m,
                "lane": ego.lane, "speed_mps": ego.speed_mps, "accel_mps2": ego.accel_mps2,
                "indicator_left": ego.signals.indicator_left, "indicator_right": ego.signals.indicator_right,
                "brake_light": ego.signals.brake_light,
                "leader_id": lead.leader_id if lead else None,
                "gap_m": lead.gap_m if lead else None,
                "lateral_gap_m": lead.lateral_gap_m if lead else None,
                "ttc_s": lead.ttc_s if lead else None,
                "thw_s": lead.thw_s if lead else None,
                "drac_mps2": lead.drac_mps2 if lead else None,
                "pet_s": None,  # from the whole run, at its end (on_end)
                "pet_vehicle_id": None,
                **dict(zip(("imposed_vehicle_id", "imposed_decel_mps2"), imposed_braking(snapshot), strict=True)),
            }  # fmt: skip
            for c in CONTROL_RECORD_COLUMNS:
                row[c] = getattr(record, c)
            for c in EGO_COLUMNS:
                self.ego[c].append(row[c])
        self._states.extend(snapshot.others)
        self._t_of.extend([t] * len(snapshot.others))
        self._step_of.extend([snapshot.step] * len(snapshot.others))
        self._beliefs.extend([beliefs] * len(snapshot.others))

    def _lateral_speeds(self, snapshot: WorldSnapshot) -> dict[str, float]:
        """Every vehicle's lateral speed (m/s, +d) over the last recorded step (0 at its first)."""
        vehicles = [*snapshot.others, *([snapshot.ego] if snapshot.ego is not None else [])]
        prev, dt = self._prev_d, (snapshot.t_s - self._prev_t) if self._prev_t is not None else 0.0
        out = {v.vehicle_id: (v.d_m - prev[v.vehicle_id]) / dt if dt > 0 and v.vehicle_id in prev else 0.0 for v in vehicles}
        self._prev_d = {v.vehicle_id: v.d_m for v in vehicles}
        self._prev_t = snapshot.t_s
        return out

    @property
    def vehicles(self) -> dict[str, list[Any]]:
        """vehicles.parquet columns, built once from the recorded states (cheaper than per-step appends)."""
        states = self._states
        t_of = self._t_of
        empty: dict[str, Any] = {}
        beliefs = [b.get(v.vehicle_id, empty) for b, v in zip(self._beliefs, states, strict=True)]
        cols: dict[str, list[Any]] = {
            "step": list(self._step_of),
            "t_s": list(t_of),
            "vehicle_id": [v.vehicle_id for v in states],
            "vtype": [v.vtype for v in states],
            "x_m": [v.x_m for v in states],
            "y_m": [v.y_m for v in states],
            "yaw_rad": [v.yaw_rad for v in states],
            "s_m": [v.s_m for v in states],
            "d_m": [v.d_m for v in states],
            "lane": [v.lane for v in states],
            "speed_mps": [v.speed_mps for v in states],
            "accel_mps2": [v.accel_mps2 for v in states],
            "length_m": [v.length_m for v in states],
            "width_m": [v.width_m for v in states],
            "indicator_left": [v.signals.indicator_left for v in states],
            "indicator_right": [v.signals.indicator_right for v in states],
            "brake_light": [v.signals.brake_light for v in states],
        }
        for key in BELIEF_COLUMNS:
            cols[key] = [b.get(key) for b in beliefs]
        assert tuple(cols) == VEHICLE_COLUMNS
        return cols
