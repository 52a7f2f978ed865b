"""The driver station: the world view renders through the display model the selection uses, and a
person's path (pointer as gaze, the space key) through real processes, Zenoh and Chromium.

The view is checked on pixels: a vehicle projected by the Python display model
(``coop_sim.human.display``) must be drawn at that pixel of the page.
"""

from __future__ import annotations

import io
import json
import re

import pytest
from PIL import Image

from coop_sim.apps import headless
from coop_sim.hmi.scene import validate_scene
from coop_sim.human.display import load_display
from tests.helpers import Process, start_hmi, wait_until, with_token

VIEWPORT = {"width": 1536, "height": 288}  # three 16:9 panels of 512 x 288 side by side


def scene(vehicles: list[dict], ego_d_m: float = 3.5, ego_yaw_rad: float = 0.0) -> dict:
    lanes = [{"lane": k, "centre_d_m": 3.5 * k, "start_s_m": 20.0, "end_s_m": 400.0} for k in range(3)]
    ego = {"s_m": 100.0, "d_m": ego_d_m, "yaw_rad": ego_yaw_rad, "lane": 1, "speed_mps": 25.0, "accel_mps2": 0.0, "length_m": 4.8,
           "width_m": 1.9, "indicator_left": False, "indicator_right": False, "brake_light": False, "behaviour": "keep"}  # fmt: skip
    base = {"vtype": "car", "yaw_rad": 0.0, "length_m": 4.5, "width_m": 1.8, "speed_mps": 25.0, "brake_light": False,
            "p_change_left": 0.0, "p_change_right": 0.0, "predicted": None, "selected": False}  # fmt: skip
    msg = {"schema": "coop.scene/1", "seq": 1, "t_s": 1.0, "published_unix_ms": 0, "scenario": "test", "mode": "cooperative",
           "bridge_online": True, "prediction_threshold": 0.5, "road": {"lane_width_m": 3.5, "ego_lane": 1, "lanes": lanes, "ramp_sd_m": []},
           "ego": ego, "plan": None, "vehicles": [{**base, **v} for v in vehicles]}  # fmt: skip
    assert validate_scene(msg) is None
    return msg


#: each type's size (length, width; sumo_nets/vtypes.add.xml, the bus a 12 m coach) and a height
#: on the middle of its rear face (m): body, not glass, lamps or the truck's chassis gap
TYPES = {
    "car": (4.5, 1.8, 0.55),
    "sports_car": (4.4, 1.9, 0.5),
    "van": (5.5, 2.0, 0.7),
    "truck": (16.5, 2.55, 2.0),
    "bus": (12.0, 2.55, 1.4),
}


def screenshot(page, msg: dict) -> Image.Image:
    """The page's pixels once it has drawn ``msg`` and rendered two frames since."""
    page.evaluate("m => window.driver.show(m)", msg)
    n = page.evaluate("window.driver.state.framesRendered")
    page.wait_for_function(f"window.driver.state.framesRendered > {n + 2}")
    return Image.open(io.BytesIO(page.screenshot())).convert("RGB")


def differs(a: tuple[int, ...], b: tuple[int, ...], by: int = 12) -> bool:
    return max(abs(x - y) for x, y in zip(a, b, strict=True)) > by


def open_driver(browser, address: str, viewport: dict, *, full_resolution: bool = True):
    """The driver view at ``address`` (with the HMI's token) in a fresh browser context, rendered at
    full resolution (``?render_scale=1``) unless told to adapt it as a live page does."""
    ctx = browser.new_context(viewport=viewport, device_scale_factor=1)
    page = ctx.new_page()
    errors: list[str] = []
    page.on("pageerror", lambda e: errors.append(str(e)))
    page.goto(address + ("&" if "?" in address else "?") + "render_scale=1" if full_resolution else address)
    page.wait_for_function("window.driver && window.driver.state.ready", timeout=30_000)
    return ctx, page, errors


@pytest.mark.parametrize(
    ("display", "viewport", "query", "ego_yaw", "types_seen"),
    [
        ("paper3", VIEWPORT, "", 0.0, 5),
        ("paper3", {"width": 640, "height": 360}, "?panel=2", 0.05, 1),
        ("laptop", {"width": 640, "height": 360}, "", -0.03, 3),
    ],
)
def test_the_view_draws_each_vehicle_type_where_the_display_model_projects_it(
    browser, tmp_path, display, viewport, query, ego_yaw, types_seen
) -> None:
    """A vehicle of each type ahead or beside, the ego slightly turned: the middle of each one's rear
    face, projected by the Python display model, is a pixel its drawing changed (against the same
    road without vehicles), and the road 1.5 m beside the vehicle is not."""
    model = load_display(display)
    proc, url = start_hmi("--zenoh-port", str(headless.free_port()), "--display", display, log=tmp_path / "hmi.log")
    try:
        ctx, page, errors = open_driver(browser, with_token(url + "driver" + query), viewport)
        places = [("car", 135.0, 0.0), ("sports_car", 111.0, 6.2), ("van", 160.0, 3.8), ("truck", 190.0, 7.0), ("bus", 150.0, 0.0),
                  ("car", 104.0, -1.5)]  # fmt: skip
        cars = [{"id": f"{t}{i}", "vtype": t, "s_m": s, "d_m": d, "length_m": TYPES[t][0], "width_m": TYPES[t][1]}
                for i, (t, s, d) in enumerate(places)]  # fmt: skip
        empty = screenshot(page, scene([], ego_yaw_rad=ego_yaw))
        img = screenshot(page, scene(cars, ego_yaw_rad=ego_yaw))
        img.save(tmp_path / "view.png")
        checked = set()
        for car in cars:
            length, width, height = TYPES[car["vtype"]]
            hit = model.project((car["s_m"] - length / 2 + 0.05, car["d_m"], height), 100.0, 3.5, ego_yaw)
            beside = model.project((car["s_m"] - length / 2 + 0.05, car["d_m"] + width / 2 + 1.5, height), 100.0, 3.5, ego_yaw)
            if hit is None:
                continue
            where = page.evaluate("([p, x, y]) => window.driver.pagePixel(p, x, y)", list(hit))
            if where is None:
                continue  # that panel is in another window
            x, y = round(where["x"]), round(where["y"])
            assert 0 <= x < img.width and 0 <= y < img.height
            assert differs(img.getpixel((x, y)), empty.getpixel((x, y))), f"{car['id']} at {hit} -> page ({x}, {y}): no vehicle drawn there"
            # (unless another vehicle is farther on along that line of sight)
            side_d = car["d_m"] + width / 2 + 1.5
            hidden = any(o is not car and o["s_m"] > car["s_m"] and abs(o["d_m"] - side_d) < 4.0 for o in cars)
            if beside is not None and not hidden:
                b = page.evaluate("([p, x, y]) => window.driver.pagePixel(p, x, y)", list(beside))
                if b is not None:
                    bx, by = round(b["x"]), round(b["y"])
                    assert not differs(img.getpixel((bx, by)), empty.getpixel((bx, by)), 40), f"{car['id']}: drawn 1.5 m beside itself"
            # and the page's inverse: that page pixel is the same panel pixel (the pointer as gaze uses it)
            back = page.evaluate("([x, y]) => window.driver.panelPixel(x, y)", [where["x"], where["y"]])
            assert back["panel"] == hit[0] and abs(back["x_px"] - hit[1]) < 1e-3 and abs(back["y_px"] - hit[2]) < 1e-3
            checked.add(car["vtype"])
        assert len(checked) >= types_seen, f"only {checked} on the panels shown"
        ctx.close()
        assert not errors, errors
    finally:
        proc.stop()


def test_the_service_serves_the_display_and_refuses_a_bad_one(tmp_path) -> None:
    import urllib.request

    proc, url = start_hmi("--zenoh-port", str(headless.free_port()), "--display", "monitor", log=tmp_path / "hmi.log")
    try:
        d = json.loads(urllib.request.urlopen(url + "api/display").read())
        assert d["schema"] == "coop.display/1" and d["name"] == "monitor" and [p["name"] for p in d["panels"]] == ["centre"]
        assert d["panels"][0]["width_px"] == 2560
    finally:
        proc.stop()
    bad = Process("coop-sim", "hmi", "--display", "nope", log=tmp_path / "bad.log")
    assert bad.proc.wait(timeout=30) == 2
    assert "no display set-up 'nope'" in bad.output()


# ------------------------------------------------------------------ a person's path, live
S2_SHORT = ("--set", "duration_s=12")
#: The live service's pace, x real time: slow enough that the load cannot push the press past its moment.
SPEED = 0.25


def test_a_person_looks_at_the_sports_car_and_presses_and_the_replay_gives_the_same_injection(browser, tmp_path) -> None:
    """s2 live at a quarter of real time (``serve --speed 0.25``): the pointer (as gaze) follows the
    sports car on the driver view, the space key goes down at 1.3 s of simulation time, about 4 s
    before its cut-in. The run records the press near that time, the selection of the sports car,
    the injection and the ego's lane change before the cut-in, and refuses none of the page's input
    for its clock (the page's clock mapped at the service's rate); the recorded session, replayed in
    lockstep through the replay bridge, gives the injection at the same step.

    At a quarter of real time a press the load delays by 0.4 s of wall time is 0.1 s late in
    simulation time, so a loaded machine cannot push it past its moment; every condition is on
    simulation time."""
    from coop_sim.apps.bridge import bridged_source
    from coop_sim.cosim.runs import run_mode
    from coop_sim.scenario import loader
    from tests.helpers import events_of, first_event

    zport, session = headless.free_port(), "person"
    out = tmp_path / "live"
    serve = Process("coop-sim", "serve", "s2_sports_car", "--session", session, "--zenoh-port", str(zport), "--out", str(out),
                    "--wait", "60", "--speed", str(SPEED), *S2_SHORT, log=tmp_path / "serve.log")  # fmt: skip
    port = headless.free_port()
    hmi = Process("coop-sim", "hmi", "--port", str(port), "--session", session, "--zenoh-port", str(zport), "--pointer-gaze",
                  log=tmp_path / "hmi.log")  # fmt: skip
    model = load_display("paper3")
    try:
        url = f"http://127.0.0.1:{port}/"
        headless.wait_http(url + "api/config")
        # the driver view's address as the HMI printed it, with its secret (a fresh one: no token given)
        printed = re.search(r"driver view: (http://127\.0\.0\.1:\d+/driver\?token=[\w-]+) ", hmi.wait_for_output("driver view:", 30))
        assert printed, hmi.output()
        ctx, page, errors = open_driver(browser, printed[1], VIEWPORT, full_resolution=False)
        pressed_at = None
        deadline_ok = wait_until(lambda: page.evaluate("window.driver.state.t_s") is not None, 90, "the first scene on the driver view")
        assert deadline_ok
        import time

        end = time.monotonic() + 3.0 / SPEED + 60  # a generous bound on the wall time the first 3 s take
        while time.monotonic() < end:
            st = page.evaluate("({t: window.driver.state.t_s, ego: window.driver.state.ego, shown: window.driver.state.shown})")
            car = next((v for v in st["shown"] if v["id"] == "sports_car"), None)
            if car is not None:
                ego = st["ego"]
                hit = model.project((car["s_m"], car["d_m"], 0.75), ego["s_m"], ego["d_m"], ego["yaw_rad"])
                if hit is not None:
                    where = page.evaluate("([p, x, y]) => window.driver.pagePixel(p, x, y)", list(hit))
                    page.mouse.move(where["x"], where["y"])
            if pressed_at is None and st["t"] >= 1.3:
                page.keyboard.press("Space")
                pressed_at = st["t"]
            if st["t"] >= 3.0:
                break
            time.sleep(0.02)
        assert pressed_at is not None, "the scenario never reached 1.3 s on the driver view"
        serve.wait_for_output("run 0:", 12 / SPEED + 90)
        ctx.close()
        assert not errors, errors
    finally:
        hmi.stop()
        serve.stop()
    run = out / "run=0"
    ev = events_of(run)
    kinds = [e["kind"] for e in ev]
    assert "button" in kinds, serve.output()
    assert "clock: refused" not in serve.output(), "the page's clock is mapped at the service's rate: " + serve.output()
    press = next(e for e in ev if e["kind"] == "button")
    assert pressed_at - 0.1 <= press["t_s"] <= pressed_at + 0.6, (press, pressed_at)
    sel = first_event(ev, "selection", "sports_car")
    inj = first_event(ev, "injection", "sports_car")
    lc = first_event(ev, "lane_change_start", "ego")
    cut = first_event(ev, "cut_in_start", "sports_car")
    assert sel["direction"] == "left" and inj["t_s"] < lc["t_s"] < cut["t_s"], (sel, inj, lc, cut)
    assert 3.0 < cut["t_s"] - inj["t_s"] < 5.0, "pressed about 4 s before the cut-in"
    lines = [json.loads(x) for x in (run / "session.gaze.jsonl").read_text().splitlines()]
    assert {m.get("recorded_source") for m in lines[1:]} == {"pointer", "hmi-button"}
    assert all(m.get("pointer") for m in lines[1:] if m["topic"] == "gaze"), "pointer samples are marked as such"
    # the recorded session through the replay bridge, in lockstep
    sc = loader.load("s2_sports_car", overrides=list(S2_SHORT[1:]))
    with bridged_source(run / "session.gaze.jsonl", "person-replay", headless.free_port()) as bridged:
        again = run_mode(sc, "cooperative", source=bridged.source)
        stats = bridged.source.bus.stats
    cols = again.recorder.events
    ev2 = [dict(zip(cols, row, strict=True)) for row in zip(*cols.values(), strict=True)]
    inj2 = [e for e in ev2 if e["kind"] == "injection" and e["vehicle_id"] == "sports_car"]
    assert inj2 and inj2[0]["t_s"] == pytest.approx(inj["t_s"], abs=1e-9), (
        f"{inj2} {inj} {stats} {[(e['kind'], round(e['t_s'], 2)) for e in ev2][:12]}"
    )
    assert [e["t_s"] for e in ev2 if e["kind"] == "button"] == [e["t_s"] for e in ev if e["kind"] == "button"]
