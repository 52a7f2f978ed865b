"""The human stage of the loop: gaze and button input -> selection -> injected prediction.

A :class:`~coop_sim.human.sources.Source` delivers the driver's messages up to the current
simulation time. :class:`HumanStage` drains it on the loop thread, keeps the gaze history and the
ego's poses, and on each button press selects a vehicle (Eq. 1-2) among the perceived ones and
injects its lane change towards the side it is on. Nothing else is overridden: the planner still
plans.
"""

from __future__ import annotations

import bisect
import json
import math
from typing import Any

from coop_sim.contracts import wire
from coop_sim.contracts.direction import direction_from_side
from coop_sim.human.display import Display
from coop_sim.human.input import HumanInput, input_summary
from coop_sim.human.selection import Candidate, SelectionConfig, look_height_m, select_at_samples
from coop_sim.human.sources import Source
from coop_sim.perception.tracker import Track
from coop_sim.prediction.foresight import Foresight
from coop_sim.world.road import Corridor
from coop_sim.world.types import EGO_ID, Event, WorldSnapshot


def _finite_or_none(x: float) -> float | None:
    return x if math.isfinite(x) else None


#: How long the perceived vehicles' positions are kept (the gaze samples a press uses are younger).
HISTORY_S = 2.0


class HumanStage:
    def __init__(self, corridor: Corridor, source: Source, display: Display | None = None, config: SelectionConfig | None = None) -> None:
        self.corridor = corridor
        self.source = source
        bus = getattr(source, "bad", None)
        self._bus_bad_before = bus.copy() if bus is not None else None
        """What the source's bus had refused before this run (a live service's bus outlives its runs)."""
        self.display = display or Display()
        self.config = config or SelectionConfig()
        self.input = HumanInput(self.display)
        self._pose_t: list[float] = []
        self._seen_t: list[float] = []
        self._seen: list[dict[str, tuple[float, float, float, int]]] = []
        self._poses: list[tuple[float, float, float]] = []
        self._events: list[Event] = []
        """Bridge presence changes since the last ``take_events``."""

    def drain(self, snapshot: WorldSnapshot) -> None:
        """Take in what arrived up to now (every step, on the loop thread)."""
        ego = snapshot.ego
        if ego is not None:
            self._pose_t.append(snapshot.t_s)
            self._poses.append((ego.x_m, ego.y_m, ego.yaw_rad))
        for topic, payload in self.source.poll(snapshot.t_s):
            (self.input.add_gaze if topic == wire.GAZE else self.input.add_button)(payload, snapshot.t_s)
        for online, name in self.source.presence_changes():
            kind = "bridge_online" if online else "bridge_offline"
            self._events.append(Event(t_s=snapshot.t_s, kind=kind, vehicle_id=EGO_ID, detail=name))

    def input_summary(self) -> dict[str, Any]:
        """Refused and duplicate messages of the run (here and on the source's bus), for the summary."""
        bus = getattr(self.source, "bad", None)
        if bus is not None and self._bus_bad_before is not None:
            bus = bus.since(self._bus_bad_before)
        return input_summary(self.input.bad, *([bus] if bus is not None else []), duplicates=self.input.stats.duplicate)

    def take_events(self) -> list[Event]:
        """Events of the input since the last call (bridge online/offline), for the loop to emit."""
        out, self._events = self._events, []
        return out

    def _feedback(self, events: list[Event], item: dict[str, Any]) -> None:
        """What the press got (the vehicle and direction, or why nothing): published for the HMI and
        recorded as a ``feedback`` event whose detail is the message's JSON, so a replay shows
        exactly what the live HMI showed."""
        events.append(
            Event(
                t_s=item["t_s"], kind="feedback", vehicle_id=item.get("selected") or EGO_ID, detail=json.dumps(item),
                reason=item["reason"], direction=item.get("direction"),
            )
        )  # fmt: skip
        self.source.publish_feedback(item)

    def _pose_at(self, t_s: float) -> tuple[float, float, float]:
        i = max(0, min(len(self._poses) - 1, bisect.bisect_right(self._pose_t, t_s + 1e-9) - 1))
        return self._poses[i]

    def _remember(self, t_s: float, tracks: dict[str, Track]) -> None:
        """The perceived vehicles' look points at this tick (kept for ``HISTORY_S``)."""
        self._seen_t.append(t_s)
        self._seen.append(
            {
                tr.vehicle_id: (*self.corridor.to_world(tr.s_m, tr.d_m), look_height_m(tr.vtype), tr.lane)
                for tr in tracks.values()
                if tr.confirmed
            }
        )
        while self._seen_t and self._seen_t[0] < t_s - HISTORY_S:
            self._seen_t.pop(0)
            self._seen.pop(0)

    def _vehicles_at(self, t_s: float, tracks: dict[str, Track]) -> list[Candidate]:
        """The vehicles perceived now, each where it was at ``t_s`` (interpolated between ticks)."""
        i = bisect.bisect_right(self._seen_t, t_s + 1e-9)
        before = self._seen[i - 1] if i > 0 else None
        after = self._seen[i] if i < len(self._seen) else None
        out = []
        for vid in (tr.vehicle_id for tr in tracks.values() if tr.confirmed):
            a = before.get(vid) if before else None
            b = after.get(vid) if after else None
            if a is not None and b is not None:
                w = (t_s - self._seen_t[i - 1]) / max(self._seen_t[i] - self._seen_t[i - 1], 1e-9)
                x, y, z = (a[k] + w * (b[k] - a[k]) for k in range(3))
                lane = a[3]
            elif a is not None or b is not None:
                x, y, z, lane = a or b  # type: ignore[misc]
            else:
                continue
            out.append(Candidate(vehicle_id=vid, x_m=x, y_m=y, z_m=z, lane=lane))
        return out

    def presses(self, snapshot: WorldSnapshot, tracks: dict[str, Track], foresight: Foresight, behaviour: str) -> list[Event]:
        """Handle the button presses that arrived: select, inject, give feedback."""
        events: list[Event] = []
        ego = snapshot.ego
        assert ego is not None
        self._remember(snapshot.t_s, tracks)
        while self.input.presses:
            press = self.input.presses.popleft()
            t = snapshot.t_s
            events.append(
                Event(
                    t_s=t,
                    kind="button",
                    vehicle_id=EGO_ID,
                    detail=f"seq {press.seq} at device {press.t_s:.2f} s",
                    seq=press.seq,
                    device_t_s=press.t_s,
                )
            )
            if self.input.too_old(press, t):
                events.append(
                    Event(t_s=t, kind="selection_rejected", vehicle_id=EGO_ID, detail=wire.PRESS_TOO_OLD, reason=wire.PRESS_TOO_OLD)
                )
                self._feedback(events, {"t_s": t, "selected": None, "reason": wire.PRESS_TOO_OLD})
                continue
            if self.config.window_s is None:  # the paper's Eq. (2): the sample of the press
                recent = self.input.window(press.t_s, self.config.max_sample_age_s, press.source)
                samples = recent[-1:]
            else:
                samples = self.input.window(press.t_s, self.config.window_s, press.source)
            rays = [self.display.ray_world(s.panel, s.x_px, s.y_px, *self._pose_at(s.t_s)) for s in samples]
            # each sample against the perceived vehicles where they were at its time
            sel = select_at_samples(rays, [self._vehicles_at(s.t_s, tracks) for s in samples], self.config)
            if sel.vehicle_id is None:
                events.append(
                    Event(
                        t_s=t, kind="selection_rejected", vehicle_id=EGO_ID, detail=sel.reason, reason=sel.reason,
                        e_v=_finite_or_none(sel.e_best), e_runner_up=_finite_or_none(sel.e_second), n_samples=sel.n_samples,
                    )
                )  # fmt: skip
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
                        reason=wire.SAME_LANE,
                        e_v=_finite_or_none(sel.e_best),
                        e_runner_up=_finite_or_none(sel.e_second),
                        n_samples=sel.n_samples,
                    )
                )
                self._feedback(events, {"t_s": t, "selected": sel.vehicle_id, "reason": wire.SAME_LANE})
                continue
            events.append(
                Event(
                    t_s=t, kind="selection", vehicle_id=sel.vehicle_id, detail=f"{direction.label}; {detail}", direction=direction.label,
                    e_v=_finite_or_none(sel.e_best), e_runner_up=_finite_or_none(sel.e_second), n_samples=sel.n_samples,
                )
            )  # fmt: skip
            if foresight.is_injected(sel.vehicle_id):
                # a second press on the same vehicle cancels its injection
                cancelled = foresight.cancel(sel.vehicle_id, t)
                if cancelled is not None:
                    events.append(cancelled)
                self._feedback(events, {"t_s": t, "selected": sel.vehicle_id, "reason": wire.CANCELLED})
                continue
            injected = foresight.inject(sel.vehicle_id, direction, t, behaviour)
            events.append(injected)
            if injected.kind == "injection":
                self._feedback(events, {"t_s": t, "selected": sel.vehicle_id, "direction": direction.label, "reason": wire.SELECTED})
            else:  # e.g. no lane on that side
                self._feedback(events, {"t_s": t, "selected": sel.vehicle_id, "reason": wire.REJECTED, "detail": injected.detail})
        return events
