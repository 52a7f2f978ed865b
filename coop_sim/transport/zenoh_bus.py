"""The Zenoh adapter: the only module of coop-sim that imports zenoh.

Implements the bus seams of :mod:`coop_sim.transport.bus` (key expressions and schemas:
:mod:`coop_sim.contracts.wire`).

Sessions are peers on explicit loopback endpoints with multicast scouting off
(``services/*.json5``). Gaze arrives through a latest-wins ring channel, buttons and sync through
FIFOs; all are drained on the loop thread with ``try_recv``. Every entity belongs to a session that
is closed in ``close()`` (a session left open hangs the process at exit).
"""

from __future__ import annotations

import json
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import zenoh

from coop_sim.contracts import wire
from coop_sim.contracts.wire import CLOCK_SCHEMA, FEEDBACK_SCHEMA, SYNC_SCHEMA, bridge_token, key
from coop_sim.paths import zenoh_config_file


def config(role: str, port: int, file: Path | str | None = None) -> zenoh.Config:
    """The config of ``services/<role>.json5`` with the loopback port replaced, or ``file`` as it is
    (``--zenoh-config FILE``: e.g. the LAN pair in ``services/lan/``)."""
    if file is not None:
        try:
            return zenoh.Config.from_json5(Path(file).read_text())
        except OSError as exc:
            raise ValueError(f"--zenoh-config {file}: cannot read it ({exc})") from None
        except Exception as exc:  # zenoh raises its own error type for a bad config
            raise ValueError(f"--zenoh-config {file}: not a valid Zenoh config ({exc})") from None
    text = zenoh_config_file(role).read_text()
    return zenoh.Config.from_json5(text.replace("tcp/127.0.0.1:7447", f"tcp/127.0.0.1:{port}"))


@dataclass
class BusStats:
    gaze: int = 0
    buttons: int = 0
    bad: int = 0
    waits_timed_out: int = 0


class ServiceBus:
    """The co-simulation side: publishes the clock, receives gaze, buttons and sync; sees the bridge."""

    def __init__(self, session_name: str, port: int, config_file: Path | str | None = None) -> None:
        self.name = session_name
        self.session = zenoh.open(config("cosim", port, config_file))
        try:
            self.clock_pub = self.session.declare_publisher(
                key(session_name, wire.CLOCK), express=True, congestion_control=zenoh.CongestionControl.BLOCK
            )
            self.feedback_pub = self.session.declare_publisher(key(session_name, wire.FEEDBACK))
            self.scene_pub = self.session.declare_publisher(key(session_name, wire.SCENE))
            self.gaze_sub = self.session.declare_subscriber(key(session_name, wire.GAZE), zenoh.handlers.RingChannel(512))
            self.button_sub = self.session.declare_subscriber(key(session_name, wire.BUTTON), zenoh.handlers.FifoChannel(1024))
            self.sync_sub = self.session.declare_subscriber(key(session_name, wire.SYNC), zenoh.handlers.FifoChannel(1024))
            self.offset_sub = self.session.declare_subscriber(key(session_name, wire.OFFSETS), zenoh.handlers.RingChannel(64))
            self.alive_sub = self.session.liveliness().declare_subscriber(
                key(session_name, wire.BRIDGE_TOKENS), history=True, handler=zenoh.handlers.FifoChannel(64)
            )
            self.token = self.session.liveliness().declare_token(key(session_name, wire.SERVICE_TOKEN))
            self.viewers_sub = self.session.liveliness().declare_subscriber(
                key(session_name, wire.HMI_TOKENS), history=True, handler=zenoh.handlers.FifoChannel(64)
            )
        except Exception:
            self.session.close()
            raise
        self.bridges: set[str] = set()
        self._changes: list[tuple[str, bool]] = []
        """Bridge presence changes not yet taken by the caller."""
        self.stats = BusStats()
        self.synced_us = -1
        self._viewer = False
        self._inbox: list[tuple[str, bytes]] = []
        self._owed = [0, 0]
        """Gaze samples and buttons the bridge's syncs announced that have not arrived yet (negative:
        arrived before their sync, the usual order)."""

    def close(self) -> None:
        self.session.close()

    def has_viewer(self) -> bool:
        """Whether an HMI has a page open (its ``hmi/viewer`` liveliness token)."""
        while (s := self.viewers_sub.try_recv()) is not None:
            self._viewer = s.kind == zenoh.SampleKind.PUT
        return self._viewer

    def _presence(self) -> None:
        """Take in liveliness changes of the bridges (kept until ``take_presence_changes``)."""
        while (s := self.alive_sub.try_recv()) is not None:
            k = str(s.key_expr)
            online = s.kind == zenoh.SampleKind.PUT
            (self.bridges.add if online else self.bridges.discard)(k)
            self._changes.append((k, online))

    def take_presence_changes(self) -> list[tuple[str, bool]]:
        self._presence()
        out, self._changes = self._changes, []
        return out

    def bridges_online(self) -> bool:
        self._presence()
        return bool(self.bridges)

    def bridge_listening(self) -> bool:
        return self.bridges_online() and bool(self.clock_pub.matching_status.matching)  # type: ignore[attr-defined]

    def wait_for_bridge(self, timeout_s: float) -> bool:
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            if self.bridge_listening():
                return True
            time.sleep(0.01)
        return False

    def publish_clock(self, t_s: float) -> None:
        self.clock_pub.put(json.dumps({"schema": CLOCK_SCHEMA, "t_us": round(t_s * 1e6)}))

    def _pull(self) -> None:
        """Move what has arrived into the inbox, counting it."""
        while (s := self.gaze_sub.try_recv()) is not None:
            self._inbox.append(("gaze", s.payload.to_bytes()))
            self.stats.gaze += 1
            self._owed[0] -= 1
        while (s := self.button_sub.try_recv()) is not None:
            self._inbox.append(("button", s.payload.to_bytes()))
            self.stats.buttons += 1
            self._owed[1] -= 1

    def wait_synced(self, t_s: float, timeout_s: float, arrival_timeout_s: float = 10.0) -> bool:
        """Wait until the bridge says it published everything up to ``t_s`` (lockstep), and until
        everything it counted in its syncs has arrived: Zenoh orders samples per key, not across
        keys, so a sync can overtake the last gaze samples published before it. What does not
        arrive within ``arrival_timeout_s`` (e.g. gaze the ring channel dropped) is written off."""
        target = round(t_s * 1e6)
        deadline = time.monotonic() + timeout_s
        synced_at: float | None = None
        while True:
            self._pull()
            if self.synced_us >= target:
                if max(self._owed) <= 0:
                    return True
                synced_at = synced_at or time.monotonic()
                if time.monotonic() > synced_at + arrival_timeout_s:
                    self._owed = [min(0, n) for n in self._owed]
                    self.stats.waits_timed_out += 1
                    return False
            s = self.sync_sub.try_recv()
            if s is None:
                if time.monotonic() > deadline:
                    self.stats.waits_timed_out += 1
                    return False
                if not self.bridges_online():
                    return False
                time.sleep(0.0002)
                continue
            try:
                m = json.loads(s.payload.to_bytes())
                if m.get("schema") == SYNC_SCHEMA and isinstance(m.get("up_to_us"), int):
                    self.synced_us = max(self.synced_us, m["up_to_us"])
                    self._owed[0] += int(m.get("gaze", 0))
                    self._owed[1] += int(m.get("buttons", 0))
                else:
                    self.stats.bad += 1
            except (ValueError, TypeError):
                self.stats.bad += 1

    def drain(self) -> list[tuple[str, bytes]]:
        """What arrived since the last drain: gaze samples (latest-wins channel) and buttons."""
        self._pull()
        out, self._inbox = self._inbox, []
        return out

    def drain_offsets(self) -> list[bytes]:
        out = []
        while (s := self.offset_sub.try_recv()) is not None:
            out.append(s.payload.to_bytes())
        return out

    def publish_feedback(self, feedback: dict[str, Any]) -> None:
        self.feedback_pub.put(json.dumps({"schema": FEEDBACK_SCHEMA, **feedback}))

    def publish_scene(self, payload: bytes) -> None:
        self.scene_pub.put(payload)


class HmiBus:
    """The HMI web service's side: scene and feedback messages and who is online, delivered to
    callbacks on Zenoh's threads (the caller hands them to its event loop)."""

    def __init__(
        self,
        session_name: str,
        port: int,
        on_scene: Callable[[bytes], None],
        on_feedback: Callable[[bytes], None],
        on_presence: Callable[[str, bool], None],
        config_file: Path | str | None = None,
    ) -> None:
        self.session = zenoh.open(config("hmi", port, config_file))
        try:
            self.scene_sub = self.session.declare_subscriber(key(session_name, wire.SCENE), lambda s: on_scene(s.payload.to_bytes()))
            self.feedback_sub = self.session.declare_subscriber(
                key(session_name, wire.FEEDBACK), lambda s: on_feedback(s.payload.to_bytes())
            )
            prefix = key(session_name, "")

            def presence(s: zenoh.Sample) -> None:
                on_presence(str(s.key_expr).removeprefix(prefix), s.kind == zenoh.SampleKind.PUT)

            self.alive_sub = self.session.liveliness().declare_subscriber(key(session_name, wire.ALL_TOKENS), presence, history=True)
        except Exception:
            self.session.close()
            raise
        self._session_name = session_name
        self._viewer_key = key(session_name, wire.VIEWER_TOKEN)
        self._viewer_token: Any = None

    def enable_input(self, on_clock: Callable[[int], None]) -> None:
        """Be the bridge of the driver view's input: publish its presses (and, as the pointer-as-gaze
        source, its pointer) on ``button``/``gaze`` and the clock offsets on ``offset/<name>``;
        ``on_clock(t_us)`` gets the service's clock (on Zenoh's thread)."""
        s = self.session
        self._input_pubs = {
            "gaze": s.declare_publisher(key(self._session_name, wire.GAZE), express=True),
            "button": s.declare_publisher(
                key(self._session_name, wire.BUTTON), express=True, congestion_control=zenoh.CongestionControl.BLOCK
            ),
        }

        def clock(sample: zenoh.Sample) -> None:
            try:
                on_clock(int(json.loads(sample.payload.to_bytes())["t_us"]))
            except (ValueError, KeyError, TypeError):
                pass

        self.clock_sub = s.declare_subscriber(key(self._session_name, wire.CLOCK), clock)
        self._tokens: dict[str, Any] = {}

    def set_bridge(self, name: str, online: bool) -> None:
        """Declare (or undeclare) the liveliness token ``bridge/<name>`` of an input source."""
        if online and name not in self._tokens:
            self._tokens[name] = self.session.liveliness().declare_token(bridge_token(self._session_name, name))
        elif not online and name in self._tokens:
            self._tokens.pop(name).undeclare()

    def publish_input(self, topic: str, message: dict[str, Any]) -> None:
        self._input_pubs[topic].put(json.dumps(message))

    def publish_offset(self, name: str, message: dict[str, Any]) -> None:
        self.session.put(wire.offset_key(self._session_name, name), json.dumps(message))

    def set_viewing(self, viewing: bool) -> None:
        """Announce (liveliness token ``hmi/viewer``) whether a browser has the page open."""
        if viewing and self._viewer_token is None:
            self._viewer_token = self.session.liveliness().declare_token(self._viewer_key)
        elif not viewing and self._viewer_token is not None:
            self._viewer_token.undeclare()
            self._viewer_token = None

    def close(self) -> None:
        self.session.close()


class BridgeBus:
    """The eye-tracker bridge side: publishes gaze, buttons and sync; follows the clock."""

    def __init__(self, session_name: str, port: int, bridge_name: str = "replay", config_file: Path | str | None = None) -> None:
        self.session = zenoh.open(config("bridge", port, config_file))
        self.session_name, self.bridge_name = session_name, bridge_name
        try:
            # express: sent at once, not batched (a press must not wait for a batch to fill);
            # buttons and syncs block rather than drop under congestion, gaze may drop (latest wins)
            self.gaze_pub = self.session.declare_publisher(key(session_name, wire.GAZE), express=True)
            self.button_pub = self.session.declare_publisher(
                key(session_name, wire.BUTTON), express=True, congestion_control=zenoh.CongestionControl.BLOCK
            )
            self.sync_pub = self.session.declare_publisher(
                key(session_name, wire.SYNC), express=True, congestion_control=zenoh.CongestionControl.BLOCK
            )
            self.clock_sub = self.session.declare_subscriber(key(session_name, wire.CLOCK), zenoh.handlers.FifoChannel(4096))
            self.token = self.session.liveliness().declare_token(bridge_token(session_name, bridge_name))
        except Exception:
            self.session.close()
            raise
        self.unsynced = [0, 0]
        """Gaze samples and buttons published since the last sync (the next sync announces them)."""

    def close(self) -> None:
        self.session.close()

    def publish(self, topic: str, message: dict[str, Any]) -> None:
        self.publish_raw(topic, json.dumps(message).encode())

    def publish_raw(self, topic: str, payload: bytes) -> None:
        if topic == "gaze":
            self.gaze_pub.put(payload)
            self.unsynced[0] += 1
        else:
            self.button_pub.put(payload)
            self.unsynced[1] += 1

    def publish_offset(self, offset_us: int, **extra: Any) -> None:
        """This bridge's device clock offset to the simulation clock (``coop/v1/S/offset/<name>``)."""
        msg = {"schema": wire.OFFSET_SCHEMA, "source": self.bridge_name, "offset_us": int(offset_us), **extra}
        self.session.put(wire.offset_key(self.session_name, self.bridge_name), json.dumps(msg))

    def sync(self, up_to_us: int) -> None:
        """Everything up to ``up_to_us`` is published: that many gaze samples and buttons since the
        last sync (counts per sync, so a restarted bridge or a duplicate presence report cannot skew them)."""
        gaze, buttons = self.unsynced
        self.sync_pub.put(json.dumps({"schema": SYNC_SCHEMA, "up_to_us": up_to_us, "gaze": gaze, "buttons": buttons}))
        self.unsynced = [0, 0]

    def next_clock(self, timeout_s: float) -> int | None:
        """The next clock time (us) from the service, or None after ``timeout_s``."""
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            s = self.clock_sub.try_recv()
            if s is not None:
                try:
                    m = json.loads(s.payload.to_bytes())
                    return int(m["t_us"])
                except (ValueError, KeyError, TypeError):
                    continue
            time.sleep(0.0002)
        return None
