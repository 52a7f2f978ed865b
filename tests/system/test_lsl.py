"""The LSL bridge as its own process (``coop-sim bridge lsl``): a synthetic LSL outlet on loopback,
in each shipped layout (gaze/lsl/*.toml: coop-sim's own, Tobii Pro's LSL App, Pupil Capture's LSL
relay through a surface homography, Gazepoint's relay, a monitor with x/y only), plays a gaze track
onto the sports car of s2; through the bridge and Zenoh the live service selects it. The press comes
from a bridge of the test, or from an LSL marker stream through a second bridge (a button box).
Clocks: a tracker whose own clock is 100 s ahead (a device_time channel) is corrected; a stream
stamped 100 s off with no correction is refused by the service with a clear reason."""

from __future__ import annotations

import bisect
import math
import threading
import time
import uuid
from collections.abc import Callable
from pathlib import Path
from typing import Any

import pytest

from coop_sim.apps import headless
from coop_sim.human.display import Display
from coop_sim.human.session import read_session
from tests.helpers import REPO, Process, wait_until

pylsl = pytest.importorskip("pylsl")

NAN = math.nan
PANELS = [p.name for p in Display().panels]
RECORDED = read_session(REPO / "gaze" / "s2_sports_car.gaze.jsonl").messages
TRACK = [m for t, m in RECORDED if t == "gaze"]
#: The recording's press (device time = simulation time)
PRESS_S = next(m["device_time_us"] for t, m in RECORDED if t == "button") * 1e-6
#: The Pupil Capture relay's 22 channels (labstreaminglayer/App-PupilLabs, gaze_scene_camera.py)
PUPIL_LABELS = [
    "confidence", "norm_pos_x", "norm_pos_y", *(f"gaze_point_3d_{a}" for a in "xyz"),
    *(f"eye_center{e}_3d_{a}" for e in "01" for a in "xyz"), *(f"gaze_normal{e}_{a}" for e in "01" for a in "xyz"),
    "diameter0_2d", "diameter1_2d", "diameter0_3d", "diameter1_3d",
]  # fmt: skip
#: the test's surface: the panel fills the middle 80 % of the scene camera's image
SURFACE = "homography = [[1.25, 0.0, -0.125], [0.0, 1.25, -0.125], [0.0, 0.0, 1.0]]"


def on_centre(panel: str, valid: bool) -> bool:
    return valid and panel == "centre"  # one monitor: the centre panel (where the car is at the press)


#: The drives' pace, x real time: a quarter, so that a loaded machine's delays (a sample pushed or
#: taken in 0.4 s late) are 0.1 s of simulation time, and the bridges map their clock at a rate not 1.
SPEED = 0.25

#: the coop_sim layout's tracker clock: 100 s ahead of the LSL clock
AHEAD_S = 100.0


def coop_sim(panel: str, x: float, y: float, valid: bool, n: int, stamp: float = 0.0) -> list[float]:
    return [PANELS.index(panel), x, y, 1.0 if valid else 0.0, 0.95, stamp + AHEAD_S]


def tobii_pro(panel: str, x: float, y: float, valid: bool, n: int, stamp: float = 0.0) -> list[float]:
    if not on_centre(panel, valid):
        return [NAN] * 6
    left = [NAN, NAN] if n % 3 == 0 else [x - 0.004, y]  # every third sample the left eye is lost: the right one alone
    return [*left, 3.1, x + 0.004, y, 3.2]


def pupil_capture(panel: str, x: float, y: float, valid: bool, n: int, stamp: float = 0.0) -> list[float]:
    conf = 0.95 if on_centre(panel, valid) else 0.1
    return [conf, 0.1 + 0.8 * x, 1.0 - (0.1 + 0.8 * y), *[NAN] * 19]  # the camera's image, origin bottom left


def gazepoint(panel: str, x: float, y: float, valid: bool, n: int, stamp: float = 0.0) -> list[float]:
    return [x, y, 0.0, 0.0, float(n), 1.0 if on_centre(panel, valid) else 0.0]


def monitor_xy(panel: str, x: float, y: float, valid: bool, n: int, stamp: float = 0.0) -> list[float]:
    return [x * 1920, y * 1080] if on_centre(panel, valid) else [NAN, NAN]


#: layout -> (shipped file, channel format, labels (None: none described), encoder, edits of the file)
LAYOUTS: dict[str, tuple[str, str, list[str] | None, Callable[..., list[float]], dict[str, str]]] = {
    "coop_sim": ("coop_sim", "float32", None, coop_sim, {"# device_time = 5": "device_time = 5"}),
    "tobii_pro": ("tobii_pro", "float32", ["left_x", "left_y", "left_pupil", "right_x", "right_y", "right_pupil"], tobii_pro, {}),
    "pupil_capture": ("pupil_capture_surface", "double64", PUPIL_LABELS, pupil_capture, {"homography = [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]]": SURFACE}),
    "gazepoint": ("gazepoint", "float32", ["FPOGX", "FPOGY", "FPOGS", "FPOGD", "FPOGID", "FPOGV"], gazepoint, {}),
    "monitor_xy": ("monitor_xy", "float32", None, monitor_xy, {}),
}  # fmt: skip


def named(tmp_path: Path, shipped: str, name: str, edits: dict[str, str]) -> Path:
    """A copy of a shipped mapping that resolves its stream by ``name`` (unique to the test)."""
    text = (REPO / "gaze" / "lsl" / f"{shipped}.toml").read_text()
    for old, new in edits.items():
        assert old in text, (shipped, old)
        text = text.replace(old, new)
    lines = [ln for ln in text.splitlines() if not ln.startswith(("name = ", "type = "))]  # every property given must match
    table = "[buttons]" if "[buttons]" in lines else "[stream]"
    lines.insert(lines.index(table) + 1, f'name = "{name}"')
    p = tmp_path / f"{shipped}-{name}.toml"
    p.write_text("\n".join(lines) + "\n")
    return p


def outlet(name: str, stype: str, labels: list[str] | None, count: int, fmt: str, rate: float = 60.0) -> Any:
    info = pylsl.StreamInfo(name, stype, count, rate, fmt, f"coop-test-{name}")
    if labels:
        channels = info.desc().append_child("channels")
        for label in labels:
            channels.append_child("channel").append_child_value("label", label)
    return pylsl.StreamOutlet(info)


def bridge(tmp_path: Path, mapping: Path, session: str, port: int, name: str = "lsl", exe: str = "coop-sim") -> Process:
    return Process(exe, "bridge", "lsl", "--session", session, "--port", str(port), "--mapping", str(mapping), "--name", name,
                   log=tmp_path / f"{name}.log")  # fmt: skip


def drive(tmp_path: Path, layout: str, *, marker_press: bool, exe: str = "coop-sim") -> dict[str, Any]:
    """Four seconds of s2 at :data:`SPEED` x real time with the layout's outlet playing the recorded
    track; the press at the recording's time from the test's bridge or from a marker outlet. The
    bridges are ``exe bridge lsl`` (another venv's coop-sim: an installed wheel's), and map the LSL
    clock to the simulation's at that rate."""
    from coop_sim.apps.serve import WallClockPacer
    from coop_sim.cosim.runs import run_mode
    from coop_sim.human.clocks import ClockMap
    from coop_sim.human.sources import BusSource
    from coop_sim.scenario import loader
    from coop_sim.transport.zenoh_bus import BridgeBus, ServiceBus

    shipped, fmt, labels, encode, edits = LAYOUTS[layout]
    port, session, tag = headless.free_port(), f"lsl-{layout}", uuid.uuid4().hex[:8]
    gaze_name, marker_name = f"{layout}-{tag}", f"buttons-{tag}"
    out = outlet(gaze_name, "Gaze", labels, len(encode("centre", 0.5, 0.5, True, 1)), fmt)
    markers = outlet(marker_name, "Markers", None, 1, "string", pylsl.IRREGULAR_RATE) if marker_press else None
    bus = ServiceBus(session, port)
    procs = [bridge(tmp_path, named(tmp_path, shipped, gaze_name, edits), session, port, exe=exe)]
    if marker_press:
        procs.append(bridge(tmp_path, named(tmp_path, "button_box", marker_name, {}), session, port, name="buttons", exe=exe))
    sim: dict[str, Any] = {"t": 0.0, "done": False}
    log: list[str] = []

    class Clock:  # the test's view of the simulation time (the outlet plays the track by it)
        def on_start(self, *a): ...
        def on_end(self, *a): ...
        def on_event(self, *a): ...
        def on_step(self, snapshot, *a):
            sim["t"] = snapshot.t_s

    pushed: list[tuple[int, dict[str, Any]]] = []  # (device time us, the track's sample), in order

    def play() -> None:
        buttons = None if marker_press else BridgeBus(session, port, "test-button")
        pressed, n = False, 0
        try:
            while not sim["done"]:
                t_us = sim["t"] * 1e6
                m = max((g for g in TRACK if g["device_time_us"] <= t_us), key=lambda g: g["device_time_us"], default=TRACK[0])
                stamp = pylsl.local_clock()
                out.push_sample(encode(m["panel"], m["x_px"] / 1920, m["y_px"] / 1080, m["valid"], n, stamp), stamp)
                pushed.append((round((stamp + (AHEAD_S if layout == "coop_sim" else 0.0)) * 1e6), m))
                n += 1
                if markers is not None and n == 20:
                    markers.push_sample(["release"])  # not a press
                if not pressed and sim["t"] >= PRESS_S:  # the press of the recording
                    if markers is not None:
                        markers.push_sample(["press"])
                    else:
                        buttons.publish("button", {"schema": "coop.button/1", "seq": 0, "device_time_us": round(sim["t"] * 1e6)})  # type: ignore[union-attr]
                    pressed = True
                time.sleep(1 / 60)
        finally:
            if buttons is not None:
                buttons.close()

    try:
        want = {"lsl", "buttons"} if marker_press else {"lsl"}
        wait_until(
            lambda: want <= set(bus.bridge_names()) and bus.bridge_listening(), 30, f"the bridges {want}: {[p.output() for p in procs]}"
        )
        clocks = ClockMap(0.5, log=log.append)
        source = BusSource(bus, lockstep=False, clocks=clocks, record=True)
        player = threading.Thread(target=play, daemon=True)
        player.start()
        sc = loader.load("s2_sports_car", overrides=["duration_s=4"])
        result = run_mode(sc, "cooperative", source=source, observers=(WallClockPacer(SPEED), Clock()))
        sim["done"] = True
        player.join(5)
    finally:
        for p in procs:
            p.stop()
        bus.close()
    ev = result.recorder.events
    picked = [v for k, v in zip(ev["kind"], ev["vehicle_id"], strict=True) if k == "selection"]
    received = [m for topic, m in source.take_recording() if topic == "gaze" and m["recorded_source"] == "lsl"]
    return {"picked": picked, "kinds": ev["kind"], "clocks": clocks, "log": log, "outputs": [p.output() for p in procs],
            "pushed": pushed, "received": received, "one_monitor": layout != "coop_sim"}  # fmt: skip


def check_points(got: dict[str, Any]) -> int:
    """Every gaze sample the service took in is the track's sample pushed at its device time, on
    its panel and pixel (within 8 px: Tobii's two eyes are 0.004 apart): returns how many."""
    times = [t for t, _ in got["pushed"]]
    for m in got["received"]:
        i = bisect.bisect_left(times, m["recorded_device_time_us"])
        near = min((j for j in (i - 1, i) if 0 <= j < len(times)), key=lambda j: abs(times[j] - m["recorded_device_time_us"]))
        assert abs(times[near] - m["recorded_device_time_us"]) < 2000, ("no pushed sample at its device time", m)
        want = got["pushed"][near][1]
        valid = want["valid"] and (want["panel"] == "centre" or not got["one_monitor"])
        assert m["valid"] == valid, (m, want)
        if valid:
            assert m["panel"] == want["panel"] and abs(m["x_px"] - want["x_px"]) <= 8 and abs(m["y_px"] - want["y_px"]) <= 8, (m, want)
    return len(got["received"])


@pytest.mark.parametrize("layout", sorted(LAYOUTS))
def test_each_layout_s_gaze_track_selects_the_sports_car(tmp_path, layout) -> None:
    got = drive(tmp_path, layout, marker_press=False)
    assert got["picked"] == ["sports_car"], got
    assert check_points(got) > 50
    assert "injection" in got["kinds"]
    # nothing refused for its clock: in the coop_sim layout, a tracker's own clock 100 s ahead corrected
    assert got["clocks"].mapped > 50 and not got["clocks"].refused, got["log"]


def test_a_marker_stream_press_selects_the_sports_car(tmp_path) -> None:
    got = drive(tmp_path, "tobii_pro", marker_press=True)
    assert got["picked"] == ["sports_car"], got
    assert "and 1 presses published" in got["outputs"][1], got["outputs"][1]  # the "release" marker was no press


def test_a_stream_stamped_100_s_off_is_refused_by_the_bridge_with_the_fix(tmp_path) -> None:
    """A tracker that stamps with its own clock as if it were LSL's (the Tobii Apps): the bridge
    refuses and counts its samples with the line that says which ``[time]`` to set, instead of
    publishing what the service would refuse (the bridge said "0 refused" while the service refused
    every sample)."""
    from coop_sim.transport.zenoh_bus import ServiceBus

    port, session, name = headless.free_port(), "lsl-off", f"tracker-unsynced-{uuid.uuid4().hex[:8]}"
    out = outlet(name, "Gaze", None, 5, "float32")
    bus = ServiceBus(session, port)
    proc = bridge(tmp_path, named(tmp_path, "coop_sim", name, {}), session, port)
    got: list[Any] = []
    try:
        assert bus.wait_for_bridge(30), proc.output()
        t0 = time.monotonic()

        def step() -> bool:
            bus.publish_clock(time.monotonic() - t0)
            out.push_sample([1, 0.5, 0.5, 1.0, 0.9], pylsl.local_clock() + 100.0)  # stamped with a clock 100 s ahead
            got.extend(bus.drain())
            time.sleep(0.02)
            return "refused a sample (1 so far)" in proc.output()

        wait_until(step, 30, f"the bridge's refusal: {proc.output()}")
        for _ in range(20):
            step()
    finally:
        proc.stop()
        bus.close()
    assert not [m for t, m in got if t == "gaze"], "a sample 100 s off must not be published"
    output = proc.output()
    assert "+100.0" in output or "+99.9" in output, output
    assert 'set [time] stamps = "estimated"' in output and "off the simulation clock)" in output, output
    assert ", 0 refused" not in output, output


def test_samples_stamped_nan_or_infinite_are_refused_and_counted_and_the_bridge_goes_on(tmp_path) -> None:
    """Time stamps of NaN and +-inf on a gaze and a marker stream, NaN and +-inf in the tracker's
    ``device_time`` channel: each refused and counted in the summary line, and the samples after
    them still published (the bridge died of the first NaN with rc 2, of an infinity with a traceback)."""
    from coop_sim.transport.zenoh_bus import ServiceBus

    port, session, tag = headless.free_port(), "lsl-nan", uuid.uuid4().hex[:8]
    gaze_name, marker_name = f"tracker-nan-{tag}", f"buttons-nan-{tag}"
    text = (REPO / "gaze" / "lsl" / "coop_sim.toml").read_text().replace("# device_time = 5", "device_time = 5")
    text = text.replace("[stream]\n", f'[stream]\nname = "{gaze_name}"\n', 1)
    mapping = tmp_path / "nan.toml"
    mapping.write_text(text + f'\n[buttons]\nname = "{marker_name}"\npress = ["press"]\n')
    gaze = outlet(gaze_name, "Gaze", None, 6, "double64")
    markers = outlet(marker_name, "Markers", None, 1, "string", pylsl.IRREGULAR_RATE)
    bus = ServiceBus(session, port)
    proc = bridge(tmp_path, mapping, session, port)
    got: dict[str, int] = {"gaze": 0, "button": 0}

    def sample(device_time: float) -> list[float]:
        return [1, 0.5, 0.5, 1.0, 0.9, device_time]

    def delivered(topic: str, n: int) -> Callable[[], bool]:
        def check() -> bool:  # the simulation clock keeps coming; one more good sample each time
            bus.publish_clock(time.monotonic())
            now = pylsl.local_clock()
            gaze.push_sample(sample(now), now) if topic == "gaze" else markers.push_sample(["press"], now)
            for t, _ in bus.drain():
                got[t] += 1
            time.sleep(0.02)
            return got[topic] >= n

        return check

    try:
        assert bus.wait_for_bridge(30), proc.output()
        wait_until(delivered("gaze", 1), 30, f"a first gaze sample: {proc.output()}")
        wait_until(delivered("button", 1), 30, f"a first press: {proc.output()}")
        now = pylsl.local_clock()
        for stamp in (NAN, math.inf, -math.inf):
            gaze.push_sample(sample(now), stamp)
            markers.push_sample(["press"], stamp)
        for device_time in (NAN, math.inf, -math.inf):
            gaze.push_sample(sample(device_time), now)
        before = dict(got)
        wait_until(delivered("gaze", before["gaze"] + 3), 30, f"gaze samples after the bad ones: {proc.output()}")
        wait_until(delivered("button", before["button"] + 3), 30, f"presses after the bad ones: {proc.output()}")
        assert proc.proc.poll() is None, proc.output()
    finally:
        code = proc.stop()
        bus.close()
    out = proc.output()
    assert code == 0 and "Traceback" not in out, out
    assert "refused a sample of stream" in out and "its time stamp is nan, not a time in seconds" in out, out
    assert "(9 not stamped with a finite time," in out, out
