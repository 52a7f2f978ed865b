"""The HMI service's hub and driver-input bridge with a fake bus (no web server, no Zenoh)."""

from __future__ import annotations

import asyncio
import json
import time
from typing import Any

import pytest

from coop_sim.hmi.driver_input import DriverInput, now_us
from coop_sim.hmi.hub import HmiStats, Hub


class FakeBus:
    def __init__(self) -> None:
        self.tokens: dict[str, bool] = {}
        self.viewing = False
        self.inputs: list[tuple[str, dict[str, Any]]] = []
        self.offsets: list[tuple[str, dict[str, Any]]] = []

    def set_bridge(self, name: str, online: bool) -> None:
        self.tokens[name] = online

    def set_viewing(self, viewing: bool) -> None:
        self.viewing = viewing

    def publish_input(self, topic: str, message: dict[str, Any]) -> None:
        self.inputs.append((topic, message))

    def publish_offset(self, name: str, message: dict[str, Any]) -> None:
        self.offsets.append((name, message))


class FakeSocket:
    closed = False

    def __init__(self) -> None:
        self.sent: list[str] = []

    async def send_str(self, data: str) -> None:
        self.sent.append(data)

    async def close(self) -> bool:
        self.closed = True
        return True


@pytest.fixture
def loop():
    lp = asyncio.new_event_loop()
    yield lp
    lp.close()


def driver_input(loop, pointer_gaze: bool = True) -> tuple[DriverInput, FakeBus, HmiStats]:
    stats, bus = HmiStats(), FakeBus()
    d = DriverInput(loop, stats, pointer_gaze=pointer_gaze, panel_names=("left", "centre", "right"))
    d.attach(bus)
    return d, bus, stats


def clocks_known(d: DriverInput, page_behind_us: int = 3_000_000, sim_ahead_us: int = 7_000_000, speed: float = 1.0) -> None:
    sent = now_us()
    d.message(d.open(lambda _: None), json.dumps({"type": "pong", "sent_us": sent, "page_us": sent - page_behind_us}))
    # four clock messages a step (0.1 s of simulation time) apart (the fit needs 0.3 s of them): at
    # ``speed`` x real time, the latest just now at ``sim_ahead_us`` ahead of the service's clock
    t, mono, step_wall_us = now_us(), time.monotonic(), round(100_000 / speed)
    for k in (3, 2, 1, 0):
        d.clock.sim.observe(t - k * 100_000 + sim_ahead_us, t - k * step_wall_us, mono - k * step_wall_us * 1e-6)


def test_a_driver_views_hello_declares_its_tokens_and_leaving_drops_them(loop) -> None:
    d, bus, _ = driver_input(loop)
    view = d.open(lambda _: None)
    assert bus.tokens == {}
    d.message(view, json.dumps({"type": "hello", "role": "driver", "pointer": True}))
    assert bus.tokens == {"hmi-button": True, "pointer": True}
    d.close(view)
    assert bus.tokens == {"hmi-button": False, "pointer": False}
    d2, bus2, _ = driver_input(loop, pointer_gaze=False)  # the service was not started with --pointer-gaze
    d2.message(d2.open(lambda _: None), json.dumps({"type": "hello", "pointer": True}))
    assert bus2.tokens == {"hmi-button": True, "pointer": False}


def test_a_press_waits_for_both_clocks_then_goes_out_with_its_offset(loop) -> None:
    d, bus, stats = driver_input(loop)
    view = d.open(lambda _: None)
    d.message(view, json.dumps({"type": "hello", "pointer": False}))
    press = json.dumps({"type": "button", "input": "key Space", "device_time_us": 1_000_000})
    d.message(view, press)
    assert stats.input_waiting_for_clock == 1 and bus.inputs == []
    clocks_known(d)
    d.message(view, press)
    d.message(view, press)
    (topic, m), (_, m2) = bus.inputs
    assert topic == "button" and m["source"] == "hmi-button" and m["input"] == "key Space" and [m["seq"], m2["seq"]] == [0, 1]
    # simulation - page = (service - page) + (simulation - service), each measured within its delay
    assert abs(m["clock_offset_us"] - 10_000_000) < 50_000, m
    assert [name for name, _ in bus.offsets] == ["hmi-button"], "the offset once, until it moves"
    assert bus.offsets[0][1]["offset_us"] == m["clock_offset_us"] and stats.buttons_published == 2


def test_at_a_quarter_of_real_time_a_press_maps_to_the_simulation_time_of_its_moment(loop) -> None:
    """``serve --speed 0.25``: a second of the page's clock is 0.25 s of simulation time, so the
    offset differs per press; the published offset carries the rate and is sent once while the
    presses stay on its line."""
    d, bus, _ = driver_input(loop)
    view = d.open(lambda _: None)
    d.message(view, json.dumps({"type": "hello", "pointer": False}))
    clocks_known(d, page_behind_us=3_000_000, sim_ahead_us=7_000_000, speed=0.25)
    page_now = now_us() - 3_000_000
    sim_now = now_us() + 7_000_000  # the simulation clock at the latest clock message (just now)
    for dt_us in (-1_000_000, 0, 1_000_000):
        d.message(view, json.dumps({"type": "button", "input": "key Space", "device_time_us": page_now + dt_us}))
    sims = [m["device_time_us"] + m["clock_offset_us"] for _, m in bus.inputs]
    assert [round((t - sim_now) * 1e-3) for t in sims] == pytest.approx([-250, 0, 250], abs=20), sims
    (name, published), = bus.offsets  # fmt: skip
    assert published["rate"] == pytest.approx(0.25) and published["device_time_us"] == page_now - 1_000_000


def test_pointer_gaze_only_from_a_pointer_view_on_a_known_panel(loop) -> None:
    d, bus, stats = driver_input(loop)
    clocks_known(d)
    plain, pointer = d.open(lambda _: None), d.open(lambda _: None)
    d.message(plain, json.dumps({"type": "hello", "pointer": False}))
    d.message(pointer, json.dumps({"type": "hello", "pointer": True}))
    gaze = {"type": "gaze", "panel": "centre", "x_px": 960.123, "y_px": 540.0, "valid": True, "device_time_us": 5}
    d.message(plain, json.dumps(gaze))
    assert bus.inputs == [], "a view that does not send its pointer is not a gaze source"
    d.message(pointer, json.dumps(gaze))
    (topic, m), = bus.inputs  # fmt: skip
    assert topic == "gaze" and m["source"] == "pointer" and m["pointer"] is True and m["x_px"] == 960.12
    for bad in ({**gaze, "panel": "roof"}, {**gaze, "valid": 1}, {**gaze, "device_time_us": -1}, {"type": "dance"}, {"no": "type"}):
        d.message(pointer, json.dumps(bad))
    d.message(pointer, "{not json")
    assert stats.bad_input == 6 and len(bus.inputs) == 1 and stats.last_error.startswith("driver input: ")


def test_pings_go_to_a_view_once_it_said_hello(loop) -> None:
    d, _, _ = driver_input(loop)
    sent: list[str] = []
    view = d.open(sent.append)

    async def a_while() -> None:
        task = asyncio.create_task(d.keep_pinging(view, first_s=0.005))
        for _ in range(4):  # rounds of the pinger before the hello: nothing goes out
            await asyncio.sleep(0.005)
        assert sent == []
        d.message(view, json.dumps({"type": "hello"}))
        deadline = loop.time() + 10
        while len(sent) < 2 and loop.time() < deadline:
            await asyncio.sleep(0.005)
        task.cancel()

    loop.run_until_complete(a_while())
    assert len(sent) >= 2 and all(json.loads(s)["schema"] == "coop.ping/1" for s in sent)


def test_the_hub_greets_a_browser_counts_bad_scenes_and_holds_the_viewer_token(loop) -> None:
    bus = FakeBus()
    hub = Hub(loop, "s", HmiStats(), more_status=lambda: {"extra": 1})
    hub.attach(bus)
    sock = FakeSocket()
    client = hub.join(sock)
    assert bus.viewing is True
    hub.on_scene(b"{not json")
    hub.on_feedback(json.dumps({"schema": "coop.feedback/1"}).encode())
    loop.run_until_complete(asyncio.sleep(0))  # the callbacks moved to the loop
    status = hub.status()
    assert status["bad_scenes"] == 1 and status["bad_feedback"] == 1 and status["extra"] == 1 and status["clients"] == 1
    assert [json.loads(t)["schema"] for t in client.queue] == [status["schema"]], "the status first, nothing bad passed on"
    hub.leave(client)
    assert bus.viewing is False and hub.clients == set()


def test_the_page_secret_is_fresh_per_process_or_a_checked_one_from_the_environment() -> None:
    from coop_sim.contracts.errors import ConfigError
    from coop_sim.hmi.access import TOKEN_ENV, PageSecret, cookie_name

    a, b = PageSecret.make({}), PageSecret.make({})
    assert a.token != b.token and len(a.token) >= 32
    assert a.admits(a.token) and not a.admits(b.token) and not a.admits(None) and not a.admits("")
    assert not a.admits(a.token[:-1]) and not a.admits(a.token + "x")
    given = PageSecret.make({TOKEN_ENV: "lab-token-0123456789"})
    assert given.token == "lab-token-0123456789" and given.query() == "token=lab-token-0123456789"
    for bad in ("short", "with space in it 0123456789", "ünïcode-0123456789ab"):
        with pytest.raises(ConfigError, match=TOKEN_ENV):
            PageSecret.make({TOKEN_ENV: bad})
    assert cookie_name(8080) != cookie_name(8081), "two HMIs on one host keep their cookies apart"
