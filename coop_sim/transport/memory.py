"""An in-memory bus: the service and bridge seams of :mod:`coop_sim.transport.bus` joined in one
process, for tests of the logic above the bus (lockstep sources, bridges) without Zenoh.

Single-threaded and deterministic: a clock published by the service is handed to each bridge at
once (its ``on_clock`` callback, or the queue its ``next_clock`` reads), and whatever the bridge
publishes is there for the service's next ``drain``. Payloads travel as JSON bytes and the service
takes them in through the same :class:`~coop_sim.transport.lockstep.Lockstep` as the Zenoh bus.
"""

from __future__ import annotations

import json
from collections.abc import Callable
from typing import Any

from coop_sim.transport.lockstep import Lockstep, LockstepReceiver, SyncCounter, clock_payload, clock_time_us
from coop_sim.transport.payload import BadMessage


class MemoryBridgeBus:
    """The bridge's end of a :class:`MemoryServiceBus`; online (its token) from construction to ``close``."""

    def __init__(self, service: MemoryServiceBus, name: str = "memory", on_clock: Callable[[int], None] | None = None) -> None:
        self.service = service
        self.name = name
        self.on_clock = on_clock
        self.clocks: list[int] = []
        """Clock times not yet taken by ``next_clock`` (without ``on_clock``)."""
        self.counter = SyncCounter(name)
        self.closed = False
        service.set_bridge(name, True, self)

    def deliver_clock(self, payload: bytes) -> None:
        try:
            t_us = clock_time_us(payload)
        except BadMessage:
            return
        if self.on_clock is not None:
            self.on_clock(t_us)
        else:
            self.clocks.append(t_us)

    def publish(self, topic: str, message: dict[str, Any]) -> None:
        self.service.inbox.append((topic, json.dumps({**message, "source": self.name}).encode()))
        self.counter.published(topic)

    def sync(self, up_to_us: int) -> None:
        self.service.lockstep.receive("sync", self.counter.sync(up_to_us))

    def next_clock(self, timeout_s: float) -> int | None:
        return self.clocks.pop(0) if self.clocks else None

    def close(self) -> None:
        self.closed = True
        self.service.set_bridge(self.name, False)


class MemoryServiceBus(LockstepReceiver):
    """The service's end; ``connect_bridge`` attaches a bridge whose ``on_clock`` runs at each clock."""

    def __init__(self) -> None:
        self.inbox: list[tuple[str, bytes]] = []
        """Gaze and button payloads arrived and not yet taken in (tests may add to it)."""
        self.lockstep = Lockstep()
        self.feedback: list[dict[str, Any]] = []
        self.scenes: list[bytes] = []
        self.clock_us: list[int] = []
        self.viewer = False
        self._bridges: dict[str, MemoryBridgeBus] = {}
        self._changes: list[tuple[str, bool]] = []
        self._taken: list[tuple[str, dict[str, Any]]] = []
        self.closed = False

    @property
    def synced_us(self) -> int:
        return self.lockstep.synced_us

    def connect_bridge(self, name: str = "memory", on_clock: Callable[[int], None] | None = None) -> MemoryBridgeBus:
        return MemoryBridgeBus(self, name, on_clock)

    def set_bridge(self, name: str, online: bool, bridge: MemoryBridgeBus | None = None) -> None:
        if online and bridge is not None:
            self._bridges[name] = bridge
        elif not online:
            self._bridges.pop(name, None)
        self.lockstep.set_online(name, online)
        self._changes.append((f"bridge/{name}", online))

    def publish_clock(self, t_s: float) -> None:
        t_us = round(t_s * 1e6)
        self.clock_us.append(t_us)
        self.lockstep.clock_us = t_us
        for bridge in list(self._bridges.values()):
            bridge.deliver_clock(clock_payload(t_us))

    def _pull(self) -> None:
        arrived, self.inbox = self.inbox, []
        for topic, raw in arrived:
            m = self.lockstep.receive(topic, raw)
            if m is not None:
                self._taken.append((topic, m))

    def wait_synced(self, t_s: float, timeout_s: float) -> bool:
        """Nothing is on its way in memory: settled now, or never (counted as a wait timed out)."""
        self._pull()
        synced, arrived = self.lockstep.settled(round(t_s * 1e6))
        if synced and arrived:
            return True
        if self.lockstep.online:
            self.lockstep.write_off()
        return False

    def drain(self) -> list[tuple[str, dict[str, Any]]]:
        self._pull()
        out, self._taken = self._taken, []
        return out

    def take_presence_changes(self) -> list[tuple[str, bool]]:
        out, self._changes = self._changes, []
        return out

    def bridges_online(self) -> bool:
        return bool(self._bridges)

    def bridge_listening(self) -> bool:
        return bool(self._bridges)

    def wait_for_bridge(self, timeout_s: float) -> bool:
        return bool(self._bridges)

    def wait_problem(self, bridge: bool) -> str:
        missing = ["no bridge has joined"] * (bridge and not self._bridges) + ["no HMI page is open"] * (not self.viewer)
        return f"in-memory bus: {'; '.join(missing) or 'waiting'}"

    def has_viewer(self) -> bool:
        return self.viewer

    def drain_offsets(self) -> list[bytes]:
        return []

    def publish_feedback(self, feedback: dict[str, Any]) -> None:
        self.feedback.append(feedback)

    def publish_scene(self, payload: bytes) -> None:
        self.scenes.append(payload)

    def close(self) -> None:
        self.closed = True
