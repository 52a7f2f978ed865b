"""The driver HMI: scene messages, the HMI service, and the page in a real headless Chromium.

The page is checked twice: on its state (``window.hmi.state``: what it drew) and on screenshots
(pixels inside the screen box of the vehicle or lamp, from ``window.hmi.project``).
"""

from __future__ import annotations

import io
import json
import re
import urllib.error
import urllib.request
from pathlib import Path

import pytest
from PIL import Image

from coop_sim.apps import headless
from coop_sim.contracts.errors import RunDirError
from coop_sim.contracts.wire import SCENE_SCHEMA
from coop_sim.cosim.runs import run_mode
from coop_sim.hmi.replay import load_replay
from coop_sim.hmi.scene import ScenePublisher, validate_feedback, validate_scene
from coop_sim.results.run_files import write_result
from coop_sim.scenario import loader as scenario
from tests.helpers import HMI_TOKEN, Process, events_of, low_contrast, read, start_hmi, wait_until, with_token

REPO = Path(__file__).resolve().parents[2]
GAZE_S2 = REPO / "gaze" / "s2_sports_car.gaze.jsonl"
VIEWPORT = {"width": 1280, "height": 720}


# ------------------------------------------------------------------ helpers
def is_red(p: tuple[int, ...]) -> bool:
    """Red, lit or in shade (the sports car's own yellow and the grey road are not)."""
    return p[0] > 100 and p[0] > 2.5 * max(p[1], p[2])


def is_amber(p: tuple[int, ...]) -> bool:
    return p[0] > 200 and 110 < p[1] < 200 and p[2] < 70


def share(png: bytes, box: dict, test) -> float:
    """Share of the pixels inside ``box`` (CSS px; the viewport has device scale 1) that pass ``test``."""
    img = Image.open(io.BytesIO(png)).convert("RGB")
    x0, y0 = max(0, int(box["x"])), max(0, int(box["y"]))
    x1, y1 = min(img.width, int(box["x"] + box["width"]) + 1), min(img.height, int(box["y"] + box["height"]) + 1)
    pixels = [img.getpixel((x, y)) for x in range(x0, x1) for y in range(y0, y1)]
    assert pixels, f"empty box {box}"
    return sum(map(test, pixels)) / len(pixels)


@pytest.fixture
def page(browser):
    ctx = browser.new_context(viewport=VIEWPORT, device_scale_factor=1)
    pg = ctx.new_page()
    errors: list[str] = []
    urls: list[str] = []
    pg.on("pageerror", lambda e: errors.append(str(e)))
    pg.on("request", lambda r: urls.append(r.url))
    yield pg
    ctx.close()
    assert not errors, f"errors on the page: {errors}"
    external = [u for u in urls if not u.startswith(("http://127.0.0.1:", "data:"))]
    assert not external, f"the page must need no external host: {external}"


@pytest.fixture(scope="module")
def s2_coop(nominal_runs) -> Path:
    return nominal_runs.get("s2_sports_car", "cooperative")[1]


# ------------------------------------------------------------------ scenes without a browser
def test_replay_scenes_are_valid_and_carry_the_layers(s2_coop) -> None:
    data = load_replay(s2_coop)
    ego = read(s2_coop, "ego")
    assert len(data["frames"]) == len(ego["t_s"])
    for f in data["frames"]:
        assert validate_scene(f) is None
        json.dumps(f, allow_nan=False)  # strict JSON: no NaN or inf reaches the page
    press = data["feedback"][0]
    assert press["reason"] == "selected" and press["selected"] == "sports_car" and press["direction"] == "left"
    after = next(f for f in data["frames"] if f["t_s"] > press["t_s"] + 0.2)
    car = next(v for v in after["vehicles"] if v["id"] == "sports_car")
    assert car["selected"] and car["predicted"] == "left"
    assert after["plan"] is not None and len(after["plan"]["sd_m"]) > 10
    assert {lane["lane"] for lane in after["road"]["lanes"]} == {0, 1, 2}


def test_scene_publisher_rate_and_content() -> None:
    sent: list[bytes] = []
    pub = ScenePublisher(sent.append, lambda: True, period_s=0.2)
    sc = scenario.load("s1_truck_overtake")
    run_mode(sc, "automated", observers=(pub,))
    msgs = [json.loads(m) for m in sent]
    assert abs(len(msgs) - sc.duration_s / 0.2) <= 2
    assert all(validate_scene(m) is None and m["schema"] == SCENE_SCHEMA and m["bridge_online"] is True for m in msgs)
    assert [m["seq"] for m in msgs] == list(range(1, len(msgs) + 1))
    assert any(m["vehicles"] for m in msgs) and all(m["plan"] for m in msgs[1:])


def test_replay_draws_arrows_at_the_runs_own_threshold(tmp_path) -> None:
    run = tmp_path / "s1"
    sc = scenario.load("s1_truck_overtake", overrides=["duration_s=8", "prediction.display_threshold=0.9"])
    write_result(run_mode(sc, "automated"), run)
    frames = load_replay(run)["frames"]
    assert {f["prediction_threshold"] for f in frames} == {0.9}
    shown = [v for f in frames for v in f["vehicles"]]
    assert all((v["predicted"] is not None) == (max(v["p_change_left"], v["p_change_right"]) >= 0.9) for v in shown)
    assert any(0.5 <= max(v["p_change_left"], v["p_change_right"]) < 0.9 for v in shown), "a probability the default would have shown"


def test_bad_run_directories_are_named_with_the_fix(tmp_path, s2_coop) -> None:
    with pytest.raises(RunDirError, match="no such directory"):
        load_replay(tmp_path / "nope")
    run = tmp_path / "run"
    run.mkdir(parents=True)
    (run / "summary.parquet").write_bytes((s2_coop / "summary.parquet").read_bytes())
    with pytest.raises(RunDirError, match=r"ego\.parquet, vehicles\.parquet, events\.parquet missing"):
        load_replay(run)
    (run / "ego.parquet").write_text("not parquet")
    (run / "vehicles.parquet").write_text("not parquet")
    (run / "events.parquet").write_text("not parquet")
    with pytest.raises(RunDirError, match="cannot be read"):
        load_replay(run)


# ------------------------------------------------------------------ the page
def seek(page, t_s: float) -> None:
    page.evaluate("t => window.hmi.seek(t)", t_s)
    page.wait_for_function("t => window.hmi.state.t_s !== null && Math.abs(window.hmi.state.t_s - t) < 0.051", arg=t_s)
    frames = page.evaluate("window.hmi.state.framesRendered")
    page.wait_for_function("n => window.hmi.state.framesRendered >= n + 2", arg=frames)  # that scene on screen


def test_replay_page_shows_the_selection_the_prediction_arrow_and_the_indicator(tmp_path, s2_coop, page) -> None:
    events = events_of(s2_coop)
    press_t = next(e["t_s"] for e in events if e["kind"] == "feedback")
    lc_t = next(e["t_s"] for e in events if e["kind"] == "lane_change_start" and e["vehicle_id"] == "ego")
    ego = read(s2_coop, "ego")
    indicator_t = next(t for t, on in zip(ego["t_s"], ego["indicator_left"], strict=True) if on)
    assert indicator_t < lc_t
    hmi, url = start_hmi("--replay", str(s2_coop), log=tmp_path / "hmi.log")
    with hmi:
        page.goto(url + "?render_scale=1")  # full resolution: pixels that do not depend on the machine's load
        page.wait_for_function("window.hmi && window.hmi.state.ready && window.hmi.state.scenesDrawn > 0")
        assert page.evaluate("hmi.state.mode") == "replay"
        assert page.locator("#timeline").is_visible() and not page.locator("#sound-gate").is_visible()

        # before the press: the sports car is drawn in its own colour, no arrow
        seek(page, press_t - 0.5)
        car = page.evaluate("hmi.state.vehicles.sports_car")
        assert car["selected"] is False and car["predicted"] is None
        before = share(page.screenshot(), page.evaluate("hmi.project('sports_car', 'rear')"), is_red)
        assert before < 0.02
        assert page.evaluate("hmi.project('sports_car', 'arrow')") is None

        # after it: red, with a red arrow on its left, and the confirmation shown
        seek(page, press_t + 1.0)
        car = page.evaluate("hmi.state.vehicles.sports_car")
        assert car["selected"] is True and car["predicted"] == "left"
        png = page.screenshot()
        (tmp_path / "after_press.png").write_bytes(png)
        # the car's rear face (what the camera behind sees of its body) is red now
        after = share(png, page.evaluate("hmi.project('sports_car', 'rear')"), is_red)
        assert after > 0.5, (before, after)
        arrow = page.evaluate("hmi.project('sports_car', 'arrow')")
        assert arrow["x"] + arrow["width"] / 2 < page.evaluate("(b => b.x + b.width / 2)(hmi.project('sports_car'))"), "arrow on the left"
        assert share(png, arrow, is_red) > 0.2
        banner = page.locator("#banner")
        assert banner.is_visible() and "sports car" in banner.inner_text() and "left" in banner.inner_text()

        # before the ego's lane change: its left indicator blinks (a lit phase is looked for)
        t = indicator_t
        while not page.evaluate("hmi.state.indicatorLit.left"):
            assert t < lc_t, "no lit indicator phase before the lane change"
            seek(page, t)
            t += 0.1
        assert page.evaluate("hmi.state.t_s") < lc_t
        assert page.evaluate("hmi.state.ego.indicator_left") is True
        png = page.screenshot()
        assert share(png, page.evaluate("hmi.project('ego', 'indicator_left')"), is_amber) > 0.3
        assert share(png, page.evaluate("hmi.project('ego', 'indicator_right')"), is_amber) < 0.05

        # the timeline plays: time advances on its own and the press's sound is heard on the way
        seek(page, press_t - 0.3)
        page.evaluate("hmi.play()")
        page.wait_for_function(f"hmi.state.t_s > {press_t + 0.2}", timeout=10_000)
        page.evaluate("hmi.pause()")
        assert page.evaluate("hmi.state.soundsPlayed") == 1


def test_a_press_that_selected_nothing_says_so_and_why(tmp_path, page) -> None:
    import dataclasses

    from coop_sim.human.session import read_session
    from coop_sim.human.sources import ReplaySource

    session = read_session(GAZE_S2)
    # the same session, but the driver looks at the sky (top of the centre panel) when pressing; the
    # paper's Eq. (2) would still pick the nearest in angle: the acceptance bound (an option) refuses it
    sky = tuple((t, {**m, "y_px": 5.0} if t == "gaze" else m) for t, m in session.messages)
    run = tmp_path / "sky"
    sc = scenario.load("s2_sports_car", overrides=["selection.accept_deg=3.0"])
    write_result(run_mode(sc, "cooperative", source=ReplaySource(dataclasses.replace(session, messages=sky))), run)
    fb = [e for e in events_of(run) if e["kind"] == "feedback"]
    assert len(fb) == 1 and json.loads(fb[0]["detail"])["selected"] is None
    hmi, url = start_hmi("--replay", str(run), log=tmp_path / "hmi.log")
    with hmi:
        page.goto(url)
        page.wait_for_function("window.hmi && window.hmi.state.ready && window.hmi.state.scenesDrawn > 0")
        seek(page, fb[0]["t_s"] + 0.5)
        banner = page.locator("#banner")
        assert banner.is_visible() and banner.get_attribute("class") == "rejected"
        assert banner.inner_text() == "Press selected nothing: no vehicle near where you looked"
        assert not any(v["selected"] for v in page.evaluate("Object.values(hmi.state.vehicles)"))


def error_page(page, run_dir: Path, log: Path) -> tuple[int, str, str]:
    """(HTTP status, error message on the page, the service's output) of a replay of ``run_dir``."""
    hmi, url = start_hmi("--replay", str(run_dir), log=log)
    with hmi:
        with pytest.raises(urllib.error.HTTPError) as err:
            urllib.request.urlopen(url)
        page.goto(url)
        assert "cannot be replayed" in page.locator("h1").inner_text()
        text = page.locator("#error-message").inner_text()
    return err.value.code, text, hmi.output()


def test_bad_run_directory_gets_an_error_page(tmp_path, page) -> None:
    status, text, output = error_page(page, tmp_path / "missing-run", tmp_path / "hmi.log")
    assert status == 404
    assert "missing-run: no such directory" in text and "pass a run's directory" in text and "batch's output" in text
    assert "no such directory" in output


def test_a_batch_opens_a_run_picker(tmp_path, nominal_runs, page) -> None:
    """``coop-sim hmi --replay OUT`` of a batch: a picker of its runs; a finished one replays, a
    failed one is listed with its error, an unknown one is a clear 404."""
    from coop_sim.results.run_files import BatchLayout, RunKey

    result, _ = nominal_runs.get("s2_sports_car", "cooperative")
    out = tmp_path / "batch"
    layout = BatchLayout(out)
    layout.write(result, RunKey("s2_sports_car", "cooperative", 0))
    layout.write_failed(RunKey("s2_sports_car", "automated", 0), "BackendError: SUMO failed at t = 1.0 s")
    hmi, url = start_hmi("--replay", str(out), log=tmp_path / "hmi.log")
    with hmi:
        page.goto(url)
        rows = page.locator("#runs tr")
        assert rows.count() == 3, "a header and two runs"
        assert "SUMO failed" in rows.nth(1).inner_text() and rows.nth(1).locator("a").count() == 0
        assert low_contrast(page) == [], "the picker's text and links read well on its dark page (WCAG AA)"
        page.locator("a", has_text="s2_sports_car/cooperative/0").click()
        page.wait_for_function("window.hmi && window.hmi.state.ready && window.hmi.state.scenesDrawn > 0")
        assert page.evaluate("hmi.state.mode") == "replay"
        assert page.url.endswith("/?run=s2_sports_car/cooperative/0")
        with pytest.raises(urllib.error.HTTPError) as err:
            urllib.request.urlopen(url + "api/replay?run=s2_sports_car/reactive/7")
        assert err.value.code == 404 and "no run s2_sports_car/reactive/7" in json.loads(err.value.read())["error"]


def test_hmi_service_counts_and_drops_bad_messages(tmp_path) -> None:
    from coop_sim.transport.zenoh_bus import ServiceBus

    zport = headless.free_port()
    bus = ServiceBus("test-hmi-bad", zport)
    try:
        hmi, url = start_hmi("--session", "test-hmi-bad", "--zenoh-port", str(zport), log=tmp_path / "hmi.log")
        with hmi:
            wait_until(lambda: bus.scene_pub.matching_status.matching, 10, "the HMI's subscription to the scenes")
            data = one_scene()
            for payload in (b"{not json", json.dumps({"schema": "coop.scene/0"}).encode(), json.dumps(data).encode()):
                bus.publish_scene(payload)
            bus.feedback_pub.put(b'{"schema": "coop.feedback/1"}')

            def counted() -> dict | None:
                st = json.load(urllib.request.urlopen(url + "api/status"))
                return st if st["scenes"] >= 1 and st["bad_scenes"] >= 2 and st["bad_feedback"] >= 1 else None

            status = wait_until(counted, 10, "the HMI's counts of good and bad messages", poll_s=0.05)
            assert status["scenes"] == 1 and status["bad_scenes"] == 2 and status["bad_feedback"] == 1
            assert status["cosim_online"] is True
            assert hmi.proc.poll() is None
    finally:
        bus.close()


def one_scene() -> dict:
    """A valid scene, the last one a short automated run published."""
    sent: list[bytes] = []
    sc = scenario.load("s1_truck_overtake", overrides=["duration_s=1"])
    run_mode(sc, "automated", observers=(ScenePublisher(sent.append, lambda: None),))
    return json.loads(sent[-1])


def test_live_three_processes_selection_arrives_with_the_sound(tmp_path, page) -> None:
    """The co-simulation service (at half real time), the replay bridge (live) and the HMI as
    separate processes; the page sees the driver's selection of the sports car and plays the sound.
    The live bridge sends each message when the service's clock reaches it: at half real time a
    delivery the load holds up by 0.4 s is 0.2 s late in simulation time, not past the press's moment."""
    session, zport = "test-hmi-live", headless.free_port()
    hmi, url = start_hmi("--session", session, "--zenoh-port", str(zport), log=tmp_path / "hmi.log")
    with hmi:
        page.goto(with_token(url))
        page.wait_for_function("window.hmi && window.hmi.state.ready && window.hmi.state.wsConnected")
        with (
            Process("coop-sim", "bridge", "replay", str(GAZE_S2), "--session", session, "--port", str(zport), "--live", log=tmp_path / "bridge.log") as bridge,
            Process("coop-sim", "serve", "s2_sports_car", "--session", session, "--zenoh-port", str(zport), "--speed", "0.5", "--set", "duration_s=12", log=tmp_path / "cosim.log") as cosim,
        ):  # fmt: skip
            try:
                page.wait_for_function("hmi.state.lastFeedback !== null", timeout=30_000)
            except Exception:
                raise AssertionError(
                    f"no feedback on the page\ncosim:\n{cosim.output()}\nbridge:\n{bridge.output()}\nhmi:\n{hmi.output()}"
                ) from None
            fb = page.evaluate("hmi.state.lastFeedback")
            assert fb["kind"] == "accepted" and fb["selected"] == "sports_car", fb
            assert page.evaluate("hmi.state.soundsPlayed") == 1 and page.evaluate("hmi.state.audioState") == "running"
            page.wait_for_function("hmi.state.vehicles.sports_car && hmi.state.vehicles.sports_car.selected", timeout=5_000)
            state = page.evaluate("({bridge: hmi.state.bridgeOnline, mode: hmi.state.drivingMode, drawn: hmi.state.scenesDrawn})")
            assert state["bridge"] is True and state["mode"] == "cooperative" and state["drawn"] > 5
            assert "sports car" in page.locator("#banner").inner_text()
            assert page.locator("#bridge").inner_text() == "eye tracker: online"
            assert not page.locator("#timeline").is_visible(), "no replay timeline in live mode"
            bridge.stop()  # the eye tracker goes away: the page says so, the simulation goes on
            page.wait_for_function("hmi.state.bridgeOnline === false", timeout=10_000)
            assert page.locator("#bridge").inner_text() == "eye tracker: offline"
            assert cosim.proc.wait(timeout=12 / 0.5 + 30) == 0, cosim.output()
        assert "run 0: 12.0 s" in cosim.output() and "interventions 1" in cosim.output()


def test_make_demo_starts_when_the_page_opens_and_ctrl_c_stops_all(tmp_path, page) -> None:
    import signal
    import subprocess
    import uuid

    http, zport = headless.free_port(), headless.free_port()
    session = f"test-demo-{uuid.uuid4().hex[:12]}"  # its processes are found by it: another suite's demo has another
    demo = Process(
        str(REPO / "services" / "demo.py"),
        "--http-port",
        str(http),
        "--zenoh-port",
        str(zport),
        "--session",
        session,
        log=tmp_path / "demo.log",
    )
    try:
        headless.wait_http(f"http://127.0.0.1:{http}/api/status")
        demo.wait_for_output("waiting up to", 60)  # the service waits for a page (and the bridge)
        status = json.load(urllib.request.urlopen(f"http://127.0.0.1:{http}/api/status"))
        assert status["scenes"] == 0, "the scenario waits for a page"
        printed = re.search(rf"open (http://127\.0\.0\.1:{http}/\?token=[\w-]+) ", demo.output())
        assert printed, demo.output()
        page.goto(printed[1])  # the address with the HMI's secret, as the demo prints it
        try:  # the driver's press on the sports car, about 1.2 s into the scenario, is seen
            page.wait_for_function("hmi.state.lastFeedback && hmi.state.lastFeedback.selected === 'sports_car'", timeout=30_000)
        except Exception:
            raise AssertionError(demo.output()) from None
        demo.proc.send_signal(signal.SIGINT)
        assert demo.proc.wait(timeout=20) == 0, demo.output()
    finally:
        demo.stop()
    out = demo.output()
    assert "co-simulation service: stopped" in out and "demo: stopped" in out and "killed" not in out
    left = subprocess.run(["pgrep", "-f", session], capture_output=True, text=True)
    assert left.stdout.strip() == "", f"processes left: {left.stdout}"


# ------------------------------------------------------------------ a hostile web and a hostile peer
def http_status(url: str, headers: dict[str, str]) -> int:
    try:
        return urllib.request.urlopen(urllib.request.Request(url, headers=headers), timeout=10).status
    except urllib.error.HTTPError as exc:
        return exc.code


def ws_exchange(port: int, frame: bytes, origin: str | None = None, path: str = f"/ws?token={HMI_TOKEN}") -> tuple[bytes, bytes]:
    """Open ``path`` (/ws with the page's secret) by hand (a raw socket), send ``frame``; (the
    response line, everything until the server closes the connection)."""
    import base64
    import os
    import socket

    with socket.create_connection(("127.0.0.1", port), timeout=10) as s:
        head = (f"GET {path} HTTP/1.1\r\nHost: 127.0.0.1:{port}\r\nUpgrade: websocket\r\nConnection: Upgrade\r\n"
                f"Sec-WebSocket-Key: {base64.b64encode(os.urandom(16)).decode()}\r\nSec-WebSocket-Version: 13\r\n")  # fmt: skip
        if origin:
            head += f"Origin: {origin}\r\n"
        s.sendall((head + "\r\n").encode())
        first = s.recv(65536)
        line = first.split(b"\r\n")[0]
        if b" 101 " not in line:
            return line, b""
        s.sendall(frame)
        data = b""
        while chunk := s.recv(65536):  # until the server closes (the socket's 10 s timeout fails the test)
            data += chunk
        return line, data


def masked_text(payload: bytes) -> bytes:
    import struct

    mask = b"\x01\x02\x03\x04"
    body = bytes(b ^ mask[i % 4] for i, b in enumerate(payload))
    size = bytes([0x80 | len(payload)]) if len(payload) < 126 else b"\xfe" + struct.pack(">H", len(payload))
    return b"\x81" + size + mask + body


def test_the_hmi_checks_host_and_origin_and_closes_bad_websockets(tmp_path) -> None:
    from coop_sim.transport.zenoh_bus import ServiceBus

    zport = headless.free_port()
    bus = ServiceBus("test-hmi-guard", zport)
    try:
        hmi, url = start_hmi("--session", "test-hmi-guard", "--zenoh-port", str(zport), log=tmp_path / "hmi.log")
        port = int(url.rsplit(":", 1)[1].strip("/"))
        with hmi:
            assert http_status(url + "api/status", {}) == 200
            assert http_status(url + "api/status", {"Host": "evil.example"}) == 421, "DNS rebinding: a foreign Host"
            assert http_status(url + "api/status", {"Host": f"localhost:{port}"}) == 200
            assert http_status(url + "api/status", {"Origin": "http://evil.example"}) == 403
            assert http_status(url + "api/status", {"Origin": f"http://127.0.0.1:{port}"}) == 200
            for path in ("static/package.json", "static/node_modules/three/package.json", "static/js/../package.json",
                         "vendor/three/../../package.json", "static/eslint.config.js"):  # fmt: skip
                assert http_status(url + path, {}) == 404, path
            line, _ = ws_exchange(port, b"", origin="http://evil.example")
            assert b" 403 " in line, "a WebSocket from another origin is refused"
            for path in ("/ws", "/ws/driver", "/ws?token=not-the-secret", f"/ws/driver?token={HMI_TOKEN[:-1]}"):
                line, _ = ws_exchange(port, b"", origin=f"http://127.0.0.1:{port}", path=path)
                assert b" 403 " in line, f"{path}: a WebSocket without the page's secret is refused"
            assert json.load(urllib.request.urlopen(url + "api/status"))["sockets_refused"] == 4
            # a message from the page (it sends none), unmasked or masked, and a frame too large: closed
            for frame, code in ((b"\x81\x05hello", 1003), (masked_text(b"hello"), 1003), (masked_text(b"x" * 10_000), 1009)):
                line, data = ws_exchange(port, frame, origin=f"http://127.0.0.1:{port}")
                assert b" 101 " in line
                close = data.rfind(b"\x88")
                assert close >= 0 and int.from_bytes(data[close + 2 : close + 4], "big") == code, (frame[:8], data[-40:])
            assert hmi.proc.poll() is None
    finally:
        bus.close()


def test_the_hmi_survives_a_flood_of_bad_scenes_and_feedback(tmp_path) -> None:
    """The HMI's two receivers under thousands of adversarial payloads: counted by reason, dropped;
    the next good scene is served as before."""
    import random

    from coop_sim.transport.zenoh_bus import ServiceBus

    zport = headless.free_port()
    bus = ServiceBus("test-hmi-fuzz", zport)
    good = one_scene()
    rng = random.Random(6)
    junk_values = [None, True, -1, 1e308, "x" * 100, [], {}, [[[]]], "<img src=x onerror=alert(1)>", 2**60]
    try:
        hmi, url = start_hmi("--session", "test-hmi-fuzz", "--zenoh-port", str(zport), log=tmp_path / "hmi.log")
        with hmi:
            wait_until(
                lambda: bus.scene_pub.matching_status.matching and bus.feedback_pub.matching_status.matching, 10, "the HMI's subscriptions"
            )
            fixed = [b"[" * 100_000, b"{" * 50, b'{"schema": "coop.scene/1", "t_s": 1' + b"0" * 400 + b"}", b"\xff" * 64, b"[]", b"null",
                     json.dumps({**good, "t_s": "1"}).encode(), json.dumps({**good, "vehicles": [{}] * 600}).encode()]  # fmt: skip
            sent = 0
            for i in range(2000):
                m = json.loads(json.dumps(good))
                target = m["ego"] if i % 3 == 0 else (m["vehicles"][0] if m["vehicles"] and i % 3 == 1 else m)
                target[rng.choice(list(target))] = rng.choice(junk_values)
                if validate_scene(m) is None:
                    continue
                bus.publish_scene(json.dumps(m).encode())
                sent += 1
                fb = {"schema": "coop.feedback/1", "t_s": rng.choice(junk_values), "reason": rng.choice(junk_values)}
                if validate_feedback(fb) is not None:
                    bus.feedback_pub.put(json.dumps(fb))
                    sent += 1
            for payload in fixed:
                bus.publish_scene(payload)
                bus.feedback_pub.put(payload)
                sent += 2

            # a good scene and a good feedback after the junk, on the same keys: Zenoh keeps their order,
            # so once both are in, everything before them that was delivered has been judged
            def settled() -> dict | None:  # (published again while they have not arrived: a put may be dropped)
                st = json.load(urllib.request.urlopen(url + "api/status"))
                if st["scenes"] >= 1 and st["feedback"] >= 1:
                    return st
                bus.publish_scene(json.dumps({**good, "seq": 999_999}).encode())
                bus.publish_feedback({"t_s": 1.0, "selected": None, "reason": "no valid gaze"})
                return None

            try:
                status = wait_until(settled, 30, "the HMI's counts", poll_s=0.1)
            except AssertionError:
                raise AssertionError(f"sent {sent}: {json.load(urllib.request.urlopen(url + 'api/status'))}") from None
            bad = status["bad_scenes"] + status["bad_feedback"]
            # every delivered message was judged (puts may be dropped under congestion, never accepted)
            assert 0 < bad <= sent and status["scenes"] >= 1 and status["feedback"] >= 1, status
            assert sum(status["bad_by_reason"].values()) == bad
            assert {"scene: too deeply nested", "scene: too large", "scene: number out of range", "scene: not UTF-8"} & set(
                status["bad_by_reason"]
            )
            assert hmi.proc.poll() is None
    finally:
        bus.close()


def test_text_from_the_wire_is_rendered_as_text_never_as_html(tmp_path, page) -> None:
    """A vehicle id that is HTML: the page shows it literally (feedback banner) and runs nothing."""
    from coop_sim.transport.zenoh_bus import ServiceBus

    evil = '<img src=x onerror="window.__xss=1">'
    zport = headless.free_port()
    bus = ServiceBus("test-hmi-xss", zport)
    try:
        hmi, url = start_hmi("--session", "test-hmi-xss", "--zenoh-port", str(zport), log=tmp_path / "hmi.log")
        with hmi:
            page.goto(with_token(url))
            page.wait_for_function("window.hmi && window.hmi.state.ready && window.hmi.state.wsConnected")
            scene = one_scene()
            scene["vehicles"][0]["id"] = evil
            scene["vehicles"][0]["vtype"] = "<b>car</b>"
            scene["scenario"] = "<script>window.__xss=2</script>"

            def drawn() -> bool:
                bus.publish_scene(json.dumps(scene).encode())
                return bool(page.evaluate(f"!!hmi.state.vehicles[{json.dumps(evil)}]"))

            wait_until(drawn, 20, "the scene with the HTML id drawn", poll_s=0.2)
            bus.publish_feedback({"t_s": scene["t_s"], "selected": evil, "direction": "left", "reason": "selected"})
            page.wait_for_function("hmi.state.lastFeedback !== null", timeout=10_000)
            banner = page.locator("#banner").inner_text()
            assert evil in banner, banner
            assert page.evaluate("window.__xss") is None, "no script from the wire ran"
            assert page.locator("img").count() == 0 and page.locator("b").count() == 0, "no element from the wire"
            assert "<script>" in page.locator("#mode").inner_text()
    finally:
        bus.close()


def drive_by_program(port: int, press: str, token: str | None) -> int:
    """A local program on /ws/driver, as a page would be but without an Origin header: it says
    hello, answers the clock pings (its clock is this machine's) and presses ``press``. The
    handshake's HTTP status (101: it got in and pressed)."""
    import asyncio
    import time

    import aiohttp

    now_us = lambda: round(time.time() * 1e6)  # noqa: E731

    async def drive() -> int:
        url = f"http://127.0.0.1:{port}/ws/driver" + (f"?token={token}" if token else "")
        async with aiohttp.ClientSession() as http:
            try:
                ws = await http.ws_connect(url)  # no Origin: not a browser
            except aiohttp.WSServerHandshakeError as exc:
                return exc.status
            async with ws:
                await ws.send_json({"type": "hello", "role": "driver"})
                for _ in range(3):  # the first pings (five at once, 0.1 s apart)
                    while (m := json.loads((await ws.receive(timeout=10)).data)).get("schema") != "coop.ping/1":
                        pass
                    await ws.send_json({"type": "pong", "sent_us": m["sent_us"], "page_us": now_us()})
                await ws.send_json({"type": "button", "input": press, "device_time_us": now_us()})
            return 101

    from concurrent.futures import ThreadPoolExecutor

    with ThreadPoolExecutor(1) as pool:  # its own event loop (the module's browser holds this thread's)
        return pool.submit(asyncio.run, drive()).result(timeout=60)


def test_a_local_program_without_the_secret_cannot_press(tmp_path) -> None:
    """Zenoh keeps a peer without credentials out; the HMI must not let it back in: a program that
    opens /ws/driver without Origin and without the secret is refused and counted, and nothing it
    does reaches the bus; with the secret the same program's press is published."""
    import threading
    import time

    from coop_sim.transport.zenoh_bus import ServiceBus

    zport = headless.free_port()
    bus = ServiceBus("test-hmi-secret", zport)
    ticking = threading.Event()

    def clock() -> None:  # the co-simulation service's clock: the HMI maps the press with it
        # real time since the start, not a count of waits: a thread held up by a loaded machine
        # sends late, not a clock that jumps (which the HMI's fit would take for a new run)
        t0 = time.monotonic()
        while not ticking.wait(0.05):
            bus.publish_clock(time.monotonic() - t0)

    ticker = threading.Thread(target=clock, daemon=True)
    ticker.start()
    try:
        hmi, url = start_hmi("--session", "test-hmi-secret", "--zenoh-port", str(zport), log=tmp_path / "hmi.log")
        port = int(url.rsplit(":", 1)[1].strip("/"))
        with hmi:
            wait_until(lambda: bus.clock_pub.matching_status.matching, 20, "the HMI following the clock")

            def status() -> dict:
                return json.load(urllib.request.urlopen(url + "api/status"))

            # a press before the HMI has fitted the service's clock is held back (counted as
            # input_waiting_for_clock): wait until it knows the clock's rate
            wait_until(lambda: status()["driver_clock_rate"] is not None, 30, "the HMI fitting the service's clock", poll_s=0.05)
            without = drive_by_program(port, "without the secret", None)
            with_secret = drive_by_program(port, "with the secret", HMI_TOKEN)
            pressed: list[dict] = []

            def arrived() -> bool:
                pressed.extend(m for topic, m in bus.drain() if topic == "button")
                return any(m.get("input") == "with the secret" for m in pressed)

            assert (without, with_secret) == (403, 101)
            try:
                wait_until(arrived, 20, "the press with the secret on the bus", poll_s=0.05)
            except AssertionError as exc:
                raise AssertionError(f"{exc}; the HMI's status: {status()}") from None
            # one publisher, in order: a press without the secret would have arrived before it
            assert [m["input"] for m in pressed] == ["with the secret"], pressed
            st = status()
            assert st["sockets_refused"] == 1 and st["buttons_published"] == 1, st
            assert "without this HMI's secret" in st["last_error"]
    finally:
        ticking.set()
        ticker.join()
        bus.close()


def test_a_page_opened_without_the_token_says_where_to_get_it(tmp_path, page) -> None:
    hmi, url = start_hmi("--zenoh-port", str(headless.free_port()), log=tmp_path / "hmi.log")
    with hmi:
        page.goto(url + "driver")
        page.wait_for_function("window.driver && window.driver.state.ready")
        assert "without the HMI's token" in page.locator("#note").inner_text()
        assert page.evaluate("window.driver.state.wsConnected") is False
        assert http_status(url + "driver?token=not-the-secret", {}) == 403
        page.goto(with_token(url + "driver?panel=1"))  # the cookie, and on to the address without the token
        page.wait_for_function("window.driver && window.driver.state.wsConnected", timeout=20_000)
        assert page.url == url + "driver?panel=1"
        page.goto(url)  # the GUI too, by the cookie alone
        page.wait_for_function("window.hmi && window.hmi.state.ready && window.hmi.state.wsConnected", timeout=20_000)
        assert json.load(urllib.request.urlopen(url + "api/status"))["sockets_refused"] == 0


def test_a_live_page_without_the_service_says_why_it_is_not_linked(tmp_path, page) -> None:
    """No service on the HMI's Zenoh port: after the HMI's 3 s the page's note names the endpoint
    and the likeliest cause (the line of /api/status) instead of the bare waiting note."""
    port = headless.free_port()
    hmi, url = start_hmi("--session", "nobody", "--zenoh-port", str(port), log=tmp_path / "hmi.log")
    with hmi:
        page.goto(with_token(url))
        page.wait_for_function("window.hmi && window.hmi.state.ready && window.hmi.state.wsConnected", timeout=20_000)
        page.wait_for_function(
            "document.getElementById('message').textContent.includes('Not linked to the co-simulation service')", timeout=20_000
        )
        note = page.locator("#message").inner_text()
        assert f"tls/127.0.0.1:{port}" in note and "nothing listens there" in note and "wrong port" in note, note
