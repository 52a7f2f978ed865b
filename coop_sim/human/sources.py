"""Where the driver's input comes from: the :class:`Source` seam and its implementations.

:class:`ReplaySource` replays a recorded session in this process, in lockstep with the simulation
clock (batch runs). :class:`ParticipantSource` is a virtual participant watching the run it takes
part in (an observer of the loop, as a display is). :class:`BusSource` takes the input from an
eye-tracker bridge over a message bus (:mod:`coop_sim.transport.bus`; Zenoh in practice), in
lockstep or live.
"""

from __future__ import annotations

import bisect
import math
from collections.abc import Callable
from typing import Any, Protocol

from coop_sim.contracts.errors import PeerError
from coop_sim.human.clocks import ClockMap
from coop_sim.human.display import Display
from coop_sim.human.messages import parse_button, parse_gaze, sim_time_us
from coop_sim.human.session import Session, delivery_us
from coop_sim.human.virtual_driver import VirtualDriver
from coop_sim.transport.bus import ServiceBus
from coop_sim.transport.payload import BadCounts, BadMessage, decode
from coop_sim.world.road import Corridor
from coop_sim.world.types import WorldSnapshot


class Source(Protocol):
    def poll(self, t_s: float) -> list[tuple[str, Any]]:
        """Messages (topic, payload) that arrived up to simulation time ``t_s``."""
        ...

    def online(self) -> bool:
        """Whether a bridge delivers input now (an in-process replay always does)."""
        ...

    def presence_changes(self) -> list[tuple[bool, str]]:
        """Bridges that came (True) or went (False) since the last call, as (online, name)."""
        ...

    def publish_feedback(self, feedback: dict[str, Any]) -> None:
        """What a press got, for the HMI (a no-op where nobody listens)."""
        ...


class ReplaySource:
    """A recorded session replayed in process, in lockstep with the simulation clock."""

    def __init__(self, session: Session) -> None:
        self._messages = list(session.messages)
        self._times = [delivery_us(m) * 1e-6 for _, m in self._messages]
        self._next = 0

    def poll(self, t_s: float) -> list[tuple[str, Any]]:
        end = bisect.bisect_right(self._times, t_s + 1e-9)
        out, self._next = self._messages[self._next : end], max(self._next, end)
        return out

    def online(self) -> bool:
        return True

    def presence_changes(self) -> list[tuple[bool, str]]:
        return []

    def publish_feedback(self, feedback: dict[str, Any]) -> None:
        pass


class ParticipantSource(ReplaySource):
    """A virtual participant (:class:`~coop_sim.human.virtual_driver.VirtualDriver`) in the run it
    watches: an observer of the loop that sees each frame after the step, and the source of the
    human stage (a replay of what it has made so far; it does not read the HMI's feedback). What it
    makes while frame k is shown (up to the next frame's time) is delivered at step k + 1: exactly
    when a replay of its recording (:meth:`session`) delivers it, so the two give the same run."""

    def __init__(self, driver: VirtualDriver, scenario_name: str) -> None:
        super().__init__(Session(scenario=scenario_name, description="", messages=()))
        self.driver = driver
        self.scenario_name = scenario_name

    def on_start(self, scenario: object, mode: str, corridor: Corridor) -> None:
        self.driver.start(corridor)

    def on_step(self, snapshot: WorldSnapshot, record: object, beliefs: object) -> None:
        for topic, m in self.driver.see(snapshot):
            self._messages.append((topic, m))
            self._times.append(m["device_time_us"] * 1e-6)

    def on_event(self, event: object) -> None:
        pass

    def on_end(self, end_reason: str) -> None:
        pass

    def session(self) -> Session:
        """What the participant did, as a recorded session (a replay gives the same run)."""
        return Session(scenario=self.scenario_name, description=self.driver.describe(), messages=tuple(self._messages))


def _field_check(display: Display) -> Callable[[str, dict[str, Any]], None]:
    def check(topic: str, m: dict[str, Any]) -> None:
        if topic == "gaze":
            parse_gaze(m, display)
        else:
            parse_button(m)

    return check


#: Live, a press is held at most this long (simulation time) for gaze of its moment or later to
#: arrive (the button's path can be faster than the tracker's); then it goes on with what came.
LIVE_PRESS_WAIT_S = 0.5
#: Lockstep: how long a step waits for an online bridge to say it has published up to the clock
#: before the run fails. A run that went on without the input of that moment would not be the run
#: its seed names (the local pool and Ray would disagree on a loaded machine), so it is not an
#: option to go on; long enough for a bridge process starved by a busy machine.
LOCKSTEP_WAIT_S = 120.0


def _sim_time_s(message: dict[str, Any]) -> float | None:
    """A mapped message's time on the simulation clock (None: one the parser will refuse)."""
    try:
        return sim_time_us(message) * 1e-6
    except BadMessage:
        return None


class BusSource:
    """The driver's input from an eye-tracker bridge process over a bus.

    Every step the service publishes its clock; the bridge publishes what its device recorded up to
    that time. ``lockstep`` (batch runs, deterministic): the service then waits until the bridge
    says it has published everything up to now (a bridge still online that has not within
    ``sync_timeout_s`` fails the run with a :class:`PeerError`). Otherwise (the live service) it takes what has
    arrived and never waits. If the bridge disappears the run goes on without input (``automated``
    behaviour) and picks it up again when it returns. The caller owns the bus (and closes it).
    """

    def __init__(
        self,
        bus: ServiceBus,
        *,
        lockstep: bool = True,
        sync_timeout_s: float = LOCKSTEP_WAIT_S,
        clocks: ClockMap | None = None,
        record: bool = False,
    ) -> None:
        self.bus = bus
        if hasattr(bus, "check"):  # the bus checks every field before it counts a message as arrived
            bus.check = _field_check(Display())
        self.lockstep = lockstep
        self._held: list[tuple[tuple[str, Any], float, Any]] = []
        """Live: presses waiting for the gaze of their moment (item, press time, mapped message)."""
        self._gaze_until_s = -math.inf
        """The latest gaze time (simulation clock) taken in so far."""
        self.sync_timeout_s = sync_timeout_s
        self.clocks = clocks or ClockMap()
        """Live device clocks -> simulation time; refusals counted there."""
        self.record = record
        self.recorded: list[tuple[str, dict[str, Any]]] = []
        """With ``record``: every message used, in simulation time, as a session file's lines
        (``take_recording``)."""
        self._changes: list[tuple[bool, str]] = []

    def _note_changes(self) -> None:
        self._changes += [(online, k) for k, online in self.bus.take_presence_changes()]

    def poll(self, t_s: float) -> list[tuple[str, Any]]:
        self._note_changes()
        if self.bus.bridges_online():
            self.bus.publish_clock(t_s)
            if self.lockstep:
                if not self.bus.wait_synced(t_s, self.sync_timeout_s) and self.bus.bridges_online():
                    raise PeerError(
                        f"lockstep: the eye-tracker bridge online on the bus did not publish up to t = {t_s:.2f} s "
                        f"(or what it announced did not arrive) within {self.sync_timeout_s:g} s; the run stops rather "
                        "than go on without the input of that moment (a bridge process starved or hung?)"
                    )
                self._note_changes()
        for payload in self.bus.drain_offsets():
            try:
                self.clocks.note_offset(decode(payload, "offset"))
            except (BadMessage, ValueError, TypeError):
                pass  # a bad offset message changes no clock (the clock map refuses what it cannot map)
        out: list[tuple[str, Any]] = []
        for topic, msg in self.bus.drain():  # decoded and checked by the bus (transport/lockstep.py)
            mapped = self.clocks.to_sim(topic, msg, t_s)
            if mapped is None:
                continue
            item = (topic, mapped)
            t_msg = _sim_time_s(mapped) if isinstance(mapped, dict) else None
            if topic == "gaze" and t_msg is not None:
                self._gaze_until_s = max(self._gaze_until_s, t_msg)
            if not self.lockstep and topic == "button" and t_msg is not None:
                self._held.append((item, t_msg, mapped))  # released below, once its gaze has come
                continue
            self._take(out, item, mapped, t_s)
        # live, a press can overtake the gaze of its moment (the button and the eye tracker are two
        # paths): it is held until gaze of its time or later has arrived, at most LIVE_PRESS_WAIT_S;
        # it is recorded at the step it is released, so a replay of the recording gives that step
        held, self._held = self._held, []
        for item, t_press, mapped in held:
            if self._gaze_until_s >= t_press - 1e-9 or t_s - t_press >= LIVE_PRESS_WAIT_S - 1e-9:
                self._take(out, item, mapped, t_s)
            else:
                self._held.append((item, t_press, mapped))
        return out

    def _take(self, out: list[tuple[str, Any]], item: tuple[str, Any], mapped: Any, t_s: float) -> None:
        out.append(item)
        if self.record and isinstance(mapped, dict):
            self.recorded.append((item[0], session_line(mapped, t_s)))

    def take_recording(self) -> list[tuple[str, dict[str, Any]]]:
        """The messages recorded since the last call (one run's), for :func:`~coop_sim.human.session.write_session`."""
        out, self.recorded = self.recorded, []
        return out

    def online(self) -> bool:
        return self.bus.bridges_online()

    def presence_changes(self) -> list[tuple[bool, str]]:
        self._note_changes()
        out, self._changes = self._changes, []
        return out

    @property
    def bad(self) -> BadCounts | None:
        """What the bus refused (bad sync messages, payloads that failed to decode), if it counts."""
        return getattr(self.bus, "bad", None)

    def publish_feedback(self, feedback: dict[str, Any]) -> None:
        """The press feedback for the HMI (``coop/v1/<session>/feedback``)."""
        self.bus.publish_feedback(feedback)


def session_line(message: dict[str, Any], delivered_s: float) -> dict[str, Any]:
    """A received message as a recorded session's line: its time on the simulation clock as
    ``device_time_us`` (what the selection used), the step it was taken in as ``delivered_us`` (the
    replay bridge delivers it at that step again), where it came from as ``recorded_source`` and
    ``recorded_device_time_us``."""
    m = {k: v for k, v in message.items() if k not in ("source", "clock_offset_us", "sim_time_us")}
    if "sim_time_us" in message:
        m["device_time_us"] = message["sim_time_us"]
        m["recorded_device_time_us"] = message.get("device_time_us")
    m["recorded_source"] = message.get("source", message.get("recorded_source", "replay"))
    m["delivered_us"] = round(delivered_s * 1e6)
    return m
