"""The HMI web service (``coop-sim hmi``): the HTTP guard, the pages and their files, the WebSockets.

Live (``coop-sim hmi --port P``): a Zenoh peer (``services/hmi.json5``) subscribed to the session's
``scene`` and ``feedback`` topics and to who is online; the hub (:mod:`coop_sim.hmi.hub`) fans them
out to every browser over a WebSocket (``/ws``). The driver view (``/driver``, ``?panel=N`` for one
panel per window) renders the world from the eye point through the display set-up served at
``/api/display`` (``--display``); its WebSocket (``/ws/driver``) carries the same stream down and
the driver's presses and pointer gaze up, which the driver-input bridge
(:mod:`coop_sim.hmi.driver_input`) publishes on Zenoh.

Replay (``coop-sim hmi --replay RUN_DIR --port P``): the run's Parquet files become the same scene
messages (:mod:`coop_sim.hmi.replay`), served once at ``/api/replay``; the page plays them on a
timeline. A batch's output gets a run picker; a directory that is not a finished run gets an error
page that says why (:mod:`coop_sim.hmi.pages`).

It binds to loopback unless told otherwise (``--host``). Every request's ``Host`` must name this
service (loopback names by default, more with ``--allow-host``: a DNS-rebinding page gets 421), and
a request that carries an ``Origin`` (a browser's WebSocket, a cross-site fetch) must come from the
page itself, else 403. Live, both WebSockets need this process's secret (:mod:`coop_sim.hmi.access`:
the token of the printed addresses, kept by the page as a cookie), else 403, counted as
``sockets_refused``. It serves only the page's own files. The GUI's WebSocket takes frames of at
most 4 KiB from the page (which sends nothing) and closes on a protocol error, a message from the
page or a frame too large; the driver view's takes its input messages (bad ones counted and
dropped) and closes on a protocol error, a binary frame or a frame too large. Only this module
imports aiohttp. Replay, ``/driver`` (``?run=`` as at ``/``) is the run from the driver's seat,
and :func:`replay_in_thread` serves a replay from a thread (``coop-sim capture``).
"""

from __future__ import annotations

import asyncio
import json
import sys
import threading
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from aiohttp import WSMsgType, web

from coop_sim.contracts.errors import RunDirError
from coop_sim.contracts.wire import HMI_STATUS_SCHEMA as STATUS_SCHEMA
from coop_sim.hmi.access import TOKEN_QUERY, PageSecret, cookie_name
from coop_sim.hmi.driver_input import DriverInput, DriverView
from coop_sim.hmi.hub import HmiStats, Hub
from coop_sim.hmi.pages import THREE_DIR, WEB_DIR, error_page, missing_assets, picker_page
from coop_sim.hmi.replay import batch_runs, load_batch_run, load_replay
from coop_sim.human.display import Display

#: Host names the service answers to unless more are allowed (``--allow-host``).
LOOPBACK_NAMES = ("127.0.0.1", "localhost", "::1")
#: Largest frame a page may send (the GUI sends none; a driver view's input messages are small).
WS_MAX_FRAME = 4096


# ------------------------------------------------------------------ the guard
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


# ------------------------------------------------------------------ pages and files
def page_file(name: str) -> web.StreamResponse:
    """One of the page's HTML files, or the error page that says how to install it."""
    missing = missing_assets()
    if missing:
        return web.Response(text=error_page("The HMI page is not installed", missing), content_type="text/html", status=500)
    return web.FileResponse(WEB_DIR / name, headers={"Cache-Control": "no-store"})


def add_files(app: web.Application, display: Display) -> None:
    """The display set-up and the page's static files: only the page's own files (its modules, its
    style sheet and three.js; not package.json, node_modules or the lint config beside them)."""

    async def api_display(request: web.Request) -> web.Response:
        return web.json_response(display.to_json())

    async def style_sheet(request: web.Request) -> web.StreamResponse:
        return web.FileResponse(WEB_DIR / "style.css")

    app.router.add_get("/api/display", api_display)
    app.router.add_static("/static/js/", WEB_DIR / "js", show_index=False, follow_symlinks=False)
    app.router.add_get("/static/style.css", style_sheet)
    if THREE_DIR.exists():
        app.router.add_static("/vendor/three/", THREE_DIR, show_index=False, follow_symlinks=False)  # three.js's own build


# ------------------------------------------------------------------ replay
class Replay:
    """What ``--replay DIR`` serves: a batch's runs (picked at ``/``, one in memory at a time), one
    run's scenes, or why the directory cannot be replayed."""

    def __init__(self, path: Path) -> None:
        self.path = path
        self.batch = (path / "summary").is_dir()
        self.error: RunDirError | None = None
        self.body = b""
        self._cache: dict[str, bytes] = {}
        if self.batch:
            print(f"coop-sim hmi: a batch of {len(batch_runs(path))} runs: pick one at /", flush=True)
            return
        try:
            self.body = json.dumps(load_replay(path)).encode()
        except RunDirError as exc:
            self.error = exc
            print(f"coop-sim hmi: error: {exc}", file=sys.stderr, flush=True)

    def add_routes(self, app: web.Application, config: dict[str, Any]) -> None:
        async def driver_page(request: web.Request) -> web.StreamResponse:
            return page_file("driver.html")

        async def api_config(request: web.Request) -> web.Response:
            return web.json_response(config)

        app.router.add_get("/", self.index)
        app.router.add_get("/driver", driver_page)
        app.router.add_get("/api/config", api_config)
        app.router.add_get("/api/replay", self.scenes)
        app.router.add_get("/api/status", self.status)
        app.router.add_get("/ws", self.no_stream)
        app.router.add_get("/ws/driver", self.no_stream)

    async def index(self, request: web.Request) -> web.StreamResponse:
        if missing_assets() is None:  # (else the page's own error page says how to install it)
            if self.batch and "run" not in request.query:
                return web.Response(text=picker_page(self.path, batch_runs(self.path)), content_type="text/html")
            if self.error is not None:
                status = 404 if not self.path.exists() else 422
                text = error_page("This run cannot be replayed", str(self.error))
                return web.Response(text=text, content_type="text/html", status=status)
        return page_file("index.html")

    async def scenes(self, request: web.Request) -> web.Response:
        if self.batch:
            run = request.query.get("run", "")
            if run not in self._cache:
                try:
                    self._cache.clear()  # one run at a time in memory
                    self._cache[run] = json.dumps(load_batch_run(self.path, run)).encode()
                except RunDirError as exc:
                    return web.json_response({"error": str(exc)}, status=404)
            return web.Response(body=self._cache[run], content_type="application/json")
        if self.error is not None:
            return web.json_response({"error": str(self.error)}, status=404)
        return web.Response(body=self.body, content_type="application/json")

    async def status(self, request: web.Request) -> web.Response:
        return web.json_response({"schema": STATUS_SCHEMA, "mode": "replay", "error": str(self.error) if self.error else None})

    async def no_stream(self, request: web.Request) -> web.Response:
        return web.json_response({"error": "replay mode: no live stream"}, status=404)


# ------------------------------------------------------------------ live
@dataclass(frozen=True, slots=True, kw_only=True)
class LiveOptions:
    session: str
    zenoh_port: int
    zenoh_config: Path | None
    display: Display
    pointer_gaze: bool
    secret: PageSecret


def admitted(request: web.Request, secret: PageSecret) -> bool:
    """Whether the request carries the page's secret: its cookie, or ``?token=``."""
    return secret.admits(request.cookies.get(cookie_name(request.url.port))) or secret.admits(request.query.get(TOKEN_QUERY))


def live_page(request: web.Request, name: str, secret: PageSecret) -> web.StreamResponse:
    """A page of the live HMI. Opened with the token: the cookie, and on to the address without it."""
    given = request.query.get(TOKEN_QUERY)
    if given is None:
        return page_file(name)
    if not secret.admits(given):
        text = error_page(
            "This address's token is not this HMI's",
            "Open the address coop-sim hmi printed when it started (a new one at every start).",
            hint="",
        )
        return web.Response(text=text, content_type="text/html", status=403)
    response = web.Response(status=303, headers={"Location": str(request.rel_url.without_query_params(TOKEN_QUERY))})
    response.set_cookie(cookie_name(request.url.port), secret.token, httponly=True, samesite="Strict", path="/")
    return response


class Live:
    """Live: the Zenoh peer, the hub and the driver-input bridge (opened on the running event loop,
    at the application's start-up), and the pages' WebSockets."""

    def __init__(self, options: LiveOptions, loop: asyncio.AbstractEventLoop) -> None:
        from coop_sim.transport.zenoh_bus import HmiBus

        self.secret = options.secret
        self.stats = HmiStats()
        panels = (p.name for p in options.display.panels)
        self.driver = DriverInput(loop, self.stats, pointer_gaze=options.pointer_gaze, panel_names=panels)
        self.hub = Hub(loop, options.session, self.stats, more_status=self.driver.status)
        hub = self.hub
        self.bus = HmiBus(
            options.session, options.zenoh_port, hub.on_scene, hub.on_feedback, hub.on_presence, options.zenoh_config,
            on_clock=self.driver.on_clock,
        )  # fmt: skip
        self.hub.attach(self.bus)
        self.driver.attach(self.bus)
        self.watch = self.hub.watch_link(self.bus)

    async def close(self) -> None:
        self.watch.stop()
        await self.hub.close_all()
        self.bus.close()

    async def socket(self, request: web.Request, *, driver: bool) -> web.StreamResponse:
        """A page's WebSocket: the hub's stream down; a driver view's input up. Without the page's
        secret: refused (403) and counted."""
        if not admitted(request, self.secret):
            self.stats.sockets_refused += 1
            self.stats.last_error = f"{request.path}: a WebSocket without this HMI's secret was refused"
            return web.Response(status=403, text="this HMI's WebSockets need its secret: open the address coop-sim hmi printed\n")
        ws = web.WebSocketResponse(heartbeat=10.0, max_msg_size=WS_MAX_FRAME, timeout=1.0)
        await ws.prepare(request)
        client = self.hub.join(ws)
        view = self.driver.open(client.offer) if driver else None
        tasks = [asyncio.create_task(client.pump())]
        if view is not None:
            tasks.append(asyncio.create_task(self.driver.keep_pinging(view)))  # the driver view's clock
        try:
            await self._read(ws, view)
        finally:
            if view is not None:
                self.driver.close(view)
            self.hub.leave(client)
            for task in tasks:
                task.cancel()
            if not ws.closed:
                await ws.close()
        return ws

    async def _read(self, ws: web.WebSocketResponse, view: DriverView | None) -> None:
        async for msg in ws:
            if msg.type == WSMsgType.TEXT and view is not None:  # a driver view: its input
                self.driver.message(view, msg.data)
                continue
            if msg.type in (WSMsgType.TEXT, WSMsgType.BINARY):  # the GUI sends nothing: anything ends the stream
                await ws.close(code=1003, message=b"the HMI stream is one way")
            elif msg.type == WSMsgType.ERROR:  # a protocol error, a frame too large
                await ws.close(code=1002 if not isinstance(ws.exception(), ValueError) else 1009)
            break


LIVE = web.AppKey("live", Live)


def add_live(app: web.Application, options: LiveOptions, config: dict[str, Any]) -> None:
    secret = options.secret

    async def start(app: web.Application) -> None:
        app[LIVE] = Live(options, asyncio.get_running_loop())

    async def stop(app: web.Application) -> None:
        await app[LIVE].close()

    async def index(request: web.Request) -> web.StreamResponse:
        return live_page(request, "index.html", secret)

    async def driver_page(request: web.Request) -> web.StreamResponse:
        return live_page(request, "driver.html", secret)

    async def api_config(request: web.Request) -> web.Response:
        return web.json_response({**config, "authorized": admitted(request, secret)})  # the page says so when not

    async def no_replay(request: web.Request) -> web.Response:
        return web.json_response({"error": "live mode: no replay (start with --replay RUN_DIR)"}, status=404)

    async def status(request: web.Request) -> web.Response:
        return web.json_response(request.app[LIVE].hub.status())

    async def gui_socket(request: web.Request) -> web.StreamResponse:
        return await request.app[LIVE].socket(request, driver=False)

    async def driver_socket(request: web.Request) -> web.StreamResponse:
        return await request.app[LIVE].socket(request, driver=True)

    app.router.add_get("/", index)
    app.router.add_get("/driver", driver_page)
    app.router.add_get("/api/config", api_config)
    app.router.add_get("/api/replay", no_replay)
    app.router.add_get("/api/status", status)
    app.router.add_get("/ws", gui_socket)
    app.router.add_get("/ws/driver", driver_socket)
    app.on_startup.append(start)
    app.on_shutdown.append(stop)


# ------------------------------------------------------------------ the application
def make_app(
    *,
    replay: Path | None = None,
    session: str = "demo",
    zenoh_port: int = 7447,
    allowed_hosts: tuple[str, ...] | list[str] = (),
    display: Display | None = None,
    pointer_gaze: bool = False,
    zenoh_config: Path | None = None,
    secret: PageSecret | None = None,
) -> web.Application:
    """The web application; live (Zenoh) unless ``replay`` names a run directory. Requests must
    name a loopback host or one of ``allowed_hosts``; live, the WebSockets need ``secret`` (None: a
    fresh one, or ``COOP_SIM_HMI_TOKEN``)."""
    app = web.Application(middlewares=[guard((*LOOPBACK_NAMES, *allowed_hosts))], client_max_size=64 * 1024)
    display = display or Display()
    config = {"mode": "replay" if replay is not None else "live", "session": session, "pointer_gaze": pointer_gaze, "display": display.name}
    add_files(app, display)
    if replay is None:
        secret = secret or PageSecret.make()
        options = LiveOptions(
            session=session, zenoh_port=zenoh_port, zenoh_config=zenoh_config, display=display, pointer_gaze=pointer_gaze, secret=secret
        )
        add_live(app, options, config)
    else:
        Replay(replay).add_routes(app, config)
    return app


@contextmanager
def replay_in_thread(replay: Path, display: Display | None = None) -> Iterator[str]:
    """The replay of ``replay`` served on a free loopback port from a thread of this process (the
    capture command's page); yields its URL and stops it on exit."""
    loop = asyncio.new_event_loop()
    runner = web.AppRunner(make_app(replay=replay, display=display))
    loop.run_until_complete(runner.setup())
    loop.run_until_complete(web.TCPSite(runner, "127.0.0.1", 0).start())  # a free port
    port = runner.addresses[0][1]
    thread = threading.Thread(target=loop.run_forever, name="hmi-replay", daemon=True)
    thread.start()
    try:
        yield f"http://127.0.0.1:{port}/"
    finally:
        asyncio.run_coroutine_threadsafe(runner.cleanup(), loop).result(timeout=10)
        loop.call_soon_threadsafe(loop.stop)
        thread.join(timeout=10)
        loop.close()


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
    secret = PageSecret.make() if replay is None else None
    app = make_app(
        replay=replay, session=session, zenoh_port=zenoh_port, allowed_hosts=extra, display=display, pointer_gaze=pointer_gaze,
        zenoh_config=zenoh_config, secret=secret,
    )  # fmt: skip
    what = f"replay of {replay}" if replay is not None else f"live, Zenoh session {session!r} via tls/127.0.0.1:{zenoh_port}"
    base = f"http://{host}:{port}"

    def started(_: str) -> None:  # called by aiohttp once the port is bound
        if secret is None:
            print(f"HMI: {base}/ ({what}); Ctrl-C stops", flush=True)
            return
        token = secret.query()
        print(f"HMI: {base}/?{token} ({what}); Ctrl-C stops", flush=True)
        panels = ", ".join(f"{base}/driver?panel={i}&{token}" for i in range(len((display or Display()).panels)))
        print(f"driver view: {base}/driver?{token} (one window per panel: {panels})", flush=True)

    web.run_app(app, host=host, port=port, print=started, handle_signals=True, shutdown_timeout=2.0)
    return 0
