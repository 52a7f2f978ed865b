"""The HMI web service (``coop-sim hmi``): serves the driver HMI page (``services/hmi/``) and feeds it.

Live (``coop-sim hmi --port P``): a Zenoh peer (``services/hmi.json5``) subscribed to the session's
``scene`` and ``feedback`` topics and to who is online (liveliness); every browser gets them over a
WebSocket (``/ws``). Scenes are latest-wins per browser (a slow page skips stale scenes, never lags
behind); feedback and presence messages are all delivered. A malformed message is counted
(``/api/status``) and dropped.

Replay (``coop-sim hmi --replay RUN_DIR --port P``): the run's Parquet files become the same scene
messages (:mod:`coop_sim.hmi.replay`), served once at ``/api/replay``; the page plays them on a
timeline. A directory that is not a finished run gets an error page that says why.

It binds to loopback unless told otherwise (``--host``). Every request's ``Host`` must name this
service (loopback names by default, more with ``--allow-host``: a DNS-rebinding page gets 421), and
a request that carries an ``Origin`` (a browser's WebSocket, a cross-site fetch) must come from the
page itself, else 403. The WebSocket takes frames of at most 4 KiB from the page (which sends
nothing), and closes on a protocol error, a message from the page or a frame too large. Only this
module imports aiohttp.
"""

from __future__ import annotations

import asyncio
import html
import json
import sys
import time
from collections import deque
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from aiohttp import WSMsgType, web

from coop_sim.contracts.errors import RunDirError
from coop_sim.contracts.wire import HMI_STATUS_SCHEMA as STATUS_SCHEMA
from coop_sim.hmi.replay import batch_runs, load_batch_run, load_replay
from coop_sim.hmi.scene import validate_feedback, validate_scene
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


class _Client:
    """One browser: the latest scene (latest wins) and a queue of everything else."""

    def __init__(self, ws: web.WebSocketResponse) -> None:
        self.ws = ws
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
        }

    def _presence(self, name: str, online: bool) -> None:
        self.stats.presence[name] = online
        text = json.dumps(self.status())
        for c in self.clients:
            c.offer(text)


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
    *, replay: Path | None = None, session: str = "demo", zenoh_port: int = 7447, allowed_hosts: tuple[str, ...] | list[str] = ()
) -> web.Application:
    """The web application; live (Zenoh) unless ``replay`` names a run directory. Requests must
    name a loopback host or one of ``allowed_hosts``."""
    app = web.Application(middlewares=[guard((*LOOPBACK_NAMES, *allowed_hosts))], client_max_size=64 * 1024)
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
    config = {"mode": "replay" if replay is not None else "live", "session": session}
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
        ws = web.WebSocketResponse(heartbeat=10.0, max_msg_size=WS_MAX_FRAME, timeout=1.0)
        await ws.prepare(request)
        client = _Client(ws)
        hub.clients.add(client)
        app["bus"].set_viewing(True)
        client.offer(json.dumps(hub.status()))
        if hub.latest_scene is not None:
            client.offer_scene(hub.latest_scene)
        pump = asyncio.create_task(client.pump())
        try:
            async for msg in ws:  # the page sends nothing: anything but a close ends the stream
                if msg.type in (WSMsgType.TEXT, WSMsgType.BINARY):
                    await ws.close(code=1003, message=b"the HMI stream is one way")
                elif msg.type == WSMsgType.ERROR:  # a protocol error, a frame too large
                    await ws.close(code=1002 if not isinstance(ws.exception(), ValueError) else 1009)
                break
        finally:
            hub.clients.discard(client)
            app["bus"].set_viewing(bool(hub.clients))
            pump.cancel()
            if not ws.closed:
                await ws.close()
        return ws

    async def start_bus(app: web.Application) -> None:
        from coop_sim.transport.zenoh_bus import HmiBus

        hub = Hub(asyncio.get_running_loop(), session)
        app["hub"] = hub
        app["bus"] = HmiBus(session, zenoh_port, hub.on_scene, hub.on_feedback, hub.on_presence)

    async def stop_bus(app: web.Application) -> None:
        for c in list(app["hub"].clients):
            await c.ws.close()
        app["bus"].close()

    app.router.add_get("/", index)
    app.router.add_get("/api/config", api_config)
    app.router.add_get("/api/replay", api_replay)
    app.router.add_get("/api/status", api_status)
    app.router.add_get("/ws", ws_handler)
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


def run(*, host: str, port: int, replay: Path | None, session: str, zenoh_port: int, allowed_hosts: list[str] | None = None) -> int:
    extra = [*(allowed_hosts or []), *([host] if host not in ("0.0.0.0", "::") else [])]
    app = make_app(replay=replay, session=session, zenoh_port=zenoh_port, allowed_hosts=extra)
    what = f"replay of {replay}" if replay is not None else f"live, Zenoh session {session!r} via tcp/127.0.0.1:{zenoh_port}"

    def started(_: str) -> None:  # called by aiohttp once the port is bound
        print(f"HMI: http://{host}:{port}/ ({what}); Ctrl-C stops", flush=True)

    web.run_app(app, host=host, port=port, print=started, handle_signals=True, shutdown_timeout=2.0)
    return 0
