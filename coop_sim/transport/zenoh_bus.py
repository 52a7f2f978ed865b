"""The Zenoh adapter, the only module of coop-sim that imports zenoh: its sessions and its buses.

The buses implement the bus seams of :mod:`coop_sim.transport.bus` (key expressions and schemas:
:mod:`coop_sim.contracts.wire`).

Sessions are opened from a role's config: ``services/<role>.json5`` on a loopback port (or a file
given with ``--zenoh-config``, used with its endpoints as they are), with the role's password, its
TLS files and, for the listening service, the users it accepts set as config fields
(``insert_json5``) where the file holds their placeholders (:mod:`coop_sim.transport.credentials`).
Errors say what to do. Sessions are peers on explicit loopback endpoints with
multicast and gossip scouting off (``services/*.json5``), on TLS links with certificates both ways
and authenticated by user and password under the service's access-control list. Gaze, buttons and syncs arrive through callbacks into a
bounded inbox (a flood is dropped and counted, it never blocks Zenoh's receive path), drained and
checked on the loop thread (:mod:`coop_sim.transport.payload`). Every entity belongs to a session
that is closed in ``close()`` (a session left open hangs the process at exit).
"""

from __future__ import annotations

import json
import socket
import threading
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import zenoh

from coop_sim.contracts import wire
from coop_sim.contracts.errors import PeerError
from coop_sim.contracts.wire import FEEDBACK_SCHEMA, bridge_token, key
from coop_sim.paths import zenoh_config_file, zenoh_configs
from coop_sim.transport import credentials, link_check
from coop_sim.transport.lockstep import INBOX_LIMITS, Lockstep, LockstepReceiver, SyncCounter, clock_payload, clock_time_us
from coop_sim.transport.payload import BadCounts, BadMessage


def check_port(port: int) -> int:
    if not 1 <= port <= 65535:
        raise PeerError(f"Zenoh port {port} is not a TCP port: give --zenoh-port 1..65535 (e.g. 7447)")
    return port


def free_port() -> int:
    """A loopback TCP port nothing listens on now (for a self-contained run)."""
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def config(role: str, port: int, file: Path | str | None = None) -> zenoh.Config:
    """The config of ``services/<role>.json5`` on loopback ``port``, or ``file`` (``--zenoh-config
    FILE``, e.g. the LAN pair in ``services/lan/``) with its endpoints as they are; in both the
    role's password, its TLS files and, for the listening service, the dictionary of the users it
    accepts set as fields (``insert_json5``) where the file holds their placeholders."""
    path = Path(file) if file is not None else zenoh_config_file(role)
    shipped = zenoh_configs()
    if file is not None and not path.exists():  # a shipped config by name (lan/bridge), or its path as the docs write it
        name = str(file).removeprefix("services/").removesuffix(".json5")
        path = shipped.get(name, path)
    try:
        text = path.read_text()
    except OSError as exc:
        raise PeerError(
            f"--zenoh-config {path}: cannot read it ({exc.strerror or exc}); give a Zenoh config file (JSON5) or a shipped one's "
            f"name: {', '.join(shipped)}"
        ) from None
    try:
        cfg = zenoh.Config.from_json5(text)
    except Exception as exc:  # zenoh raises its own error type for a bad config
        raise PeerError(f"{path}: not a valid Zenoh config ({str(exc).splitlines()[0][:200]})") from None
    if file is None:  # the loopback default: the service listens on the port, the others connect to it
        for field in ("listen/endpoints", "connect/endpoints"):
            if _field(cfg, field):
                cfg.insert_json5(field, json.dumps([f"tls/127.0.0.1:{check_port(port)}"]))
    if _field(cfg, "transport/auth/usrpwd/password") != "$PASSWORD":
        raise PeerError(f'{path}: no transport.auth.usrpwd.password "$PASSWORD" to fill in; restore the file from the repository')
    # the role's own credentials file; on loopback this machine's set is made at first use, a LAN
    # config's role must have its file (copied from the machine that made them)
    create = file is None
    if role == "cosim":
        _fill(cfg, "transport/auth/usrpwd/dictionary_file", "$USERS_FILE", str(credentials.dictionary_file(create=create)))
    cfg.insert_json5("transport/auth/usrpwd/password", json.dumps(credentials.password(role, create=create)))
    if _field(cfg, "transport/link/tls/root_ca_certificate") == "$TLS_CA":  # mutual TLS: the authority's certificate and the role's own
        tls = credentials.tls_files(role, create=create)
        _fill(cfg, "transport/link/tls/root_ca_certificate", "$TLS_CA", tls["ca"])
        for side in ("listen", "connect"):
            _fill(cfg, f"transport/link/tls/{side}_certificate", "$TLS_CERT", tls["cert"])
            _fill(cfg, f"transport/link/tls/{side}_private_key", "$TLS_KEY", tls["key"])
    return cfg


def _field(cfg: zenoh.Config, field: str) -> Any:
    """A config field's value (None: not set)."""
    return json.loads(cfg.get_json(field))


def _fill(cfg: zenoh.Config, field: str, placeholder: str, value: str) -> None:
    if _field(cfg, field) == placeholder:
        cfg.insert_json5(field, json.dumps(value))


class PortInUse(PeerError):
    """The Zenoh port to listen on is taken."""


def open_session(role: str, port: int, file: Path | str | None = None, cfg: zenoh.Config | None = None) -> zenoh.Session:
    """A Zenoh session of ``role`` (``cfg``: its config, already made); a port in use or refused
    config becomes a :class:`PeerError` that says what to do."""
    cfg = cfg if cfg is not None else config(role, port, file)
    try:
        return zenoh.open(cfg)
    except zenoh.ZError as exc:
        msg = str(exc)
        if "in use" in msg:
            raise PortInUse(
                f"Zenoh port {port} is in use (another coop-sim serve or run?): choose another --zenoh-port, or stop the process that holds it"
            ) from None
        raise PeerError(f"cannot open the Zenoh session of the {role} on port {port}: {msg.split(' at /')[0]}") from None


class _Inbox:
    """Samples a callback subscriber hands over from Zenoh's threads, held for the loop thread
    (bounded per topic: a flood is dropped and counted, never blocks Zenoh's receive path)."""

    def __init__(self) -> None:
        self._lock = threading.Lock()
        self._items: list[tuple[str, bytes]] = []
        self._counts = dict.fromkeys(INBOX_LIMITS, 0)
        self.overflow = dict.fromkeys(INBOX_LIMITS, 0)

    def put(self, topic: str, sample: zenoh.Sample) -> None:
        with self._lock:
            if self._counts[topic] >= INBOX_LIMITS[topic]:
                self.overflow[topic] += 1
                return
            self._counts[topic] += 1
            self._items.append((topic, sample.payload.to_bytes()))

    def take(self) -> list[tuple[str, bytes]]:
        with self._lock:
            out, self._items = self._items, []
            self._counts = dict.fromkeys(INBOX_LIMITS, 0)
            return out


class ServiceBus(LockstepReceiver):
    """The co-simulation side: publishes the clock, receives gaze, buttons and sync; sees the bridge.

    Every arriving payload is decoded and checked here (:mod:`coop_sim.transport.payload`): a bad
    one is counted in ``bad`` by kind and reason and dropped; a repeated (topic, source, seq) is
    left to the human stage, which checks every field first. Gaze and buttons go on as decoded
    objects. Lockstep is per bridge: each online bridge (its liveliness token
    ``bridge/<name>``) must sync, with ``source`` its name, up to the clock, and everything it
    counted in its syncs must have arrived; a sync past the last published clock is refused.
    """

    def __init__(self, session_name: str, port: int | None, config_file: Path | str | None = None) -> None:
        """Listens on ``port``; None: a free loopback port (``self.port``); ``config_file``: a Zenoh
        config used with its own endpoints (``--zenoh-config``)."""
        self.name = session_name
        if config_file is not None:
            self.port = port or 0
            cfg = config("cosim", self.port, config_file)
            self.session = open_session("cosim", self.port, config_file, cfg)
            self.listen = [str(e) for e in _field(cfg, "listen/endpoints") or []]
        elif port is None:
            for attempt in range(5):  # another process may take the free port before we listen
                self.port = free_port()
                try:
                    self.session = open_session("cosim", self.port)
                    break
                except PortInUse:
                    if attempt == 4:
                        raise
        else:
            self.port = port
            self.session = open_session("cosim", port)
        if config_file is None:
            self.listen = [f"tls/127.0.0.1:{self.port}"]
        """The endpoints it listens on, as its config gives them (``--zenoh-config``) or loopback."""
        self._arrived = _Inbox()
        try:
            self.clock_pub = self.session.declare_publisher(
                key(session_name, wire.CLOCK), express=True, congestion_control=zenoh.CongestionControl.BLOCK
            )
            self.feedback_pub = self.session.declare_publisher(key(session_name, wire.FEEDBACK))
            self.scene_pub = self.session.declare_publisher(key(session_name, wire.SCENE))
            self.gaze_sub = self.session.declare_subscriber(key(session_name, wire.GAZE), lambda s: self._arrived.put("gaze", s))
            self.button_sub = self.session.declare_subscriber(key(session_name, wire.BUTTON), lambda s: self._arrived.put("button", s))
            self.sync_sub = self.session.declare_subscriber(key(session_name, wire.SYNC), lambda s: self._arrived.put("sync", s))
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
        self._bridge_prefix = key(session_name, "bridge/")
        self.lockstep = Lockstep()
        """The protocol's bookkeeping: who is online, what they synced, what arrived."""
        self.stats = self.lockstep.stats
        self._changes: list[tuple[str, bool]] = []
        """Bridge presence changes not yet taken by the caller."""
        self._viewer = False
        self._inbox: list[tuple[str, dict[str, Any]]] = []

    @property
    def synced_us(self) -> int:
        """What every online bridge has synced up to (-1: none)."""
        self._presence()
        return self.lockstep.synced_us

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
            self.lockstep.set_online(k.removeprefix(self._bridge_prefix), online)
            self._changes.append((k, online))

    def bridge_names(self) -> list[str]:
        self._presence()
        return sorted(self.lockstep.online)

    def take_presence_changes(self) -> list[tuple[str, bool]]:
        self._presence()
        out, self._changes = self._changes, []
        return out

    def bridges_online(self) -> bool:
        self._presence()
        return bool(self.lockstep.online)

    def bridge_listening(self) -> bool:
        return self.bridges_online() and bool(self.clock_pub.matching_status.matching)  # type: ignore[attr-defined]

    def wait_problem(self, bridge: bool) -> str:
        """Why the bridge (if ``bridge``) or an HMI page is not there yet (:func:`coop_sim.transport.link_check.wait_problem`)."""
        hmi = bool(self.scene_pub.matching_status.matching)  # type: ignore[attr-defined]
        return link_check.wait_problem(self.session, self.listen, self.name, bridge_missing=bridge and not self.bridge_listening(),
                                       hmi_linked=hmi, viewer=self.has_viewer())  # fmt: skip

    def wait_for_bridge(self, timeout_s: float) -> bool:
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            if self.bridge_listening():
                return True
            time.sleep(0.01)
        return False

    def publish_clock(self, t_s: float) -> None:
        self.lockstep.clock_us = round(t_s * 1e6)
        self.clock_pub.put(clock_payload(self.lockstep.clock_us))

    def _pull(self) -> None:
        """Decode what has arrived (the lockstep bookkeeping takes the syncs and counts the rest)
        and move the gaze samples and buttons that passed into the inbox."""
        for topic, raw in self._arrived.take():
            m = self.lockstep.receive(topic, raw)
            if m is not None:
                self._inbox.append((topic, m))
        for topic, n in self._arrived.overflow.items():
            if n:
                self.lockstep.overflowed(topic, n)
                self._arrived.overflow[topic] = 0

    def wait_synced(self, t_s: float, timeout_s: float, arrival_timeout_s: float | None = None) -> bool:
        """Wait until every online bridge says it published everything up to ``t_s`` (lockstep),
        and until everything it counted in its syncs has arrived: Zenoh orders samples per key,
        not across keys, so a sync can overtake the last gaze samples published before it. What
        does not arrive within ``arrival_timeout_s`` (None: ``timeout_s``) of the sync is written off."""
        target = round(t_s * 1e6)
        deadline = time.monotonic() + timeout_s
        synced_at: float | None = None
        arrival_s = timeout_s if arrival_timeout_s is None else arrival_timeout_s
        while True:
            self._pull()
            self._presence()
            synced, arrived = self.lockstep.settled(target)
            if synced:
                if arrived:
                    return True
                synced_at = synced_at or time.monotonic()
                if time.monotonic() > synced_at + arrival_s:
                    self.lockstep.write_off()
                    return False
            elif time.monotonic() > deadline:
                self.stats.waits_timed_out += 1
                return False
            elif not self.bridges_online():
                return False
            time.sleep(0.0002)

    def drain(self) -> list[tuple[str, dict[str, Any]]]:
        """What arrived since the last drain and passed the checks: (topic, decoded message) of the
        gaze samples and buttons."""
        self._pull()
        out, self._inbox = self._inbox, []
        return out

    def drain_offsets(self) -> list[bytes]:
        """The bridges' clock-offset messages since the last call (decoded by the caller)."""
        out = []
        while (s := self.offset_sub.try_recv()) is not None:
            out.append(s.payload.to_bytes())
        return out

    def publish_feedback(self, feedback: dict[str, Any]) -> None:
        now_ms = time.time() * 1e3  # wall clock when the stage handled the press (latency measurements)
        self.feedback_pub.put(json.dumps({"schema": FEEDBACK_SCHEMA, **feedback, "published_unix_ms": now_ms}))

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
        on_clock: Callable[[int], None] | None = None,
    ) -> None:
        """``on_clock``: also be the driver view's input bridge (:meth:`enable_input`)."""
        self._port, self._config_file = port, config_file
        self._session_name = session_name
        self._input: zenoh.Session | None = None
        cfg = config("hmi", port, config_file)
        self.connect = endpoints(cfg)
        self.session = open_session("hmi", port, config_file, cfg)
        try:
            self.scene_sub = self.session.declare_subscriber(key(session_name, wire.SCENE), lambda s: on_scene(s.payload.to_bytes()))
            self.feedback_sub = self.session.declare_subscriber(
                key(session_name, wire.FEEDBACK), lambda s: on_feedback(s.payload.to_bytes())
            )
            prefix = key(session_name, "")

            def presence(s: zenoh.Sample) -> None:
                on_presence(str(s.key_expr).removeprefix(prefix), s.kind == zenoh.SampleKind.PUT)

            self.alive_sub = self.session.liveliness().declare_subscriber(key(session_name, wire.ALL_TOKENS), presence, history=True)
            if on_clock is not None:
                self.enable_input(on_clock)
        except BaseException:
            self.close()
            raise
        self._viewer_key = key(session_name, wire.VIEWER_TOKEN)
        self._viewer_token: Any = None
        self._tokens: dict[str, Any] = {}

    def enable_input(self, on_clock: Callable[[int], None]) -> None:
        """Be the bridge of the driver view's input: its presses (and, as the pointer-as-gaze source,
        its pointer) go out on ``button``/``gaze`` and the clock offsets on ``offset/<name>``, from a
        session of the *bridge* role (only the bridge may speak for the driver: the access-control
        list of the service); ``on_clock(t_us)`` gets the service's clock (on Zenoh's thread)."""
        s = self._input = open_session("bridge", self._port, self._config_file)
        self._input_pubs = {
            "gaze": s.declare_publisher(key(self._session_name, wire.GAZE), express=True),
            "button": s.declare_publisher(
                key(self._session_name, wire.BUTTON), express=True, congestion_control=zenoh.CongestionControl.BLOCK
            ),
        }

        def clock(sample: zenoh.Sample) -> None:
            try:
                on_clock(clock_time_us(sample.payload.to_bytes()))
            except BadMessage:
                pass

        self.clock_sub = s.declare_subscriber(key(self._session_name, wire.CLOCK), clock)

    def set_bridge(self, name: str, online: bool) -> None:
        """Declare (or undeclare) the liveliness token ``bridge/<name>`` of an input source."""
        if self._input is None:
            return
        if online and name not in self._tokens:
            self._tokens[name] = self._input.liveliness().declare_token(bridge_token(self._session_name, name))
        elif not online and name in self._tokens:
            self._tokens.pop(name).undeclare()

    def publish_input(self, topic: str, message: dict[str, Any]) -> None:
        self._input_pubs[topic].put(json.dumps(message))

    def publish_offset(self, name: str, message: dict[str, Any]) -> None:
        if self._input is not None:
            self._input.put(wire.offset_key(self._session_name, name), json.dumps(message))

    def set_viewing(self, viewing: bool) -> None:
        """Announce (liveliness token ``hmi/viewer``) whether a browser has the page open."""
        if viewing and self._viewer_token is None:
            self._viewer_token = self.session.liveliness().declare_token(self._viewer_key)
        elif not viewing and self._viewer_token is not None:
            self._viewer_token.undeclare()
            self._viewer_token = None

    def close(self) -> None:
        if self._input is not None:
            self._input.close()
        self.session.close()


def endpoints(cfg: zenoh.Config) -> list[str]:
    """The endpoints a config connects to (``tls/HOST:PORT``)."""
    return [str(e) for e in _field(cfg, "connect/endpoints") or []]


class BridgeBus:
    """The eye-tracker bridge side: publishes gaze, buttons and sync (each stamped with ``source``,
    the bridge's name); follows the clock (checked: bad clock messages are counted in ``bad``)."""

    def __init__(self, session_name: str, port: int, bridge_name: str = "replay", config_file: Path | str | None = None) -> None:
        self.session_name, self.bridge_name = session_name, bridge_name
        cfg = config("bridge", port, config_file)
        self.connect = endpoints(cfg)
        self.session = open_session("bridge", port, config_file, cfg)
        try:
            # express: sent at once, not batched (a press must not wait for a batch to fill);
            # everything blocks rather than drops under congestion (lockstep counts every message)
            self.gaze_pub = self.session.declare_publisher(
                key(session_name, wire.GAZE), express=True, congestion_control=zenoh.CongestionControl.BLOCK
            )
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
        self.counter = SyncCounter(bridge_name)
        """What was published since the last sync (the next sync announces it)."""
        self.bad = BadCounts()

    def close(self) -> None:
        self.session.close()

    def linked(self) -> bool:
        """Whether the service of this session is there (it subscribes to the gaze)."""
        return bool(self.gaze_pub.matching_status.matching)  # type: ignore[attr-defined]

    def link_problem(self) -> str:
        """Why it is not linked (:func:`coop_sim.transport.link_check.link_problem`)."""
        return link_check.link_problem(self.session, self.connect, self.session_name)

    def publish(self, topic: str, message: dict[str, Any]) -> None:
        self.publish_raw(topic, json.dumps({**message, "source": self.bridge_name}).encode())

    def publish_raw(self, topic: str, payload: bytes) -> None:
        (self.gaze_pub if topic == "gaze" else self.button_pub).put(payload)
        self.counter.published(topic)

    def publish_offset(self, offset_us: int, **extra: Any) -> None:
        """This bridge's device clock offset to the simulation clock (``coop/v1/S/offset/<name>``)."""
        msg = {"schema": wire.OFFSET_SCHEMA, "source": self.bridge_name, "offset_us": int(offset_us), **extra}
        self.session.put(wire.offset_key(self.session_name, self.bridge_name), json.dumps(msg))

    def sync(self, up_to_us: int) -> None:
        """Everything up to ``up_to_us`` is published: that many gaze samples and buttons since the
        last sync (counts per sync, so a restarted bridge or a duplicate presence report cannot skew them)."""
        self.sync_pub.put(self.counter.sync(up_to_us))

    def next_clock(self, timeout_s: float) -> int | None:
        """The next valid clock time (us) from the service, or None after ``timeout_s`` (0: only
        what has arrived already)."""
        deadline = time.monotonic() + timeout_s
        while True:
            s = self.clock_sub.try_recv()
            if s is not None:
                try:
                    return clock_time_us(s.payload.to_bytes())
                except BadMessage as exc:
                    self.bad.add("clock", exc.reason)
                    continue
            if time.monotonic() >= deadline:
                return None
            time.sleep(0.0002)
