"""The driver station: the world view renders through the display model the selection uses, and a
person's path (pointer as gaze, the space key) through real processes, Zenoh and Chromium.

The view is checked on pixels: a vehicle projected by the Python display model
(``coop_sim.human.display``) must be drawn at that pixel of the page.
"""

from __future__ import annotations

import io
import json
from pathlib import Path

import pytest
from PIL import Image

from coop_sim.apps import headless
from coop_sim.hmi.scene import validate_scene
from coop_sim.human.display import load_display
from tests.helpers import Process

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


def is_yellow(p: tuple[int, ...]) -> bool:
    return p[0] > 120 and p[1] > 80 and p[2] < 0.5 * p[1] and p[0] > 1.2 * p[2] + 60


def start_hmi(tmp_path: Path, *args: str) -> tuple[Process, str]:
    port = headless.free_port()
    proc = Process("coop-sim", "hmi", "--port", str(port), "--zenoh-port", str(headless.free_port()), *args, log=tmp_path / "hmi.log")
    url = f"http://127.0.0.1:{port}/"
    try:
        headless.wait_http(url + "api/config")
    except RuntimeError:
        proc.stop()
        raise AssertionError(proc.output()) from None
    return proc, url


@pytest.fixture(scope="module")
def browser():
    from playwright.sync_api import sync_playwright

    with sync_playwright() as p:
        b = headless.launch(p)
        yield b
        b.close()


def open_driver(browser, url: str, viewport: dict, query: str = ""):
    ctx = browser.new_context(viewport=viewport, device_scale_factor=1)
    page = ctx.new_page()
    errors: list[str] = []
    page.on("pageerror", lambda e: errors.append(str(e)))
    page.goto(url + "driver" + query)
    page.wait_for_function("window.driver && window.driver.state.ready", timeout=30_000)
    return ctx, page, errors


@pytest.mark.parametrize(
    ("display", "viewport", "query", "ego_yaw"),
    [
        ("paper3", VIEWPORT, "", 0.0),
        ("paper3", {"width": 640, "height": 360}, "?panel=2", 0.05),
        ("laptop", {"width": 640, "height": 360}, "", -0.03),
    ],
)
def test_the_view_draws_a_vehicle_where_the_display_model_projects_it(browser, tmp_path, display, viewport, query, ego_yaw) -> None:
    """Vehicles ahead and beside, the ego slightly turned: each one's rear face, projected by the
    Python display model, is yellow on the page's screenshot; the pixel beside the car is not."""
    model = load_display(display)
    proc, url = start_hmi(tmp_path, "--display", display)
    try:
        ctx, page, errors = open_driver(browser, url, viewport, query)
        cars = [{"id": "a", "vtype": "sports_car", "s_m": 135.0, "d_m": 0.0}, {"id": "b", "vtype": "sports_car", "s_m": 111.0, "d_m": 6.2},
                {"id": "c", "vtype": "sports_car", "s_m": 160.0, "d_m": 3.8}, {"id": "d", "vtype": "sports_car", "s_m": 104.0, "d_m": -1.5}]  # fmt: skip
        page.evaluate("m => window.driver.show(m)", scene(cars, ego_yaw_rad=ego_yaw))
        page.wait_for_function("window.driver.state.framesRendered > 3")
        png = page.screenshot()
        img = Image.open(io.BytesIO(png)).convert("RGB")
        checked = 0
        for car in cars:
            # the middle of its rear face (what the driver sees of it from behind), below the lamps
            hit = model.project((car["s_m"] - 2.24, car["d_m"], 0.3), 100.0, 3.5, ego_yaw)
            if hit is None:
                continue
            where = page.evaluate("([p, x, y]) => window.driver.pagePixel(p, x, y)", list(hit))
            if where is None:
                continue  # that panel is in another window
            x, y = round(where["x"]), round(where["y"])
            assert 0 <= x < img.width and 0 <= y < img.height
            assert is_yellow(img.getpixel((x, y))), f"{car['id']} at {hit} -> page ({x}, {y}): {img.getpixel((x, y))}"
            # and the page's inverse: that page pixel is the same panel pixel (the pointer as gaze uses it)
            back = page.evaluate("([x, y]) => window.driver.panelPixel(x, y)", [where["x"], where["y"]])
            assert back["panel"] == hit[0] and abs(back["x_px"] - hit[1]) < 1e-3 and abs(back["y_px"] - hit[2]) < 1e-3
            checked += 1
        assert checked >= 1, "no car on the panels shown"
        # far off any car: road or sky, not yellow
        assert not is_yellow(img.getpixel((2, 2)))
        ctx.close()
        assert not errors, errors
    finally:
        proc.stop()


def test_the_service_serves_the_display_and_refuses_a_bad_one(tmp_path) -> None:
    import urllib.request

    proc, url = start_hmi(tmp_path, "--display", "monitor")
    try:
        d = json.loads(urllib.request.urlopen(url + "api/display").read())
        assert d["schema"] == "coop.display/1" and d["name"] == "monitor" and [p["name"] for p in d["panels"]] == ["centre"]
        assert d["panels"][0]["width_px"] == 2560
    finally:
        proc.stop()
    bad = Process("coop-sim", "hmi", "--display", "nope", log=tmp_path / "bad.log")
    assert bad.proc.wait(timeout=30) == 2
    assert "no display set-up 'nope'" in bad.output()
