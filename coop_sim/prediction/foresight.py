"""The ego's foresight stage: sensor -> tracker -> motif prediction -> human injections.

Run on every controller tick in every mode (in ``reactive`` mode it records what the system would
believe, which is what the prediction-quality evaluation measures). Pure apart from its own state.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from coop_sim.contracts.direction import label
from coop_sim.perception.tracker import SensorConfig, Track, Tracker, sense
from coop_sim.prediction.predictor import ALTERNATIVES, Prediction, PredictionConfig, Predictor
from coop_sim.world.road import Corridor
from coop_sim.world.types import Event, WorldSnapshot


@dataclass(frozen=True, slots=True, kw_only=True)
class ForesightOutput:
    t_s: float
    tracks: dict[str, Track]
    prediction: Prediction


class Foresight:
    def __init__(self, corridor: Corridor, dt_s: float, sensor: SensorConfig, config: PredictionConfig, seed: int) -> None:
        self.corridor = corridor
        self.sensor = sensor
        self.config = config
        self.tracker = Tracker(dt_s, sensor, corridor.lane_of_d)
        self.predictor = Predictor(corridor, config)
        self.rng = np.random.default_rng([seed, 0x5E])
        self.last: ForesightOutput | None = None
        self._tracks: dict[str, Track] = {}
        self._now: Prediction | None = None
        """This tick's prediction before the driver's input of the tick (redundancy is judged on it)."""

    def tick(self, snapshot: WorldSnapshot, before_predict=None) -> tuple[ForesightOutput, list[Event]]:  # type: ignore[no-untyped-def]
        """Sense, track, release injections that ended, (``before_predict(tracks)``: apply the
        driver's input of this tick), predict."""
        assert snapshot.ego is not None
        tracks = {t.vehicle_id: t for t in self.tracker.step(sense(snapshot, self.sensor, self.rng))}
        self._tracks = tracks
        events = [
            Event(
                t_s=snapshot.t_s,
                kind="injection_released",
                vehicle_id=inj.vehicle_id,
                detail=f"{label(inj.direction)}: {reason}",
                direction=label(inj.direction),
                reason=reason,
            )
            for inj, reason in self.predictor.injections.release_due(
                snapshot.t_s,
                tracks,
                snapshot.ego,
                relevance_range_m=self.config.relevance_range_m,
                timeout_s=self.config.injection_timeout_s,
                release_when_contradicted=self.config.release_when_contradicted,
            )
        ]
        # this tick's own prediction first: a press is redundant against what the system predicts now
        prediction = self.predictor.predict(snapshot.t_s, snapshot.ego, list(tracks.values()))
        self._now = prediction
        if before_predict is not None:
            before = dict(self.predictor.injections.active)
            events += before_predict(tracks)
            if self.predictor.injections.active != before:  # the driver's input changed it: predict again
                prediction = self.predictor.predict(snapshot.t_s, snapshot.ego, list(tracks.values()))
        self.last = ForesightOutput(t_s=snapshot.t_s, tracks=tracks, prediction=prediction)
        return self.last, events

    def inject(self, vehicle_id: str, direction: int, t_s: float, ego_behaviour: str = "keep") -> Event:
        """The driver says ``vehicle_id`` will change lanes in ``direction`` (+1 left, -1 right).

        Takes effect in this tick's prediction. Redundant when the system's own prediction of this
        tick already has that change at or above the display threshold.
        """
        if ego_behaviour not in ALTERNATIVES:
            raise ValueError(f"ego_behaviour must be one of {ALTERNATIVES}")
        track = self._tracks.get(vehicle_id)
        if track is None:
            return Event(t_s=t_s, kind="injection_rejected", vehicle_id=vehicle_id, detail="not tracked", reason="not tracked")
        target = track.lane + direction
        if not (0 <= target < self.corridor.main_lanes):
            return Event(
                t_s=t_s,
                kind="injection_rejected",
                vehicle_id=vehicle_id,
                detail=f"no lane to the {label(direction)} of lane {track.lane}",
                reason="no lane on that side",
                direction=label(direction),
            )
        current = self._now if self._now is not None else (self.last.prediction if self.last else None)
        own = current.vehicles[ego_behaviour].get(vehicle_id) if current else None
        p_own = 0.0 if own is None or own.injected else (own.p_left if direction == 1 else own.p_right)
        redundant = p_own >= self.config.display_threshold
        self.predictor.injections.inject(vehicle_id, direction, t_s, track.lane, redundant)
        detail = label(direction) + (f" redundant (system p = {p_own:.2f})" if redundant else f" (system p = {p_own:.2f})")
        return Event(
            t_s=t_s, kind="injection", vehicle_id=vehicle_id, detail=detail, direction=label(direction), p_system=p_own, redundant=redundant,
            from_lane=track.lane, to_lane=target,
        )  # fmt: skip

    def is_injected(self, vehicle_id: str) -> bool:
        """Whether the driver's injection on ``vehicle_id`` is active."""
        return vehicle_id in self.predictor.injections.active

    def cancel(self, vehicle_id: str, t_s: float) -> Event | None:
        inj = self.predictor.injections.cancel(vehicle_id)
        if inj is None:
            return None
        return Event(
            t_s=t_s, kind="injection_released", vehicle_id=vehicle_id, detail=f"{label(inj.direction)}: cancelled",
            direction=label(inj.direction), reason="cancelled",
        )  # fmt: skip

    def vehicle_columns(self, ego_behaviour: str) -> dict[str, dict[str, Any]]:
        """Per vehicle: the beliefs recorded in vehicles.parquet: for the ego's current behaviour, and
        conditioned on each of its alternatives (``p_left_if_keep`` ...: the prediction's conditioning
        on the ego, recorded)."""
        if self.last is None:
            return {}
        by_alt = self.last.prediction.vehicles
        preds = by_alt[ego_behaviour]
        out = {}
        for vid, tr in self.last.tracks.items():
            p = preds.get(vid)
            cond: dict[str, Any] = {}
            for alt in ALTERNATIVES:
                q = by_alt[alt].get(vid)
                cond[f"p_left_if_{alt}"] = q.p_left if q else None
                cond[f"p_right_if_{alt}"] = q.p_right if q else None
            out[vid] = {
                "p_change_left": p.p_left if p else None,
                "p_change_right": p.p_right if p else None,
                "injected": p.injected if p else False,
                **cond,
                "est_s_m": tr.s_m,
                "est_d_m": tr.d_m,
                "est_speed_mps": tr.speed_mps,
                "est_accel_mps2": tr.accel_mps2,
                "est_lat_speed_mps": tr.lat_speed_mps,
                "track_confirmed": tr.confirmed,
            }
        return out
