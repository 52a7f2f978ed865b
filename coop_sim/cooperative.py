"""The human side in the loop: gaze and button input -> selection -> injected prediction.

A *source* delivers the session's messages up to the current simulation time: in process
(:class:`ReplaySource`, the default for batch runs) or through the Zenoh replay bridge
(:mod:`coop_sim.zenoh_bus`). :class:`HumanStage` drains it on the loop thread, keeps the gaze
history and the ego's poses, and on each button press selects a vehicle (Eq. 1-2) among the
perceived ones and injects its lane change towards the side it is on. Nothing else is overridden:
the planner still plans.
"""

from __future__ import annotations

import bisect
import json
import math
from pathlib import Path
from typing import Any, Protocol

from coop_sim.display import Display
from coop_sim.foresight import DIRECTION_NAMES, Foresight, direction_from_side
from coop_sim.frames import Corridor
from coop_sim.gaze import DEFAULT_LOOK_HEIGHT_M, LOOK_HEIGHT_M, Candidate, HumanInput, SelectionConfig, Session, read_session, select
from coop_sim.perception import Track
from coop_sim.types import EGO_ID, Event, WorldSnapshot

GAZE_DIR = Path(__file__).resolve().parent.parent / "gaze"


class Source(Protocol):
    def poll(self, t_s: float) -> list[tuple[str, Any]]:
        """Messages (topic, payload) that arrived up to simulation time ``t_s``."""
        ...

    def online(self) -> bool: ...


class ReplaySource:
    """A recorded session replayed in process, in lockstep with the simulation clock."""

    def __init__(self, session: Session) -> None:
        self._messages = list(session.messages)
        self._times = [m.get("device_time_us", 0) * 1e-6 for _, m in self._messages]
        self._next = 0

    def poll(self, t_s: float) -> list[tuple[str, Any]]:
        end = bisect.bisect_right(self._times, t_s + 1e-9)
        out, self._next = self._messages[self._next : end], max(self._next, end)
        return out

    def online(self) -> bool:
        return True


class ZenohSource:
    """The driver's input from an eye-tracker bridge process over Zenoh.

    Every step the service publishes its clock; the bridge publishes what its device recorded up to
    that time. ``lockstep`` (batch runs, deterministic): the service then waits until the bridge
    says it has published everything up to now. Otherwise (the live service) it takes what has
    arrived and never waits. If the bridge disappears the run goes on without input (``automated``
    behaviour) and picks it up again when it returns.

    ``session_file``: start ``gaze/replay_bridge.py`` on it (None: a bridge started elsewhere);
    ``wait_for_bridge_s``: how long to wait for the bridge at the start (0: not at all).
    """

    def __init__(
        self,
        session_file: Path | None,
        session_name: str,
        port: int,
        *,
        lockstep: bool = True,
        sync_timeout_s: float = 10.0,
        wait_for_bridge_s: float = 20.0,
    ) -> None:
        import subprocess
        import sys

        from coop_sim.zenoh_bus import ServiceBus

        self.bus = ServiceBus(session_name, port)
        self.lockstep = lockstep
        self.sync_timeout_s = sync_timeout_s
        self.events: list[tuple[bool, str]] = []
        self.proc = None
        try:
            if session_file is not None:
                bridge = Path(__file__).resolve().parent.parent / "gaze" / "replay_bridge.py"
                flag = "--lockstep" if lockstep else "--live"
                cmd = [sys.executable, str(bridge), str(session_file), "--session", session_name, "--port", str(port), flag]
                self.proc = subprocess.Popen(cmd)
            if wait_for_bridge_s > 0:
                if not self.bus.wait_for_bridge(wait_for_bridge_s):
                    raise RuntimeError(
                        f"no eye-tracker bridge appeared on Zenoh session {session_name!r} (port {port}) within {wait_for_bridge_s:g} s"
                    )
                self.bus.changes.clear()  # the bridge being there at the start is not an event
        except Exception:
            self.close()
            raise

    def _note_changes(self) -> None:
        self.bus.bridge_changes()
        self.events += [(online, k) for k, online in self.bus.changes]
        self.bus.changes.clear()

    def poll(self, t_s: float) -> list[tuple[str, Any]]:
        self._note_changes()
        if self.bus.bridges:
            self.bus.publish_clock(t_s)
            if self.lockstep:
                self.bus.wait_synced(t_s, self.sync_timeout_s)
                self._note_changes()
        return self.bus.drain()

    def online(self) -> bool:
        return bool(self.bus.bridges)

    def publish_feedback(self, feedback: dict[str, Any]) -> None:
        """The press feedback for the HMI (``coop/v1/<session>/feedback``)."""
        self.bus.publish_feedback(feedback)

    def close(self) -> None:
        if self.proc is not None and self.proc.poll() is None:
            self.proc.terminate()
            try:
                self.proc.wait(timeout=10)
            except Exception:
                self.proc.kill()
        self.bus.close()


def session_path(scenario_name: str) -> Path:
    return GAZE_DIR / f"{scenario_name}.gaze.jsonl"


def session_for(scenario: Any) -> Session:
    """The scenario's recorded session (nominal run), or one the virtual driver makes for a variant
    from an ``automated`` reference run of that variant."""
    path = session_path(scenario.name)
    if scenario.variant == 0 and path.exists():
        return read_session(path)
    return generate_session(scenario)


def generate_session(scenario: Any) -> Session:
    from coop_sim.loop import run_scenario
    from coop_sim.virtual_driver import make_session

    if scenario.driver is None:
        raise ValueError(f"{scenario.source}: cooperative mode needs a [driver] table (the virtual driver's target) or a recorded session")
    ref = run_scenario(scenario, "automated")
    rec = ref.recorder
    return make_session(scenario.name, scenario.driver, rec.ego, rec.vehicles, rec.events, Display())


class HumanStage:
    def __init__(self, corridor: Corridor, source: Source, display: Display | None = None, config: SelectionConfig | None = None) -> None:
        self.corridor = corridor
        self.source = source
        self.display = display or Display()
        self.config = config or SelectionConfig()
        self.input = HumanInput(self.display)
        self._pose_t: list[float] = []
        self._poses: list[tuple[float, float, float]] = []
        self.pending_events: list[Event] = []
        """Bridge presence changes, emitted by the loop after ``drain``."""

    def drain(self, snapshot: WorldSnapshot) -> None:
        """Take in what arrived up to now (every step, on the loop thread)."""
        ego = snapshot.ego
        if ego is not None:
            self._pose_t.append(snapshot.t_s)
            self._poses.append((ego.x_m, ego.y_m, ego.yaw_rad))
        for topic, payload in self.source.poll(snapshot.t_s):
            (self.input.add_gaze if topic == "gaze" else self.input.add_button)(payload)
        for online, name in getattr(self.source, "events", []):
            kind = "bridge_online" if online else "bridge_offline"
            self.pending_events.append(Event(t_s=snapshot.t_s, kind=kind, vehicle_id=EGO_ID, detail=name))
        if hasattr(self.source, "events"):
            self.source.events.clear()

    def _feedback(self, events: list[Event], item: dict[str, Any]) -> None:
        """What the press got (the vehicle and direction, or why nothing): published for the HMI and
        recorded as a ``feedback`` event whose detail is the message's JSON, so a replay shows
        exactly what the live HMI showed."""
        events.append(Event(t_s=item["t_s"], kind="feedback", vehicle_id=item.get("selected") or EGO_ID, detail=json.dumps(item)))
        publish = getattr(self.source, "publish_feedback", None)
        if publish is not None:
            publish(item)

    def _pose_at(self, t_s: float) -> tuple[float, float, float]:
        i = max(0, min(len(self._poses) - 1, bisect.bisect_right(self._pose_t, t_s + 1e-9) - 1))
        return self._poses[i]

    def presses(self, snapshot: WorldSnapshot, tracks: dict[str, Track], foresight: Foresight, behaviour: str) -> list[Event]:
        """Handle the button presses that arrived: select, inject, give feedback."""
        events: list[Event] = []
        ego = snapshot.ego
        assert ego is not None
        while self.input.presses:
            press = self.input.presses.popleft()
            t = snapshot.t_s
            events.append(Event(t_s=t, kind="button", vehicle_id=EGO_ID, detail=f"seq {press.seq} at device {press.t_s:.2f} s"))
            samples = self.input.window(press.t_s, self.config.window_s)
            rays = [self.display.ray_world(s.panel, s.x_px, s.y_px, *self._pose_at(s.t_s)) for s in samples]
            cands = [
                Candidate(
                    vehicle_id=tr.vehicle_id, x_m=xy[0], y_m=xy[1], z_m=LOOK_HEIGHT_M.get(tr.vtype, DEFAULT_LOOK_HEIGHT_M), lane=tr.lane
                )
                for tr in tracks.values()
                if tr.confirmed
                for xy in [self.corridor.to_world(tr.s_m, tr.d_m)]
            ]
            sel = select(rays, cands, self.config)
            if sel.vehicle_id is None:
                events.append(Event(t_s=t, kind="selection_rejected", vehicle_id=EGO_ID, detail=sel.reason))
                self._feedback(events, {"t_s": t, "selected": None, "reason": sel.reason})
                continue
            lane = tracks[sel.vehicle_id].lane
            direction = direction_from_side(lane, self.corridor.lane_of_d(ego.d_m))
            angle = math.degrees(math.asin(min(sel.e_best, 1.0)))
            detail = f"e = {sel.e_best:.4f} ({angle:.2f} deg), runner-up {sel.e_second:.4f}, {sel.n_samples} samples"
            if direction is None:
                events.append(
                    Event(
                        t_s=t,
                        kind="selection_rejected",
                        vehicle_id=sel.vehicle_id,
                        detail=f"in the ego's lane: no lane change to inject; {detail}",
                    )
                )
                self._feedback(events, {"t_s": t, "selected": sel.vehicle_id, "reason": "same lane"})
                continue
            events.append(Event(t_s=t, kind="selection", vehicle_id=sel.vehicle_id, detail=f"{DIRECTION_NAMES[direction]}; {detail}"))
            if sel.vehicle_id in foresight.predictor.injections.active:
                # a second press on the same vehicle cancels its injection
                cancelled = foresight.cancel(sel.vehicle_id, t)
                if cancelled is not None:
                    events.append(cancelled)
                self._feedback(events, {"t_s": t, "selected": sel.vehicle_id, "reason": "cancelled"})
                continue
            injected = foresight.inject(sel.vehicle_id, direction, t, behaviour)
            events.append(injected)
            if injected.kind == "injection":
                self._feedback(
                    events, {"t_s": t, "selected": sel.vehicle_id, "direction": DIRECTION_NAMES[direction], "reason": "selected"}
                )
            else:  # e.g. no lane on that side
                self._feedback(events, {"t_s": t, "selected": sel.vehicle_id, "reason": "rejected", "detail": injected.detail})
        return events
