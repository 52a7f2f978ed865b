"""The co-simulation as LSL streams, so a lab's LabRecorder records them beside its eye tracker's.

Two outlets (through :mod:`coop_sim.transport.lsl`, pylsl: the ``[lsl]`` extra):

- ``CoopSimEvents`` (type ``Markers``, irregular, one string channel): a JSON object per marker,
  ``{"kind", "t_s", "step", "vehicle_id", ...}`` with the event's typed fields: ``drive_start`` and
  ``drive_end`` (with the end reason), and every event of the run (button, selection, injection,
  injection_released, cut_in_start, lane_change_start, ...; ``coop_sim.contracts.events``);
- ``CoopSimEgo`` (type ``EgoState``, one sample per simulation step at 1 / step length Hz, float64):
  ``t_s``, ``x_m``, ``y_m``, ``yaw_rad``, ``s_m``, ``d_m``, ``lane``, ``speed_mps``, ``accel_mps2``
  (channel labels and units in the stream's description), with no samples between drives or while a
  drive is paused: its description says ``synchronization/can_drop_samples = true`` (the XDF
  meta-data), so pyxdf keeps the measured stamps instead of dejittering across the pauses.

Time stamps are on the LSL clock. ``stamps = "measured"`` (the live service, ``coop-sim serve
--lsl``): a step's ego sample, and the markers of the events of that step, are stamped with
``local_clock()`` when the step's frame has been published (this observer runs after the pacer and
the scene publisher), so a stamp is when the participant could see what it describes, not when it
was due. ``drive_start`` is stamped when the drive starts, ``drive_end`` when it ends.
``stamps = "simulation"`` (an unpaced run, e.g. a test): simulation time 0 is ``local_clock()`` at
the start and a sample of simulation time ``t_s`` is stamped ``t0 + t_s``. Either way a marker and
the ego sample of its step share a stamp.

In a study, ``drive_info`` (participant, drive, attempt, condition, factor levels, the study file's
sha256: ``coop-sim serve --drive-info``) is added to the ``drive_start`` and ``drive_end`` markers,
so a session's recording tells its drives apart (``docs/STUDY.md``, reading an XDF).
"""

from __future__ import annotations

import json
import time
from collections.abc import Mapping
from dataclasses import asdict
from typing import Any

from coop_sim.transport import lsl

EGO_CHANNELS = (
    ("t_s", "s"), ("x_m", "m"), ("y_m", "m"), ("yaw_rad", "rad"), ("s_m", "m"), ("d_m", "m"), ("lane", ""),
    ("speed_mps", "m/s"), ("accel_mps2", "m/s^2"),
)  # fmt: skip
MARKERS_NAME, EGO_NAME = "CoopSimEvents", "CoopSimEgo"


STAMPS = ("measured", "simulation")
#: How long the outlets stay open after the drive's last marker while a recorder is on them:
#: liblsl ships samples from a thread, and what it has not shipped when the outlet goes (the
#: service's process ending a moment after ``drive_end``) is lost. Measured with LabRecorder's
#: own recorder on one outlet after another, 50 markers pushed just before each went: 19-32 of
#: 250 recorded without the wait, 250 of 250 with 2 s. liblsl has no flush, so this is a margin,
#: not a condition.
LINGER_S = 2.0


class LslOutlets:
    """A loop observer publishing the run's events and the ego's state on LSL (one per process: a
    service's drives share the outlets, so LabRecorder keeps one stream of each across drives)."""

    def __init__(
        self, session: str, step_length_s: float = 0.1, drive_info: Mapping[str, Any] | None = None, stamps: str = "simulation"
    ) -> None:
        if stamps not in STAMPS:
            raise ValueError(f"stamps {stamps!r}: give one of {', '.join(STAMPS)}")
        self.markers = lsl.outlet(MARKERS_NAME, "Markers", [("marker", "")], None, "string", f"coop-sim-{session}-events")
        # one sample per step while a drive runs: none between drives, or while a drive is paused,
        # or for a step shown late; its stamps are measured, so a reader must not dejitter them
        self.ego = lsl.outlet(
            EGO_NAME, "EgoState", EGO_CHANNELS, 1.0 / step_length_s, "double64", f"coop-sim-{session}-ego", can_drop_samples=True
        )
        self.drive_info = dict(drive_info or {})
        self.measured = stamps == "measured"
        self.t0 = 0.0
        self.step_t_s = 0.0
        self.step = 0
        self._pending: list[tuple[dict[str, Any], float]] = []
        """Events of the step being computed: pushed with its frame's stamp once it is published."""

    def _stamp(self, t_s: float) -> float:
        if self.measured:
            return lsl.local_clock()
        return self.t0 + t_s

    def _marker(self, fields: Mapping[str, Any], t_s: float, stamp: float) -> None:
        self.markers.push([json.dumps({**fields, "t_s": t_s, "step": self.step}, sort_keys=True)], stamp)

    def _flush(self, stamp: float) -> None:
        for fields, t_s in self._pending:
            self._marker(fields, t_s, stamp if self.measured else self.t0 + t_s)
        self._pending.clear()

    def on_start(self, scenario: Any, mode: str, corridor: Any) -> None:
        self.t0, self.step_t_s, self.step, self._pending = lsl.local_clock(), 0.0, 0, []
        start = {**self.drive_info, "kind": "drive_start", "scenario": scenario.name, "seed": scenario.seed, "mode": mode}
        self._marker(start, 0.0, self.t0)

    def on_step(self, snapshot: Any, record: Any, beliefs: Any) -> None:
        self.step, self.step_t_s = snapshot.step, snapshot.t_s
        stamp = self._stamp(snapshot.t_s)
        e = snapshot.ego
        if e is not None:
            values = [snapshot.t_s, e.x_m, e.y_m, e.yaw_rad, e.s_m, e.d_m, float(e.lane), e.speed_mps, e.accel_mps2]
            self.ego.push(values, stamp)
        self._flush(stamp)

    def on_event(self, event: Any) -> None:
        fields = {k: v for k, v in asdict(event).items() if v is not None and v != "" and k != "t_s"}
        self._pending.append(({**fields, "kind": str(event.kind)}, event.t_s))

    def on_end(self, end_reason: str) -> None:
        stamp = self._stamp(self.step_t_s)
        self._flush(stamp)
        self._marker({**self.drive_info, "kind": "drive_end", "reason": end_reason}, self.step_t_s, stamp)

    def wait_for_recorder(self, timeout_s: float) -> bool:
        """Wait up to ``timeout_s`` until both streams have a consumer: a recorder such as
        LabRecorder, which finds a service's streams some time after they appear (a new stream at
        its next look, a known source id when it reconnects), so a drive started at once would lose
        its first markers and samples. False if the time ran out."""
        deadline = lsl.local_clock() + timeout_s
        return all(o.wait_for_consumers(deadline - lsl.local_clock()) for o in (self.markers, self.ego))

    def close(self, linger_s: float = LINGER_S) -> None:
        """Close both outlets, after ``linger_s`` if a recorder is on either (:data:`LINGER_S`)."""
        if linger_s > 0 and any(o.has_consumers() for o in (self.markers, self.ego)):
            time.sleep(linger_s)
        del self.markers, self.ego


class MarkerFeed:
    """The experimenter console's live view of a service's ``CoopSimEvents`` markers: resolved
    without blocking (a short look every ``retry_s``), read without waiting; the inlet recovers
    by itself when the next drive's service makes the stream anew under the same source id."""

    def __init__(self, session: str, retry_s: float = 2.0) -> None:
        self.inlet = lsl.LiveInlet(f"name='{MARKERS_NAME}' and source_id='coop-sim-{session}-events'", retry_s)

    def take(self) -> list[dict[str, Any]]:
        """The markers that arrived since the last call (decoded)."""
        return [json.loads(sample[0]) for sample in self.inlet.pull()]
