"""The HMI service's hub: the Zenoh messages fanned out to the browsers, and the service's status.

The Zenoh peer (``transport.zenoh_bus.HmiBus``) hands every ``scene`` and ``feedback`` message and
every change of who is online to the hub (on Zenoh's threads; the hub moves them to the event
loop). Each message is decoded with the wire's limits and validated; a bad one is counted by reason
(``/api/status``) and dropped. Scenes are latest-wins per browser (a slow page skips stale scenes,
never lags behind); feedback and status messages are all delivered. While a browser is connected
the hub holds the liveliness token ``hmi/viewer`` (the co-simulation service waits for it). Not
linked to the service after a few seconds, the HMI says why in one line (:class:`ServiceLink`,
watched by :class:`coop_sim.transport.link_check.LinkWatch`), on its output and in the status
(``link_problem``) for the page.

The hub knows browsers as sockets with ``send_str`` and ``close`` (an aiohttp WebSocket), so it
runs without a web server in the unit tests.
"""

from __future__ import annotations

import asyncio
import json
import sys
import time
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any, Protocol

from coop_sim.contracts.wire import HMI_STATUS_SCHEMA as STATUS_SCHEMA
from coop_sim.contracts.wire import SERVICE_TOKEN
from coop_sim.hmi.scene import validate_feedback, validate_scene
from coop_sim.transport.link_check import LinkWatch, link_problem
from coop_sim.transport.payload import BadCounts, BadMessage, decode


class Socket(Protocol):
    """A browser's connection as the hub uses it."""

    @property
    def closed(self) -> bool: ...

    async def send_str(self, data: str) -> None: ...

    async def close(self) -> Any: ...


class ViewerBus(Protocol):
    def set_viewing(self, viewing: bool) -> None: ...


@dataclass
class HmiStats:
    """What ``/api/status`` counts: the hub's messages and the driver input's (``driver_input``)."""

    scenes: int = 0
    feedback: int = 0
    bad_scenes: int = 0
    bad_feedback: int = 0
    last_error: str = ""
    bad: BadCounts = field(default_factory=BadCounts)
    presence: dict[str, bool] = field(default_factory=dict)
    buttons_published: int = 0
    gaze_published: int = 0
    bad_input: int = 0
    input_waiting_for_clock: int = 0
    sockets_refused: int = 0
    """WebSockets opened without the page's secret (``access``)."""


class Client:
    """One browser: the latest scene (latest wins) and a queue of everything else."""

    def __init__(self, socket: Socket) -> None:
        self.socket = socket
        self.scene: str | None = None
        self.queue: deque[str] = deque()
        self.wake = asyncio.Event()

    def offer_scene(self, text: str) -> None:
        self.scene = text
        self.wake.set()

    def offer(self, text: str) -> None:
        self.queue.append(text)
        self.wake.set()

    async def pump(self) -> None:
        """Send what is offered until the socket closes (run as a task; cancelled when it closes)."""
        while not self.socket.closed:
            await self.wake.wait()
            self.wake.clear()
            while self.queue:
                await self.socket.send_str(self.queue.popleft())
            if self.scene is not None:
                text, self.scene = self.scene, None
                await self.socket.send_str(text)


class ServiceLink:
    """The HMI's link to the co-simulation service as a :class:`~coop_sim.transport.link_check.LinkWatch`
    asks it: linked while the service's liveliness token is seen (``seen``, set on Zenoh's thread);
    ``bus``: the HMI's Zenoh peer (its ``session`` and the ``connect`` endpoints)."""

    def __init__(self, session_name: str) -> None:
        self.session_name = session_name
        self.bus: Any = None
        self.seen = False

    def linked(self) -> bool:
        return self.seen

    def link_problem(self) -> str:
        return link_problem(self.bus.session, self.bus.connect, self.session_name, role="hmi")


class Hub:
    """Fan-out of the Zenoh messages to the browsers, on the event loop ``loop``. ``more_status``
    adds to the status (the driver input's clock)."""

    def __init__(
        self, loop: asyncio.AbstractEventLoop, session: str, stats: HmiStats, more_status: Callable[[], dict[str, Any]] = dict
    ) -> None:
        self.loop = loop
        self.session = session
        self.stats = stats
        self.more_status = more_status
        self.clients: set[Client] = set()
        self.bus: ViewerBus | None = None
        self.latest_scene: str | None = None
        self.latest_bridge_online: bool | None = None
        self.latest_layers: str | None = None
        """The last scene's ``layers`` (None before the first scene): in the status, so a page that
        joins mid-drive, or between drives, knows at once whether to draw the layers."""
        self.link = ServiceLink(session)
        self.link_problem: str | None = None
        """Why the HMI has not linked to the service (None: linked, or not said yet)."""

    def attach(self, bus: ViewerBus) -> None:
        """The Zenoh peer that announces a viewer (it is opened with this hub's callbacks)."""
        self.bus = bus

    def join(self, socket: Socket) -> Client:
        """A browser connected: it gets the status and the latest scene at once, then everything."""
        client = Client(socket)
        self.clients.add(client)
        self._update_viewer()
        client.offer(json.dumps(self.status()))
        if self.latest_scene is not None:
            client.offer_scene(self.latest_scene)
        return client

    def leave(self, client: Client) -> None:
        self.clients.discard(client)
        self._update_viewer()

    async def close_all(self) -> None:
        for c in list(self.clients):
            await c.socket.close()

    def _update_viewer(self) -> None:
        if self.bus is not None:
            self.bus.set_viewing(bool(self.clients))

    # called on Zenoh's threads
    def on_scene(self, payload: bytes) -> None:
        self.loop.call_soon_threadsafe(self._scene, payload)

    def on_feedback(self, payload: bytes) -> None:
        self.loop.call_soon_threadsafe(self._feedback, payload)

    def on_presence(self, name: str, online: bool) -> None:
        if name == SERVICE_TOKEN:
            self.link.seen = online
        self.loop.call_soon_threadsafe(self._presence, name, online)

    def watch_link(self, bus: Any) -> LinkWatch:
        """Watch the link of the HMI's Zenoh peer ``bus`` (its ``session``, its ``connect``
        endpoints) to the service: not linked after a few seconds, the line goes to stderr and into
        the status. Stop the watch before the bus closes."""
        self.link.bus = bus
        return LinkWatch(self.link, self.on_link)

    def on_link(self, line: str) -> None:
        """The link watch's line (on its thread): on stderr, and kept for the status while not linked."""
        print(f"coop-sim hmi: {line}", file=sys.stderr, flush=True)
        self.loop.call_soon_threadsafe(self._link, line)

    # on the event loop
    def _decode(self, payload: bytes, kind: str) -> dict[str, Any] | None:
        why: str | None
        msg: dict[str, Any] | None
        try:
            msg = decode(payload, kind)
        except BadMessage as exc:
            msg, why = None, exc.reason
        else:
            why = validate_scene(msg) if kind == "scene" else validate_feedback(msg)
        if why is not None:
            if kind == "scene":
                self.stats.bad_scenes += 1
            else:
                self.stats.bad_feedback += 1
            self.stats.bad.add(kind, why)
            self.stats.last_error = f"{kind}: {why}"
            return None
        return msg

    def _scene(self, payload: bytes) -> None:
        msg = self._decode(payload, "scene")
        if msg is None:
            return
        self.stats.scenes += 1
        self.latest_bridge_online = msg.get("bridge_online")
        layers = msg.get("layers") or "on"
        changed = layers != self.latest_layers
        self.latest_layers = layers
        msg["received_unix_ms"] = time.time() * 1e3
        self.latest_scene = json.dumps(msg)
        for c in self.clients:
            if changed:  # a drive with other layers began: the status says so before its first scene
                c.offer(json.dumps(self.status()))
            c.offer_scene(self.latest_scene)

    def _feedback(self, payload: bytes) -> None:
        msg = self._decode(payload, "feedback")
        if msg is None:
            return
        self.stats.feedback += 1
        text = json.dumps(msg)
        for c in self.clients:
            c.offer(text)

    def _link(self, line: str) -> None:
        self.link_problem = None if self.link.seen else line
        self._send_status()

    def _presence(self, name: str, online: bool) -> None:
        self.stats.presence[name] = online
        if name == SERVICE_TOKEN and online:
            self.link_problem = None
        self._send_status()

    def _send_status(self) -> None:
        text = json.dumps(self.status())
        for c in self.clients:
            c.offer(text)

    def status(self) -> dict[str, Any]:
        s = self.stats
        return {
            "schema": STATUS_SCHEMA,
            "mode": "live",
            "session": self.session,
            "cosim_online": any(on for k, on in s.presence.items() if k.startswith("service/")),
            # the co-simulation service knows (the bridge is its peer, not necessarily ours)
            "bridge_online": self.latest_bridge_online,
            # why the HMI has not linked to the service, one line (None: linked, or not yet said)
            "link_problem": self.link_problem,
            # the GUI's layers of the drive being shown (a study factor; None before any scene)
            "layers": self.latest_layers,
            "presence": s.presence,
            "scenes": s.scenes,
            "feedback": s.feedback,
            "bad_scenes": s.bad_scenes,
            "bad_feedback": s.bad_feedback,
            "bad_by_reason": s.bad.as_dict(),
            "last_error": s.last_error,
            "clients": len(self.clients),
            "buttons_published": s.buttons_published,
            "gaze_published": s.gaze_published,
            "bad_input": s.bad_input,
            "input_waiting_for_clock": s.input_waiting_for_clock,
            "sockets_refused": s.sockets_refused,
            **self.more_status(),
        }
