"""The HMI web service (``coop-sim hmi``): serves the driver HMI page (``services/hmi/``) and feeds it.

Live (``coop-sim hmi --port P``): a Zenoh peer (``services/hmi.json5``) subscribed to the session's
``scene`` and ``feedback`` topics and to who is online (liveliness); every browser gets them over a
WebSocket (``/ws``). Scenes are latest-wins per browser (a slow page skips stale scenes, never lags
behind); feedback and presence messages are all delivered. A malformed message is counted
(``/api/status``) and dropped.

Replay (``coop-sim hmi --replay RUN_DIR --port P``): the run's Parquet files become the same scene
messages (:mod:`coop_sim.hmi.replay`), served once at ``/api/replay``; the page plays them on a
timeline. A directory that is not a finished run gets an error page that says why.

The driver view (``/driver``, ``?panel=N`` for one panel per window) renders the world from the
eye point through the display set-up served at ``/api/display`` (``--display``, the same table the
co-simulation service selects with). It is also an input device: its presses (space, a mouse
button, a gamepad or wheel button) and, with ``--pointer-gaze``, its pointer as gaze come up the
WebSocket; this service publishes them on Zenoh as a bridge would (``coop.button/1`` with source
``hmi-button``, ``coop.gaze/1`` with source ``pointer`` and ``"pointer": true``), each with its
liveliness token (``bridge/hmi-button``, ``bridge/pointer``) while a driver view is connected. Their
device time is the page's clock; the offset to the simulation clock is the page's clock against
this service's (WebSocket ping-pong, the exchange of least round trip of the last eight) plus this
service's against the clock messages of the co-simulation service (``coop.clock-offset/1`` on
``offset/<source>``, and in every message as ``clock_offset_us``). Before a clock message has
arrived nothing is published (counted as ``input_waiting_for_clock``).


It binds to loopback unless told otherwise (``--host``). Every request's ``Host`` must name this
service (loopback names by default, more with ``--allow-host``: a DNS-rebinding page gets 421), and
a request that carries an ``Origin`` (a browser's WebSocket, a cross-site fetch) must come from the
page itself, else 403. The GUI's WebSocket (``/ws``) takes frames of at most 4 KiB from the page (which sends
nothing), and closes on a protocol error, a message from the page or a frame too large; a driver
view's (``/ws/driver``) takes its input messages, each decoded with the wire's limits and checked
(bad ones counted and dropped), and closes on a protocol error or a frame too large. Only this
module imports aiohttp.
"""

from __future__ import annotations

import asyncio
import html
import json
import math
import sys
import time
from collections import deque
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from aiohttp import WSMsgType, web

from coop_sim.contracts.errors import RunDirError
from coop_sim.contracts.wire import BUTTON_SCHEMA, GAZE_SCHEMA, OFFSET_SCHEMA
from coop_sim.contracts.wire import HMI_STATUS_SCHEMA as STATUS_SCHEMA
from coop_sim.hmi.replay import batch_runs, load_batch_run, load_replay
from coop_sim.hmi.scene import validate_feedback, validate_scene
from coop_sim.human.display import Display
from coop_sim.paths import hmi_page_dir
from coop_sim.transport.payload import BadCounts, BadMessage, decode

WEB_DIR = hmi_page_dir()
THREE_DIR = WEB_DIR / "node_modules" / "three" / "build"
#: Host names the service answers to unless more are allowed (``--allow-host``).
LOOPBACK_NAMES = ("127.0.0.1", "localhost", "::1")
#: Largest frame the page may send (it sends none: the stream is one way).
WS_MAX_FRAME = 4096


@dataclass
class HmiStats:
    scenes: int = 0
    feedback: int = 0
    bad_scenes: int = 0
    bad_feedback: int = 0
    last_error: str = ""
    bad: BadCounts = field(default_factory=BadCounts)
    clients: int = 0
    presence: dict[str, bool] = field(default_factory=dict)
    buttons_published: int = 0
    gaze_published: int = 0
    bad_input: int = 0
    input_waiting_for_clock: int = 0


class DriverClock:
    """The driver view's clock against this service's (ping-pong) and this service's against the
    simulation clock (the co-simulation service's clock messages): device time -> simulation time."""

    def __init__(self) -> None:
        self.exchanges: deque[tuple[int, int]] = deque(maxlen=8)
        """(round trip, page offset = service - page) in us, of the last pongs."""
        self.sim_offsets: deque[tuple[float, int]] = deque()
        """(wall s, simulation - service clock us) of the clock messages of the last second."""

    @staticmethod
    def now_us() -> int:
        return round(time.time() * 1e6)

    def pong(self, sent_us: int, page_us: int) -> None:
        now = self.now_us()
        rtt = now - sent_us
        if 0 <= rtt < 5_000_000:
            self.exchanges.append((rtt, (sent_us + now) // 2 - page_us))

    def clock(self, t_us: int) -> None:
        now = time.monotonic()
        off = t_us - self.now_us()
        if self.sim_offsets and abs(off - self.sim_offsets[-1][1]) > 1_000_000:
            self.sim_offsets.clear()  # a new run (the clock went back) or a re-based pace
        self.sim_offsets.append((now, off))
        while self.sim_offsets and self.sim_offsets[0][0] < now - 1.0:
            self.sim_offsets.popleft()

    def page_offset_us(self) -> tuple[int, int] | None:
        """(service - page offset, its round trip) of the best recent exchange."""
        return min(self.exchanges)[::-1] if self.exchanges else None

    def offset_us(self) -> int | None:
        """simulation time - page time (us), or None before both clocks are known."""
        page = self.page_offset_us()
        if page is None or not self.sim_offsets or time.monotonic() - self.sim_offsets[-1][0] > 2.0:
            return None
        # the least delayed clock message gives the largest simulation - service offset
        return page[0] + max(o for _, o in self.sim_offsets)


class _Client:
    """One browser: the latest scene (latest wins) and a queue of everything else."""

    def __init__(self, ws: web.WebSocketResponse) -> None:
        self.ws = ws
        self.scene: str | None = None
        self.queue: deque[str] = deque()
        self.wake = asyncio.Event()
        self.driver = False
        """A driver view (its presses are published)."""
        self.pointer = False
        """... whose pointer is published as gaze."""

    def offer_scene(self, text: str) -> None:
        self.scene = text
        self.wake.set()

    def offer(self, text: str) -> None:
        self.queue.append(text)
        self.wake.set()

    async def pump(self) -> None:
        while not self.ws.closed:
            await self.wake.wait()
            self.wake.clear()
            while self.queue:
                await self.ws.send_str(self.queue.popleft())
            if self.scene is not None:
                text, self.scene = self.scene, None
                await self.ws.send_str(text)


class Hub:
    """Fan-out of the Zenoh messages to the browsers, on the event loop."""

    def __init__(self, loop: asyncio.AbstractEventLoop, session: str) -> None:
        self.loop = loop
        self.session = session
        self.clients: set[_Client] = set()

        self.stats = HmiStats()
        self.clock = DriverClock()
        self.bus: Any = None
        self.pointer_gaze = False
        self.panel_names: set[str] = set()
        self.seqs: dict[str, int] = {}
        self.offsets_sent: dict[str, int] = {}
        self.latest_scene: str | None = None
        self.latest_bridge_online: bool | None = None

    # called on Zenoh's threads
    def on_scene(self, payload: bytes) -> None:
        self.loop.call_soon_threadsafe(self._scene, payload)

    def on_feedback(self, payload: bytes) -> None:
        self.loop.call_soon_threadsafe(self._feedback, payload)

    def on_presence(self, name: str, online: bool) -> None:
        self.loop.call_soon_threadsafe(self._presence, name, online)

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
        msg["received_unix_ms"] = time.time() * 1e3
        self.latest_scene = json.dumps(msg)
        for c in self.clients:
            c.offer_scene(self.latest_scene)

    def _feedback(self, payload: bytes) -> None:
        msg = self._decode(payload, "feedback")
        if msg is None:
            return
        self.stats.feedback += 1
        text = json.dumps(msg)
        for c in self.clients:
            c.offer(text)

    # the driver view's input (on the event loop)
    def on_clock(self, t_us: int) -> None:
        self.loop.call_soon_threadsafe(self.clock.clock, t_us)

    def driver_message(self, client: _Client, text: str) -> None:
        """A message from a driver view: hello, pong, button or gaze (malformed: counted, dropped)."""
        try:
            m = decode(text, "gaze")  # the wire's limits (size, nesting, numbers)
            kind = m["type"]
            if kind == "hello":
                client.driver = True
                client.pointer = bool(m.get("pointer")) and self.pointer_gaze
                self._update_tokens()
            elif kind == "pong":
                self.clock.pong(_uint(m, "sent_us"), _uint(m, "page_us"))
            elif kind == "button":
                self._publish_input("button", {"schema": BUTTON_SCHEMA, "device_time_us": _uint(m, "device_time_us"),
                                               "input": str(m.get("input", ""))[:64]}, "hmi-button")  # fmt: skip
            elif kind == "gaze":
                if not client.pointer:
                    return
                x, y = float(m["x_px"]), float(m["y_px"])
                if not (math.isfinite(x) and math.isfinite(y)) or not isinstance(m.get("valid"), bool):
                    raise ValueError("x_px, y_px, valid")
                panel = str(m["panel"])
                if panel not in self.panel_names:
                    raise ValueError(f"panel {panel!r}")
                self._publish_input("gaze", {"schema": GAZE_SCHEMA, "device_time_us": _uint(m, "device_time_us"), "panel": panel,
                                             "x_px": round(x, 2), "y_px": round(y, 2), "valid": m["valid"], "pointer": True}, "pointer")  # fmt: skip
            else:
                raise ValueError(f"type {kind!r}")
        except (BadMessage, ValueError, KeyError, TypeError) as exc:
            self.stats.bad_input += 1
            self.stats.last_error = f"driver input: {exc}"

    def _publish_input(self, topic: str, msg: dict[str, Any], source: str) -> None:
        off = self.clock.offset_us()
        if off is None or self.bus is None:
            self.stats.input_waiting_for_clock += 1
            return
        seq = self.seqs.get(source, 0)
        self.seqs[source] = seq + 1
        page = self.clock.page_offset_us()
        if source not in self.offsets_sent or abs(self.offsets_sent[source] - off) > 2000:
            self.offsets_sent[source] = off
            self.bus.publish_offset(
                source, {"schema": OFFSET_SCHEMA, "source": source, "offset_us": off, "rtt_us": page[1] if page else None}
            )
        self.bus.publish_input(topic, {**msg, "seq": seq, "source": source, "clock_offset_us": off})
        if topic == "button":
            self.stats.buttons_published += 1
        else:
            self.stats.gaze_published += 1

    def _update_tokens(self) -> None:
        if self.bus is None:
            return
        self.bus.set_bridge("hmi-button", any(c.driver for c in self.clients))
        self.bus.set_bridge("pointer", any(c.pointer for c in self.clients))

    def status(self) -> dict[str, Any]:
        s = self.stats
        return {
            "schema": STATUS_SCHEMA,
            "mode": "live",
            "session": self.session,
            "cosim_online": any(on for k, on in s.presence.items() if k.startswith("service/")),
            # the co-simulation service knows (the bridge is its peer, not necessarily ours)
            "bridge_online": self.latest_bridge_online,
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
            "driver_clock_offset_us": self.clock.offset_us(),
        }

    def _presence(self, name: str, online: bool) -> None:
        self.stats.presence[name] = online
        text = json.dumps(self.status())
        for c in self.clients:
            c.offer(text)


def _uint(m: dict[str, Any], k: str) -> int:
    v = m[k]
    if isinstance(v, bool) or not isinstance(v, int | float) or not math.isfinite(v) or v < 0:
        raise ValueError(f"{k} must be a non-negative number")
    return round(v)


def error_page(title: str, message: str) -> str:
    return f"""<!doctype html>
<html lang="en"><head><meta charset="utf-8"><title>coop-sim HMI: {html.escape(title)}</title>
<link rel="stylesheet" href="/static/style.css"></head>
<body class="error-page"><main id="error"><h1>{html.escape(title)}</h1><p id="error-message">{html.escape(message)}</p>
<p>Start the HMI on a batch (it lists the runs), e.g. <code>coop-sim hmi --replay results/run</code>, or on one run, <code>coop-sim hmi --replay DIR</code>,
or live with <code>coop-sim hmi</code> beside <code>coop-sim serve</code> (<code>make demo</code>).</p></main></body></html>
"""


def picker_page(out: Path, runs: list[dict[str, Any]]) -> str:
    """The run picker of a batch: every run, a link to replay each finished one."""
    rows = []
    for r in runs:
        peak = r["peak_decel_mps2"]
        peak_text = f"{peak:.2f}" if isinstance(peak, float) and peak == peak else "-"
        label = html.escape(r["run"])
        link = f'<a href="/?run={html.escape(r["run"])}">{label}</a>' if r["replayable"] else label
        note = "" if r["replayable"] else html.escape(str(r["error"] or "not finished"))
        rows.append(f"<tr><td>{link}</td><td>{html.escape(r['status'])}</td><td>{peak_text}</td><td>{note}</td></tr>")
    return f"""<!doctype html>
<html lang="en"><head><meta charset="utf-8"><title>coop-sim HMI: runs of {html.escape(str(out))}</title>
<link rel="stylesheet" href="/static/style.css"></head>
<body class="error-page"><main id="picker"><h1>Replay a run of {html.escape(str(out))}</h1>
<p>{len(runs)} runs. Pick one; the page replays it on a timeline (its address, /?run=SCENARIO/MODE/SEED, opens it again).</p>
<table id="runs"><tr><th>run</th><th>status</th><th>peak decel (m/s^2)</th><th></th></tr>{"".join(rows)}</table></main></body></html>
"""


def _missing_assets() -> str | None:
    for path in (WEB_DIR / "index.html", THREE_DIR / "three.module.js"):
        if not path.exists():
            return f"{path} is missing: run `make install` (it installs three.js from the npm registry into services/hmi/node_modules)"
    return None


def _host_name(value: str) -> str:
    """The name of a ``Host`` header or an origin's authority, without the port (``[::1]`` -> ``::1``)."""
    if value.startswith("["):
        return value[1 : value.find("]")] if "]" in value else value
    return value.rsplit(":", 1)[0] if value.count(":") == 1 else value


def guard(allowed_hosts: tuple[str, ...]) -> Any:
    """Middleware: the Host must be one of ``allowed_hosts`` (421), and an Origin, when present,
    must be this service's own page (``http://<host>``, 403)."""
    allowed = frozenset(h.lower() for h in allowed_hosts)

    @web.middleware
    async def check(request: web.Request, handler: Any) -> web.StreamResponse:
        host = request.headers.get("Host", "")
        if _host_name(host.lower()) not in allowed:
            return web.Response(
                status=421, text=f"this HMI answers only for {', '.join(sorted(allowed))} (start it with --allow-host NAME)\n"
            )
        origin = request.headers.get("Origin")
        if origin is not None and origin.lower() != f"http://{host.lower()}":
            return web.Response(status=403, text="cross-origin requests are refused: open the page from this service\n")
        return await handler(request)

    return check


def make_app(
    *,
    replay: Path | None = None,
    session: str = "demo",
    zenoh_port: int = 7447,
    allowed_hosts: tuple[str, ...] | list[str] = (),
    display: Display | None = None,
    pointer_gaze: bool = False,
    zenoh_config: Path | None = None,
) -> web.Application:
    """The web application; live (Zenoh) unless ``replay`` names a run directory. Requests must
    name a loopback host or one of ``allowed_hosts``."""
    app = web.Application(middlewares=[guard((*LOOPBACK_NAMES, *allowed_hosts))], client_max_size=64 * 1024)
    display = display or Display()
    replay_data: dict[str, Any] | None = None
    replay_error: RunDirError | None = None
    batch = replay is not None and (replay / "summary").is_dir()
    batch_cache: dict[str, bytes] = {}
    if batch:
        assert replay is not None
        print(f"coop-sim hmi: a batch of {len(batch_runs(replay))} runs: pick one at /", flush=True)
    elif replay is not None:
        try:
            replay_data = load_replay(replay)
        except RunDirError as exc:
            replay_error = exc
            print(f"coop-sim hmi: error: {exc}", file=sys.stderr, flush=True)
    config = {"mode": "replay" if replay is not None else "live", "session": session, "pointer_gaze": pointer_gaze, "display": display.name}
    replay_body = json.dumps(replay_data).encode() if replay_data is not None else b""

    async def index(request: web.Request) -> web.StreamResponse:
        missing = _missing_assets()
        if missing:
            return web.Response(text=error_page("The HMI page is not installed", missing), content_type="text/html", status=500)
        if batch and "run" not in request.query:
            assert replay is not None
            return web.Response(text=picker_page(replay, batch_runs(replay)), content_type="text/html")
        if replay_error is not None:
            status = 404 if not Path(replay or "").exists() else 422
            return web.Response(text=error_page("This run cannot be replayed", str(replay_error)), content_type="text/html", status=status)
        return web.FileResponse(WEB_DIR / "index.html", headers={"Cache-Control": "no-store"})

    async def driver_page(request: web.Request) -> web.StreamResponse:
        missing = _missing_assets()
        if missing:
            return web.Response(text=error_page("The HMI page is not installed", missing), content_type="text/html", status=500)
        return web.FileResponse(WEB_DIR / "driver.html", headers={"Cache-Control": "no-store"})

    async def api_display(request: web.Request) -> web.Response:
        return web.json_response(display.to_json())

    async def style_sheet(request: web.Request) -> web.StreamResponse:
        return web.FileResponse(WEB_DIR / "style.css")

    async def api_config(request: web.Request) -> web.Response:
        return web.json_response(config)

    async def api_replay(request: web.Request) -> web.Response:
        if batch:
            assert replay is not None
            run = request.query.get("run", "")
            if run not in batch_cache:
                try:
                    batch_cache.clear()  # one run at a time in memory
                    batch_cache[run] = json.dumps(load_batch_run(replay, run)).encode()
                except RunDirError as exc:
                    return web.json_response({"error": str(exc)}, status=404)
            return web.Response(body=batch_cache[run], content_type="application/json")
        if replay_error is not None:
            return web.json_response({"error": str(replay_error)}, status=404)
        if replay_data is None:
            return web.json_response({"error": "live mode: no replay (start with --replay RUN_DIR)"}, status=404)
        return web.Response(body=replay_body, content_type="application/json")

    async def api_status(request: web.Request) -> web.Response:
        hub: Hub | None = app.get("hub")
        if hub is None:
            return web.json_response({"schema": STATUS_SCHEMA, "mode": "replay", "error": str(replay_error) if replay_error else None})
        return web.json_response(hub.status())

    async def ws_handler(request: web.Request) -> web.StreamResponse:
        hub: Hub | None = app.get("hub")
        if hub is None:
            return web.json_response({"error": "replay mode: no live stream"}, status=404)
        driver = request.path == "/ws/driver"
        ws = web.WebSocketResponse(heartbeat=10.0, max_msg_size=WS_MAX_FRAME, timeout=1.0)
        await ws.prepare(request)
        client = _Client(ws)
        hub.clients.add(client)
        app["bus"].set_viewing(True)
        client.offer(json.dumps(hub.status()))
        if hub.latest_scene is not None:
            client.offer_scene(hub.latest_scene)
        pump = asyncio.create_task(client.pump())
        pinger = asyncio.create_task(_ping(client)) if driver else None  # the driver view's clock
        try:
            async for msg in ws:
                if msg.type == WSMsgType.TEXT and driver:  # a driver view: its input
                    hub.driver_message(client, msg.data)
                    continue
                if msg.type in (WSMsgType.TEXT, WSMsgType.BINARY):  # the GUI sends nothing: anything ends the stream
                    await ws.close(code=1003, message=b"the HMI stream is one way")
                elif msg.type == WSMsgType.ERROR:  # a protocol error, a frame too large
                    await ws.close(code=1002 if not isinstance(ws.exception(), ValueError) else 1009)
                break
        finally:
            hub.clients.discard(client)
            hub._update_tokens()
            app["bus"].set_viewing(bool(hub.clients))
            pump.cancel()
            if pinger is not None:
                pinger.cancel()
            if not ws.closed:
                await ws.close()
        return ws

    async def _ping(client: _Client) -> None:
        """Clock exchanges with a driver view: five at once, then one a second."""
        n = 0
        while not client.ws.closed:
            if client.driver:
                client.offer(json.dumps({"schema": "coop.ping/1", "sent_us": DriverClock.now_us()}))
                n += 1
            await asyncio.sleep(0.1 if n < 5 else 1.0)

    async def start_bus(app: web.Application) -> None:
        from coop_sim.transport.zenoh_bus import HmiBus

        hub = Hub(asyncio.get_running_loop(), session)
        hub.pointer_gaze = pointer_gaze
        hub.panel_names = {p.name for p in display.panels}
        app["hub"] = hub
        app["bus"] = HmiBus(session, zenoh_port, hub.on_scene, hub.on_feedback, hub.on_presence, zenoh_config)
        app["bus"].enable_input(hub.on_clock)
        hub.bus = app["bus"]

    async def stop_bus(app: web.Application) -> None:
        for c in list(app["hub"].clients):
            await c.ws.close()
        app["bus"].close()

    app.router.add_get("/", index)
    app.router.add_get("/driver", driver_page)
    app.router.add_get("/api/display", api_display)
    app.router.add_get("/api/config", api_config)
    app.router.add_get("/api/replay", api_replay)
    app.router.add_get("/api/status", api_status)
    app.router.add_get("/ws", ws_handler)
    app.router.add_get("/ws/driver", ws_handler)
    # only the page's own files: its modules, its style sheet and three.js (not package.json,
    # node_modules or the lint config beside them)
    app.router.add_static("/static/js/", WEB_DIR / "js", show_index=False, follow_symlinks=False)
    app.router.add_get("/static/style.css", style_sheet)
    if THREE_DIR.exists():
        app.router.add_static("/vendor/three/", THREE_DIR, show_index=False, follow_symlinks=False)  # three.js's own build
    if replay is None:
        app.on_startup.append(start_bus)
        app.on_shutdown.append(stop_bus)
    return app


def run(
    *,
    host: str,
    port: int,
    replay: Path | None,
    session: str,
    zenoh_port: int,
    allowed_hosts: list[str] | None = None,
    display: Display | None = None,
    pointer_gaze: bool = False,
    zenoh_config: Path | None = None,
) -> int:
    extra = [*(allowed_hosts or []), *([host] if host not in ("0.0.0.0", "::") else [])]
    app = make_app(
        replay=replay, session=session, zenoh_port=zenoh_port, allowed_hosts=extra, display=display, pointer_gaze=pointer_gaze,
        zenoh_config=zenoh_config,
    )  # fmt: skip
    what = f"replay of {replay}" if replay is not None else f"live, Zenoh session {session!r} via tls/127.0.0.1:{zenoh_port}"

    def started(_: str) -> None:  # called by aiohttp once the port is bound
        print(f"HMI: http://{host}:{port}/ ({what}); Ctrl-C stops", flush=True)
        if replay is None:
            panels = ", ".join(f"http://{host}:{port}/driver?panel={i}" for i in range(len((display or Display()).panels)))
            print(f"driver view: http://{host}:{port}/driver (one window per panel: {panels})", flush=True)

    web.run_app(app, host=host, port=port, print=started, handle_signals=True, shutdown_timeout=2.0)
    return 0
