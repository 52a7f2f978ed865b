"""Where the driver's input comes from: the :class:`Source` seam and its two implementations.

:class:`ReplaySource` replays a recorded session in this process, in lockstep with the simulation
clock (batch runs). :class:`BusSource` takes it from an eye-tracker bridge over a message bus
(:mod:`coop_sim.transport.bus`; Zenoh in practice), in lockstep or live.
"""

from __future__ import annotations

import bisect
from collections.abc import Callable
from typing import Any, Protocol

from coop_sim.human.display import Display
from coop_sim.human.messages import parse_button, parse_gaze
from coop_sim.human.session import Session
from coop_sim.transport.bus import ServiceBus
from coop_sim.transport.payload import BadCounts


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
        self._times = [m.get("device_time_us", 0) * 1e-6 for _, m in self._messages]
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


def _field_check(display: Display) -> Callable[[str, dict[str, Any]], None]:
    def check(topic: str, m: dict[str, Any]) -> None:
        if topic == "gaze":
            parse_gaze(m, display)
        else:
            parse_button(m)

    return check


class BusSource:
    """The driver's input from an eye-tracker bridge process over a bus.

    Every step the service publishes its clock; the bridge publishes what its device recorded up to
    that time. ``lockstep`` (batch runs, deterministic): the service then waits until the bridge
    says it has published everything up to now. Otherwise (the live service) it takes what has
    arrived and never waits. If the bridge disappears the run goes on without input (``automated``
    behaviour) and picks it up again when it returns. The caller owns the bus (and closes it).
    """

    def __init__(self, bus: ServiceBus, *, lockstep: bool = True, sync_timeout_s: float = 10.0) -> None:
        self.bus = bus
        if hasattr(bus, "check"):  # the bus checks every field before it counts a message as arrived
            bus.check = _field_check(Display())
        self.lockstep = lockstep
        self.sync_timeout_s = sync_timeout_s
        self._changes: list[tuple[bool, str]] = []

    def _note_changes(self) -> None:
        self._changes += [(online, k) for k, online in self.bus.take_presence_changes()]

    def poll(self, t_s: float) -> list[tuple[str, Any]]:
        self._note_changes()
        if self.bus.bridges_online():
            self.bus.publish_clock(t_s)
            if self.lockstep:
                self.bus.wait_synced(t_s, self.sync_timeout_s)
                self._note_changes()
        return self.bus.drain()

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
