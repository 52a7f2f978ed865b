"""The driver view as an input device: its button and pointer gaze published on Zenoh as a bridge would.

A driver view (``/driver``) sends its presses (space, a mouse button, a gamepad or wheel button)
and, with ``--pointer-gaze``, its pointer as gaze up its WebSocket (``/ws/driver``). This module
checks each message and publishes it: ``coop.button/1`` with source ``hmi-button``, ``coop.gaze/1``
with source ``pointer`` and ``"pointer": true``, each under its liveliness token
(``bridge/hmi-button``, ``bridge/pointer``) while a driver view is connected. A malformed message
is counted (``bad_input`` in ``/api/status``) and dropped.

Their device time is the page's clock. The offset to the simulation clock is the page's clock
against this service's (pings over the WebSocket: :class:`coop_sim.human.clocks.RoundTripOffset`)
plus this service's against the co-simulation service's clock messages
(:class:`coop_sim.human.clocks.SimClock`: the simulation runs at ``--speed`` x real time, so the
offset depends on the message's time), in every message as ``clock_offset_us`` and, with its rate,
on ``offset/<source>`` (``coop.clock-offset/1``). Before both are known nothing is published
(counted as ``input_waiting_for_clock``).
"""

from __future__ import annotations

import asyncio
import json
import math
import time
from collections.abc import Callable, Iterable
from dataclasses import dataclass
from typing import Any, Protocol

from coop_sim.contracts.wire import BUTTON_SCHEMA, GAZE_SCHEMA, OFFSET_SCHEMA
from coop_sim.hmi.hub import HmiStats
from coop_sim.human.clocks import RoundTripOffset, SimClock
from coop_sim.transport.payload import BadMessage, decode

PING_SCHEMA = "coop.ping/1"
#: A published offset is published again when a message's offset is more than this (us) off its line.
OFFSET_REPUBLISH_US = 2000


class InputBus(Protocol):
    """The Zenoh side of the driver input (``HmiBus.enable_input``: a session of the bridge role)."""

    def set_bridge(self, name: str, online: bool) -> None: ...

    def publish_input(self, topic: str, message: dict[str, Any]) -> None: ...

    def publish_offset(self, name: str, message: dict[str, Any]) -> None: ...


def now_us() -> int:
    return round(time.time() * 1e6)


class DriverClock:
    """The driver view's clock -> simulation time: the page against this service (round trips of
    the pings) plus this service against the simulation (its clock messages fitted at the
    simulation's rate; taken as lost after 2 s, and three message intervals, without one)."""

    def __init__(self) -> None:
        self.page = RoundTripOffset(keep=8)
        """service - page clock."""
        self.sim = SimClock(window_s=1.0, stale_s=2.0)
        """simulation clock against the service's."""

    def pong(self, sent_us: int, page_us: int) -> None:
        self.page.exchange(sent_us, page_us, now_us())

    def clock(self, t_us: int) -> None:
        self.sim.observe(t_us, now_us(), time.monotonic())

    def offset_us(self, page_us: int | None = None) -> int | None:
        """simulation time - page time (us) at page time ``page_us`` (default: now), or None before
        both clocks are known."""
        page = self.page.best()
        if page is None:
            return None
        at = now_us() - page[0] if page_us is None else page_us
        sim = self.sim.to_sim_us(at + page[0], time.monotonic())
        return None if sim is None else sim - at

    def rate(self) -> float | None:
        """Simulation seconds per page second (None: not known)."""
        return self.sim.rate(time.monotonic())


@dataclass(eq=False)  # one per connection: compared and hashed by identity
class DriverView:
    """One connected driver view: ``send`` queues a text to it; its hello says what it sends."""

    send: Callable[[str], None]
    hello: bool = False
    """It said hello: a driver view (its presses are published)."""
    pointer: bool = False
    """... whose pointer is published as gaze."""


class DriverInput:
    """The driver views' input -> Zenoh, on the event loop ``loop``; counts in ``stats``."""

    def __init__(self, loop: asyncio.AbstractEventLoop, stats: HmiStats, *, pointer_gaze: bool, panel_names: Iterable[str]) -> None:
        self.loop = loop
        self.stats = stats
        self.pointer_gaze = pointer_gaze
        self.panel_names = frozenset(panel_names)
        self.clock = DriverClock()
        self.bus: InputBus | None = None
        self.views: set[DriverView] = set()
        self.seqs: dict[str, int] = {}
        self.offsets_sent: dict[str, tuple[int, float, int]] = {}
        """Per source: the (offset us, rate, device time us) last published on its offset key."""

    def attach(self, bus: InputBus) -> None:
        self.bus = bus

    def on_clock(self, t_us: int) -> None:
        """The co-simulation service's clock (called on Zenoh's thread)."""
        self.loop.call_soon_threadsafe(self.clock.clock, t_us)

    def open(self, send: Callable[[str], None]) -> DriverView:
        view = DriverView(send)
        self.views.add(view)
        return view

    def close(self, view: DriverView) -> None:
        self.views.discard(view)
        self.update_tokens()

    def update_tokens(self) -> None:
        """Hold ``bridge/hmi-button`` while a driver view said hello, ``bridge/pointer`` while one
        sends its pointer."""
        if self.bus is None:
            return
        self.bus.set_bridge("hmi-button", any(v.hello for v in self.views))
        self.bus.set_bridge("pointer", any(v.pointer for v in self.views))

    async def keep_pinging(self, view: DriverView, first_s: float = 0.1, then_s: float = 1.0) -> None:
        """Clock exchanges with a driver view once it said hello: five ``first_s`` apart, then one
        every ``then_s`` (run as a task; cancelled when the view goes)."""
        n = 0
        while True:
            if view.hello:
                view.send(json.dumps({"schema": PING_SCHEMA, "sent_us": now_us()}))
                n += 1
            await asyncio.sleep(first_s if n < 5 else then_s)

    def message(self, view: DriverView, text: str) -> None:
        """A message from a driver view: hello, pong, button or gaze (malformed: counted, dropped)."""
        try:
            m = decode(text, "gaze")  # the wire's limits (size, nesting, numbers)
            kind = m["type"]
            if kind == "hello":
                view.hello = True
                view.pointer = bool(m.get("pointer")) and self.pointer_gaze
                self.update_tokens()
            elif kind == "pong":
                self.clock.pong(_uint(m, "sent_us"), _uint(m, "page_us"))
            elif kind == "button":
                self._publish("button", {"schema": BUTTON_SCHEMA, "device_time_us": _uint(m, "device_time_us"),
                                         "input": str(m.get("input", ""))[:64]}, "hmi-button")  # fmt: skip
            elif kind == "gaze":
                if view.pointer:
                    self._publish("gaze", self._gaze(m), "pointer")
            else:
                raise ValueError(f"type {kind!r}")
        except (BadMessage, ValueError, KeyError, TypeError) as exc:
            self.stats.bad_input += 1
            self.stats.last_error = f"driver input: {exc}"

    def _gaze(self, m: dict[str, Any]) -> dict[str, Any]:
        x, y = float(m["x_px"]), float(m["y_px"])
        if not (math.isfinite(x) and math.isfinite(y)) or not isinstance(m.get("valid"), bool):
            raise ValueError("x_px, y_px, valid")
        panel = str(m["panel"])
        if panel not in self.panel_names:
            raise ValueError(f"panel {panel!r}")
        return {"schema": GAZE_SCHEMA, "device_time_us": _uint(m, "device_time_us"), "panel": panel,
                "x_px": round(x, 2), "y_px": round(y, 2), "valid": m["valid"], "pointer": True}  # fmt: skip

    def _publish(self, topic: str, msg: dict[str, Any], source: str) -> None:
        device_us = msg["device_time_us"]
        off, rate = self.clock.offset_us(device_us), self.clock.rate()
        if off is None or rate is None or self.bus is None:
            self.stats.input_waiting_for_clock += 1
            return
        seq = self.seqs.get(source, 0)
        self.seqs[source] = seq + 1
        sent = self.offsets_sent.get(source)
        # the published line (offset at its device time, rate) against this message's offset
        if sent is None or abs(sent[0] + (sent[1] - 1.0) * (device_us - sent[2]) - off) > OFFSET_REPUBLISH_US:
            self.offsets_sent[source] = (off, rate, device_us)
            self.bus.publish_offset(source, offset_message(source, off, self.clock.page.best(), rate=rate, device_time_us=device_us))
        self.bus.publish_input(topic, {**msg, "seq": seq, "source": source, "clock_offset_us": off})
        if topic == "button":
            self.stats.buttons_published += 1
        else:
            self.stats.gaze_published += 1

    def status(self) -> dict[str, Any]:
        return {"driver_clock_offset_us": self.clock.offset_us(), "driver_clock_rate": self.clock.rate()}


def offset_message(
    source: str, offset_us: int, page: tuple[int, int] | None, *, rate: float = 1.0, device_time_us: int = 0
) -> dict[str, Any]:
    """The ``coop.clock-offset/1`` message of a source; ``page``: (offset, round trip) of the page's
    clock; ``offset_us`` holds at ``device_time_us`` and changes at ``rate - 1`` us per us after it."""
    return {"schema": OFFSET_SCHEMA, "source": source, "offset_us": offset_us, "rtt_us": page[1] if page else None,
            "rate": rate, "device_time_us": device_time_us}  # fmt: skip


def _uint(m: dict[str, Any], k: str) -> int:
    v = m[k]
    if isinstance(v, bool) or not isinstance(v, int | float) or not math.isfinite(v) or v < 0:
        raise ValueError(f"{k} must be a non-negative number")
    return round(v)
