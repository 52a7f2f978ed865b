"""An in-memory bus: the service and bridge seams of :mod:`coop_sim.transport.bus` joined in one
process, for tests of the logic above the bus (lockstep sources, bridges) without Zenoh.

Single-threaded and deterministic: a clock published by the service is handed to the bridge's
``on_clock`` callback at once, and whatever the bridge publishes in it is there for the service's
next ``drain``.
"""

from __future__ import annotations

import json
from collections.abc import Callable
from typing import Any


class MemoryBridgeBus:
    """The bridge's end of a :class:`MemoryServiceBus`."""

    def __init__(self, service: MemoryServiceBus, name: str = "memory") -> None:
        self.service = service
        self.name = name
        self.clocks: list[int] = []
        self.closed = False

    def publish(self, topic: str, message: dict[str, Any]) -> None:
        self.service.inbox.append((topic, json.dumps(message).encode()))

    def sync(self, up_to_us: int) -> None:
        self.service.synced_us = max(self.service.synced_us, up_to_us)

    def next_clock(self, timeout_s: float) -> int | None:
        return self.clocks.pop(0) if self.clocks else None

    def close(self) -> None:
        self.closed = True
        self.service.set_bridge(self.name, False)


class MemoryServiceBus:
    """The service's end; ``connect_bridge`` attaches a bridge whose ``on_clock`` runs at each clock."""

    def __init__(self) -> None:
        self.inbox: list[tuple[str, bytes]] = []
        self.synced_us = -1
        self.feedback: list[dict[str, Any]] = []
        self.scenes: list[bytes] = []
        self.clock_us: list[int] = []
        self.viewer = False
        self._bridges: dict[str, Callable[[int], None] | None] = {}
        self._changes: list[tuple[str, bool]] = []
        self.closed = False

    def connect_bridge(self, name: str = "memory", on_clock: Callable[[int], None] | None = None) -> MemoryBridgeBus:
        self.set_bridge(name, True, on_clock)
        return MemoryBridgeBus(self, name)

    def set_bridge(self, name: str, online: bool, on_clock: Callable[[int], None] | None = None) -> None:
        key = f"bridge/{name}"
        if online:
            self._bridges[key] = on_clock
        else:
            self._bridges.pop(key, None)
        self._changes.append((key, online))

    def publish_clock(self, t_s: float) -> None:
        t_us = round(t_s * 1e6)
        self.clock_us.append(t_us)
        for on_clock in list(self._bridges.values()):
            if on_clock is not None:
                on_clock(t_us)

    def wait_synced(self, t_s: float, timeout_s: float) -> bool:
        return bool(self._bridges) and self.synced_us >= round(t_s * 1e6)

    def drain(self) -> list[tuple[str, bytes]]:
        out, self.inbox = self.inbox, []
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
