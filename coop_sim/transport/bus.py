"""The bus seams: what the co-simulation service and a bridge need from a message bus.

:mod:`coop_sim.transport.zenoh_bus` implements them over Zenoh (peer sessions on explicit
endpoints), :mod:`coop_sim.transport.memory` in memory for tests. Payloads are JSON bytes of the
schemas in :mod:`coop_sim.contracts.wire`; every method is called on the caller's (loop) thread.
"""

from __future__ import annotations

from typing import Any, Protocol


class ServiceBus(Protocol):
    """The co-simulation service's side: publishes the clock, scenes and feedback; receives the
    driver's input from the bridges and sees who is online."""

    def publish_clock(self, t_s: float) -> None: ...

    def wait_synced(self, t_s: float, timeout_s: float) -> bool:
        """Lockstep: wait until every online bridge has published everything up to ``t_s`` and it has
        arrived (False: it did not in time, or no bridge is online)."""
        ...

    def drain(self) -> list[tuple[str, dict[str, Any]]]:
        """(topic, decoded message) of the gaze samples and buttons that arrived since the last
        drain and passed the checks (the lockstep bookkeeping of :mod:`coop_sim.transport.lockstep`)."""
        ...

    def drain_offsets(self) -> list[bytes]:
        """``coop.clock-offset/1`` payloads the live bridges published since the last call."""
        ...

    def take_presence_changes(self) -> list[tuple[str, bool]]:
        """Bridges that came (True) or went (False) since the last call, as (token key, online)."""
        ...

    def bridges_online(self) -> bool: ...

    def bridge_listening(self) -> bool:
        """A bridge is online and subscribed to the clock (a clock published now reaches it)."""
        ...

    def wait_for_bridge(self, timeout_s: float) -> bool: ...

    def wait_problem(self, bridge: bool) -> str:
        """Why the bridge (if ``bridge``) or an HMI page is not there yet, in one line with the
        likeliest causes (said by the service that waits for them)."""
        ...

    def has_viewer(self) -> bool:
        """An HMI has the page open in a browser."""
        ...

    def publish_feedback(self, feedback: dict[str, Any]) -> None: ...

    def publish_scene(self, payload: bytes) -> None: ...

    def close(self) -> None: ...


class BridgeBus(Protocol):
    """An eye-tracker bridge's side: publishes gaze, buttons and (lockstep) syncs; follows the clock."""

    def publish(self, topic: str, message: dict[str, Any]) -> None: ...

    def sync(self, up_to_us: int) -> None: ...

    def next_clock(self, timeout_s: float) -> int | None:
        """The next clock time of the service (microseconds), or None after ``timeout_s``."""
        ...

    def close(self) -> None: ...
