"""The driver view replays a recorded cooperative run from the driver's seat: the gaze point the run
took in is drawn at its panel pixel, the press and what it selected are shown, and the GUI's
timeline in another window drives it. Real libsumo run, the HMI's process, headless Chromium.
"""

from __future__ import annotations

import io
import json
from pathlib import Path

import pyarrow.parquet as pq
import pytest
from PIL import Image

from coop_sim.apps.runner import Outputs, RunSpec, execute
from coop_sim.human.session import delivery_us
from tests.helpers import start_hmi

VIEWPORT = {"width": 1536, "height": 288}  # paper3's three 16:9 panels of 512 x 288 side by side
PANELS = ("left", "centre", "right")
RUN = "s2_sports_car/cooperative/0"


@pytest.fixture(scope="module")
def batch(tmp_path_factory) -> Path:
    """A batch of one cooperative run of s2 (the run keeps the session it used)."""
    out = tmp_path_factory.mktemp("batch")
    execute(RunSpec("s2_sports_car", "cooperative", seed=0, overrides=("duration_s=10",), outputs=Outputs(batch=out)))
    return out


def session_gaze(batch: Path) -> list[dict]:
    path = batch / "session" / "scenario=s2_sports_car" / "mode=cooperative" / "seed=0" / "session.gaze.jsonl"
    lines = [json.loads(ln) for ln in path.read_text().splitlines()[1:]]
    return [m for m in lines if m["topic"] == "gaze"]


def magenta_centre(img: Image.Image, near: tuple[float, float], radius: int = 30) -> tuple[float, float] | None:
    """The centroid of the marker's magenta pixels within ``radius`` of ``near`` (None: none)."""
    xs, ys = [], []
    for y in range(max(0, int(near[1]) - radius), min(img.height, int(near[1]) + radius)):
        for x in range(max(0, int(near[0]) - radius), min(img.width, int(near[0]) + radius)):
            r, g, b = img.getpixel((x, y))[:3]
            if r > 200 and b > 200 and g < 90:
                xs.append(x)
                ys.append(y)
    return (sum(xs) / len(xs), sum(ys) / len(ys)) if xs else None


def test_the_driver_view_replays_the_run_with_the_recorded_gaze_and_the_selection(batch, browser, tmp_path) -> None:
    # one file of a hive tree is read as it is (pq.read_table would infer the partitions)
    ev = pq.ParquetFile(batch / "events" / "scenario=s2_sports_car" / "mode=cooperative" / "seed=0" / "events.parquet").read().to_pylist()
    press_t = next(e["t_s"] for e in ev if e["kind"] == "button")
    feedback = next(e for e in ev if e["kind"] == "feedback")
    assert feedback["vehicle_id"] == "sports_car" and feedback["t_s"] == press_t
    # the gaze sample the run had taken in by the press's step, where the page must draw it
    gaze = [g for g in session_gaze(batch) if delivery_us(g) * 1e-6 <= press_t + 1e-9][-1]
    assert gaze["valid"]
    width = VIEWPORT["width"] / 3
    expected = (PANELS.index(gaze["panel"]) * width + gaze["x_px"] / 1920 * width, gaze["y_px"] / 1080 * VIEWPORT["height"])

    hmi, url = start_hmi("--replay", str(batch), log=tmp_path / "hmi.log")
    ctx = browser.new_context(viewport=VIEWPORT, device_scale_factor=1)
    errors: list[str] = []
    try:
        page = ctx.new_page()
        page.on("pageerror", lambda e: errors.append(str(e)))
        page.goto(f"{url}driver?run={RUN}")
        page.wait_for_function("window.driver && window.driver.state.ready && window.driver.state.replay", timeout=30_000)
        assert page.evaluate("driver.state.replay.gaze") > 100

        t = page.evaluate("t => window.driver.seek(t)", press_t)
        assert abs(t - press_t) < 1e-6
        state = page.evaluate("driver.state.gaze")
        assert state["panel"] == gaze["panel"] and state["x_px"] == gaze["x_px"] and state["y_px"] == gaze["y_px"]
        img = Image.open(io.BytesIO(page.screenshot())).convert("RGB")
        img.save(tmp_path / "press.png")
        found = magenta_centre(img, expected)
        assert found is not None, f"no gaze marker near {expected}"
        assert abs(found[0] - expected[0]) <= 2.0 and abs(found[1] - expected[1]) <= 2.0, (found, expected)
        # the press is shown (the ring red) and what it selected: the note and the car drawn selected
        assert page.evaluate("driver.state.pressShown") is True
        r, g, b = img.getpixel((round(expected[0]) + 17, round(expected[1])))
        assert r > 200 and g < 80 and b < 80, (r, g, b)
        note = page.locator("#note")
        assert note.is_visible() and "prediction injected: sports_car" in note.inner_text()
        page.evaluate("t => window.driver.seek(t)", press_t + 0.3)
        assert page.evaluate("driver.state.vehicles.sports_car.selected") is True
        # the cockpit's instruments show the press's feedback: the light and the sports car's outline
        cockpit = page.evaluate("driver.state.cockpit")
        assert cockpit["light"] == "selected" and cockpit["outline"]["vtype"] == "sports_car", cockpit
        assert page.evaluate("driver.state.pressShown") is False

        # before the press: no selection, no note; the marker elsewhere (the gaze of that time)
        page.evaluate("t => window.driver.seek(t)", press_t - 1.0)
        assert page.evaluate("driver.state.vehicles.sports_car.selected") is False
        assert page.evaluate("driver.state.cockpit.light") == "idle"
        assert not note.is_visible()

        # the GUI's timeline in another window drives the driver's seat of the same run
        gui = ctx.new_page()
        gui.on("pageerror", lambda e: errors.append(str(e)))
        gui.goto(f"{url}?run={RUN}")
        gui.wait_for_function("window.hmi && window.hmi.state.ready && window.hmi.state.replay")
        assert gui.locator("#driver-link").get_attribute("href") == f"/driver?run={RUN}"
        gui.evaluate("t => window.hmi.seek(t)", press_t + 0.5)
        page.wait_for_function("t => Math.abs(window.driver.state.replay.t_s - t) < 1e-6", arg=press_t + 0.5, timeout=5_000)
    finally:
        ctx.close()
        hmi.stop()
    assert not errors, errors


def test_a_run_without_a_session_is_replayed_without_the_gaze_point(tmp_path, browser) -> None:
    """An automated run keeps no session: the driver's seat replays it and says there is no gaze."""
    out = tmp_path / "auto"
    execute(RunSpec("s2_sports_car", "automated", seed=0, overrides=("duration_s=3",), outputs=Outputs(directory=out)))
    assert not (out / "session.gaze.jsonl").exists()
    hmi, url = start_hmi("--replay", str(out), log=tmp_path / "hmi.log")
    ctx = browser.new_context(viewport=VIEWPORT, device_scale_factor=1)
    try:
        page = ctx.new_page()
        page.goto(f"{url}driver")
        page.wait_for_function("window.driver && window.driver.state.ready && window.driver.state.replay", timeout=30_000)
        page.evaluate("t => window.driver.seek(t)", 1.0)
        assert page.evaluate("driver.state.gaze") is None and not page.locator("#gaze").is_visible()
        assert "kept no gaze" in page.locator("#note").inner_text()
        assert page.evaluate("driver.state.scenesDrawn") >= 1
    finally:
        ctx.close()
        hmi.stop()
