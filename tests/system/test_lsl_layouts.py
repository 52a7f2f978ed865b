"""Every vendor layout of gaze/lsl/ through ``coop-sim bridge lsl`` to the service's bus: a test
outlet per layout streams the vendor's stream (its name, channel labels, format, units, its way of
saying an eye is lost and its clock), and the service's side checks each sample's point, its
validity (a lost eye leaves the other eye's point; both lost: invalid) and its simulation time (a
tracker clock 2 s off, as the Tobii Apps stamp, corrected). Head-mounted layouts take their panel
from a per-frame surface stream."""

from __future__ import annotations

import math
import time
import uuid
from collections.abc import Callable
from pathlib import Path
from typing import Any

import pytest

from coop_sim.apps import headless
from tests.helpers import REPO, Process, wait_until

pylsl = pytest.importorskip("pylsl")

NAN = math.nan
#: where the gaze is, normalised on the centre panel; the left eye 0.01 left of it, the right 0.01 right
P = (0.4, 0.6)
#: (left, right) eye seen, by sample number: both, left lost, right lost, both lost
STATES = [(True, True), (False, True), (True, False), (False, False)]
#: a tracker's own clock ahead of the LSL clock (the Tobii Apps stamp with it), s
AHEAD_S = 2.0
#: how far a sample's simulation time may be off the time it was pushed at (s): an eighth of AHEAD_S
SIM_TIME_TOLERANCE_S = AHEAD_S / 8
#: the surface stream's homography: the panel fills the middle 80 % of the scene camera's image
H = [1.25, 0.0, -0.125, 0.0, 1.25, -0.125, 0.0, 0.0, 1.0]


def eyes(left: bool, right: bool, lost: float, scale: tuple[float, float] = (1.0, 1.0)) -> list[float]:
    lx, rx, y = P[0] - 0.01, P[0] + 0.01, P[1]
    out = [lx * scale[0], y * scale[1]] if left else [lost, lost]
    return out + ([rx * scale[0], y * scale[1]] if right else [lost, lost])


def scene(x: float, y: float, size: tuple[float, float]) -> tuple[float, float]:
    return (0.1 + 0.8 * x) * size[0], (0.1 + 0.8 * y) * size[1]


def tobii(n: int, left: bool, right: bool, t: float) -> list[float]:
    e = eyes(left, right, NAN)
    return [e[0], e[1], 3.1, e[2], e[3], 3.2]


def stream_engine(n: int, left: bool, right: bool, t: float) -> list[float]:
    return [P[0], P[1]] if left or right else [NAN, NAN]


def eyelink(n: int, left: bool, right: bool, t: float) -> list[float]:
    e = eyes(left, right, 0.0, (1920, 1080))
    return [*e, 800.0, 810.0, 40.0, 40.0, (t + 500.0) * 1000.0, t]  # the tracker's clock in ms, 500 s ahead


def iviewx(n: int, left: bool, right: bool, t: float) -> list[float]:
    return [*eyes(left, right, 0.0, (1920, 1080)), 4.0, 4.0, *[10.0] * 6, 1.0]


def iviewx_legacy(n: int, left: bool, right: bool, t: float) -> list[float]:
    return [*eyes(left, right, 0.0, (1920, 1080)), *[5.0] * 12, 1.0 if left else 0.0, 1.0 if right else 0.0]


def iviewng(n: int, left: bool, right: bool, t: float) -> list[float]:
    x, y = scene(*P, (1280, 960)) if left or right else (0.0, 0.0)
    return [x, y, *[1.0] * 22, float(n), float(n)]


def pupil(size: tuple[float, float], extra: int) -> Callable[[int, bool, bool, float], list[float]]:
    def encode(n: int, left: bool, right: bool, t: float) -> list[float]:
        return [*scene(*P, size), *[t] * extra]  # no validity: a blink is a point like any other

    return encode


def pupil_capture(n: int, left: bool, right: bool, t: float) -> list[float]:
    x, y = scene(*P, (1.0, 1.0))
    return [0.95 if left or right else 0.1, x, 1.0 - y, *[NAN] * 19]


PUPIL_LABELS = ["confidence", "norm_pos_x", "norm_pos_y", *(f"c{i}" for i in range(19))]
SMI_X = ["Screen_X_left", "Screen_Y_left", "Screen_X_right", "Screen_Y_right"]
#: layout -> (shipped file, stream type, channel labels, format, encoder, eye seen means valid (False: no validity), clock ahead s)
LAYOUTS: dict[str, tuple[str, str, list[str], str, Callable[..., list[float]], bool, float]] = {
    "tobii_pro": ("tobii_pro", "Gaze", ["left_x", "left_y", "left_pupil", "right_x", "right_y", "right_pupil"], "float32", tobii, True, AHEAD_S),
    "tobii_pro_fork": ("tobii_pro", "Eyetracker", ["left_x", "left_y", "left_pupil", "right_x", "right_y", "right_pupil"], "float32", tobii, True, AHEAD_S),
    "tobii_stream_engine": ("tobii_stream_engine", "gaze", ["x", "y"], "float32", stream_engine, True, AHEAD_S),
    "pupil_neon": ("pupil_neon", "Gaze", ["x", "y"], "double64", pupil((1600, 1200), 0), False, 0.0),
    "pupil_invisible": ("pupil_invisible", "Gaze", ["x", "y", "pi_timestamp"], "double64", pupil((1088, 1080), 1), False, 0.0),
    "pupil_capture_surface": ("pupil_capture_surface", "Gaze", PUPIL_LABELS, "double64", pupil_capture, True, 0.0),
    "eyelink": ("eyelink", "Gaze", ["leftEyeX", "leftEyeY", "rightEyeX", "rightEyeY", "leftPupilArea", "rightPupilArea",
                                    "pixelsPerDegreeX", "pixelsPerDegreeY", "eyelink_timestamp", "LSL_timestamp"], "double64", eyelink, True, 0.0),
    "smi_iviewx": ("smi_iviewx", "Gaze", [*SMI_X, "Diameter_left", "Diameter_right", *(f"EyePosition_{a}_{e}" for e in ("left", "right") for a in "XYZ"),
                                          "PlaneNumber"], "float32", iviewx, True, 0.0),
    "smi_iviewx_legacy": ("smi_iviewx_legacy", "Gaze", [*SMI_X, *(f"c{i}" for i in range(12)), "Confidence_left", "Confidence_right"],
                          "float32", iviewx_legacy, True, 0.0),
    "smi_iviewng": ("smi_iviewng", "Gaze", ["Screen_X_both", "Screen_Y_both", *(f"c{i}" for i in range(22)), "SceneFrameNumber", "EyeFrameNumber"],
                    "float32", iviewng, True, 0.0),
}  # fmt: skip


def expected(layout: str, left: bool, right: bool) -> tuple[float, float] | None:
    """The point the service should get (normalised on the centre panel), None: invalid."""
    single = LAYOUTS[layout][4] in (stream_engine, iviewng, pupil_capture) or not LAYOUTS[layout][5]
    if not LAYOUTS[layout][5]:
        return P  # no validity in the stream: always a point
    if single:
        return P if left or right else None
    if left and right:
        return P
    if left or right:
        return (P[0] - 0.01 if left else P[0] + 0.01, P[1])
    return None


def mapping_for(tmp_path: Path, layout: str, name: str, surface: str | None) -> Path:
    """The shipped file with its stream chosen by the test's unique source_id (the vendor's name and type kept)."""
    text = (REPO / "gaze" / "lsl" / f"{LAYOUTS[layout][0]}.toml").read_text()
    text = text.replace("[stream]\n", f'[stream]\nsource_id = "{name}"\n', 1)
    if surface is not None:
        text = text.replace('stream = { name = "surface_homography" }', f'stream = {{ source_id = "{surface}" }}')
    if layout == "pupil_capture_surface":  # the test's camera: the panel in the middle 80 %
        text = text.replace(
            "[[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]]", "[[1.25, 0.0, -0.125], [0.0, 1.25, -0.125], [0.0, 0.0, 1.0]]"
        )
    p = tmp_path / f"{layout}.toml"
    p.write_text(text)
    return p


def vendor_name(layout: str) -> str:
    """The stream name the vendor's App gives (the shipped file's, where it names one)."""
    names = {"tobii_pro": "Tobii", "tobii_pro_fork": "Tobii", "tobii_stream_engine": "EyeChip_gaze", "pupil_neon": "pupil_labs_Gaze",
             "pupil_invisible": "pupil_invisible_Gaze", "pupil_capture_surface": "pupil_capture", "eyelink": "EyeLink",
             "smi_iviewx": "iViewX", "smi_iviewx_legacy": "iViewX", "smi_iviewng": "iViewNG-Gaze"}  # fmt: skip
    return names[layout]


def outlet(name: str, stype: str, labels: list[str], fmt: str, source_id: str, rate: float = 60.0) -> Any:
    info = pylsl.StreamInfo(name, stype, len(labels), rate, fmt, source_id)
    channels = info.desc().append_child("channels")
    for label in labels:
        channels.append_child("channel").append_child_value("label", label)
    return pylsl.StreamOutlet(info)


def run_layout(tmp_path: Path, layout: str, exe: str = "coop-sim") -> dict[str, Any]:
    """Stream the layout until 40 samples reached the service; (point, valid, state, sim time error) of each."""
    from coop_sim.human.clocks import ClockMap
    from coop_sim.transport.zenoh_bus import ServiceBus

    shipped, stype, labels, fmt, encode, _, ahead_s = LAYOUTS[layout]
    tag = uuid.uuid4().hex[:8]
    source_id, surface_id = f"{layout}-{tag}", f"surface-{tag}"
    head_mounted = "surface_homography" in (REPO / "gaze" / "lsl" / f"{shipped}.toml").read_text()
    gaze = outlet(vendor_name(layout), stype, labels, fmt, source_id)
    surface = outlet("surface_homography", "Homography", [f"h{i}" for i in range(9)], "double64", surface_id) if head_mounted else None
    port, session = headless.free_port(), f"layout-{layout.replace('_', '-')}"
    bus = ServiceBus(session, port)
    mapping = mapping_for(tmp_path, layout, source_id, surface_id if head_mounted else None)
    proc = Process(exe, "bridge", "lsl", "--session", session, "--port", str(port), "--mapping", str(mapping), log=tmp_path / "bridge.log")
    base = pylsl.local_clock()
    clocks = ClockMap(0.5, log=lambda line: None)
    pushed: dict[int, tuple[float, tuple[bool, bool]]] = {}  # device time us -> (LSL time pushed, state)
    got: list[dict[str, Any]] = []
    n = 0

    def step() -> bool:
        nonlocal n
        now = pylsl.local_clock()
        bus.publish_clock(now - base)  # the simulation clock: the LSL clock less the base
        if surface is not None:
            surface.push_sample(H, now)
        left, right = STATES[n % 4]
        gaze.push_sample(encode(n, left, right, now), now + ahead_s)
        pushed[n] = (now, (left, right))
        n += 1
        for topic, m in bus.drain():
            if topic == "gaze":
                mapped = clocks.to_sim("gaze", m, pylsl.local_clock() - base)
                got.append({**m, "refused": mapped is None, "sim_time_us": mapped and mapped["sim_time_us"]})
        time.sleep(1 / 60)
        return len(got) >= 60

    try:
        assert bus.wait_for_bridge(30), proc.output()
        wait_until(step, 30, f"60 samples of {layout}: {proc.output()}")
    finally:
        proc.stop()
        bus.close()
    return {"got": got, "pushed": pushed, "output": proc.output(), "base": base}


def check(layout: str, run: dict[str, Any]) -> None:
    """Every sample after the first 20 (the clock estimates settled): its point, validity and time."""
    device_ahead_s = 500.0 if layout == "eyelink" else LAYOUTS[layout][6]  # the device's clock, as pushed
    times = sorted((t, s) for t, s in run["pushed"].values())
    for m in run["got"][20:]:
        assert not m["refused"], (layout, m)
        t_push, state = min(times, key=lambda ts: abs(ts[0] + device_ahead_s - m["device_time_us"] * 1e-6))
        assert abs(t_push + device_ahead_s - m["device_time_us"] * 1e-6) < 0.001, (layout, "no sample at its device time", m)
        # its simulation time: within the clock estimates' error, never the 2 s (or 500 s) the device's
        # clock is ahead. The error is the clock messages' least delay, a few ms on an idle machine and
        # 42 ms measured on one with five runnable processes per core: the bound is what a load cannot
        # reach and a missing correction cannot hide under
        assert abs(t_push - run["base"] - m["sim_time_us"] * 1e-6) < SIM_TIME_TOLERANCE_S, (layout, "simulation time off", m)
        want = expected(layout, *state)
        assert m["valid"] == (want is not None), (layout, state, m)
        if want is not None:
            assert m["panel"] == "centre", m
            assert abs(m["x_px"] - want[0] * 1920) < 1.0 and abs(m["y_px"] - want[1] * 1080) < 1.0, (layout, state, want, m)


@pytest.mark.timeout(90)
@pytest.mark.parametrize("layout", sorted(LAYOUTS))
def test_each_vendor_layout_reaches_the_service_with_lost_eyes_invalid_and_its_clock_corrected(tmp_path, layout) -> None:
    run = run_layout(tmp_path, layout)
    check(layout, run)
    assert ", 0 refused (" in run["output"], run["output"]
