"""HMI benchmark: frame rate with 50 vehicles and scene latency (publish -> drawn), headless Chromium.

The benchmark process is the co-simulation side: a real ``ServiceBus`` (Zenoh peer on loopback)
publishing ``coop.scene/1`` messages built by ``coop_sim.scene.scene_message`` at 20 Hz, with 50
perceived vehicles around the ego (some with prediction arrows, one selected). The HMI service runs
as its own process (``coop-sim hmi``); the page runs in Debian's Chromium (software WebGL,
SwiftShader, 1280 x 720). Measured in one run, on the page:

- frames per second (``requestAnimationFrame`` frames rendered per second), with the page's adaptive
  render resolution (its default) and with the resolution fixed at full size (``?render_scale=1``);
- latency: the scene's ``published_unix_ms`` (stamped just before the Zenoh put) to the end of the
  first ``renderer.render`` that drew it (same machine clock).

Targets (issue 7): >= 30 frames per second, latency < 100 ms. Printed as ratios to them.

    python benchmarks/bench_hmi.py [--seconds 10]
"""

from __future__ import annotations

import argparse
import json
import math
import os
import secrets
import statistics
import subprocess
import sys
import threading
import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from pathlib import Path

REPO = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(REPO))

from coop_sim.apps import headless  # noqa: E402
from coop_sim.hmi.scene import scene_message  # noqa: E402
from coop_sim.transport.zenoh_bus import ServiceBus  # noqa: E402
from coop_sim.world.road import Corridor  # noqa: E402

N_VEHICLES = 50
#: The HMI's secret for the pages this benchmark opens (its WebSockets need it).
HMI_TOKEN = secrets.token_urlsafe(24)
HMI_ENV = {**os.environ, "COOP_SIM_HMI_TOKEN": HMI_TOKEN}
RATE_HZ = 20.0
CORRIDOR = Corridor(
    x0_m=0.0, y0_m=0.0, lane_width_m=3.5, main_lanes=3, length_m=100_000.0, has_ramp=False,
    lane_end_s_m={0: 100_000.0, 1: 100_000.0, 2: 100_000.0}, lane_start_s_m={0: 0.0, 1: 0.0, 2: 0.0},
)  # fmt: skip


def synthetic_scene(seq: int, t_s: float) -> bytes:
    """50 vehicles in the view (80 m behind to 300 m ahead) moving relative to the ego."""
    ego_s = 500.0 + 30.0 * t_s
    ego = {"s_m": ego_s, "d_m": 3.5, "yaw_rad": 0.0, "lane": 1, "speed_mps": 30.0, "accel_mps2": -0.5, "length_m": 4.8, "width_m": 1.9,
           "indicator_left": True, "indicator_right": False, "brake_light": True, "behaviour": "left",
           "plan_s_m": [ego_s + 15.0 * k for k in range(1, 17)], "plan_d_m": [3.5 + min(3.5, 0.5 * k) for k in range(1, 17)]}  # fmt: skip
    rows = []
    for i in range(N_VEHICLES):
        lane = i % 3
        rel = -70.0 + (i // 3) * 21.0 + 6.0 * math.sin(0.3 * t_s + i)  # spread over the view
        vtype = "truck" if i % 7 == 0 and lane == 0 else "car" if i % 5 else "van"
        length, width = {"truck": (16.5, 2.55), "van": (5.5, 2.0), "car": (4.5, 1.8)}[vtype]
        rows.append({
            "vehicle_id": f"v{i:02d}", "vtype": vtype, "s_m": ego_s + rel, "d_m": 3.5 * lane, "yaw_rad": 0.0, "length_m": length, "width_m": width,
            "speed_mps": 28.0, "brake_light": i % 4 == 0, "track_confirmed": True, "injected": i == 10,
            "p_change_left": 0.9 if i % 6 == 0 else 0.05, "p_change_right": 0.8 if i % 9 == 4 else 0.0,
        })  # fmt: skip
    msg = scene_message(seq=seq, t_s=t_s, scenario="bench", mode="cooperative", corridor=CORRIDOR, ego=ego, vehicles=rows,
                        bridge_online=True, threshold=0.5)  # fmt: skip
    assert len(msg["vehicles"]) == N_VEHICLES
    return json.dumps(msg).encode()


class Publisher(threading.Thread):
    def __init__(self, bus: ServiceBus, scene: Callable[[int, float], bytes] = synthetic_scene) -> None:
        super().__init__(daemon=True)
        self.bus = bus
        self.scene = scene
        self.stop = threading.Event()
        self.sent = 0

    def run(self) -> None:
        t0 = time.monotonic()
        while not self.stop.is_set():
            t = self.sent / RATE_HZ
            delay = t0 + t - time.monotonic()
            if delay > 0:
                time.sleep(delay)
            self.sent += 1
            self.bus.publish_scene(self.scene(self.sent, t))


def measure(browser, url: str, seconds: float) -> dict:
    page = browser.new_page(viewport={"width": 1280, "height": 720})
    page.goto(url)
    page.wait_for_function("window.hmi && window.hmi.state.scenesDrawn > 0", timeout=20_000)
    page.wait_for_timeout(4000)  # warm-up: shaders compiled, resolution settled
    page.evaluate("hmi.state.latencies_ms.length = 0; hmi.state.serviceLatencies_ms.length = 0")
    start = page.evaluate("[hmi.state.framesRendered, hmi.state.scenesDrawn, performance.now()]")
    fps_samples = []
    for _ in range(int(seconds)):
        page.wait_for_timeout(1000)
        fps_samples.append(page.evaluate("hmi.state.fps"))
    end = page.evaluate("[hmi.state.framesRendered, hmi.state.scenesDrawn, performance.now()]")
    lat = page.evaluate("hmi.state.latencies_ms.slice()")
    service = page.evaluate("hmi.state.serviceLatencies_ms.slice()")
    scale = page.evaluate("hmi.state.renderScale")
    timing = page.evaluate("hmi.state.timing")
    vehicles = page.evaluate("Object.keys(hmi.state.vehicles).length")
    page.close()
    dt = (end[2] - start[2]) / 1000
    return {
        "fps": (end[0] - start[0]) / dt,
        "scenes_per_s": (end[1] - start[1]) / dt,
        "fps_min_1s": min(fps_samples),
        "latencies": lat,
        "service": service,
        "scale": scale,
        "timing": timing,
        "vehicles": vehicles,
    }


@contextmanager
def synthetic_hmi(session: str, scene: Callable[[int, float], bytes] = synthetic_scene) -> Iterator[tuple[int, Publisher]]:
    """A ``coop-sim hmi`` process fed by this process's synthetic scenes (``scene(seq, t_s)``, by
    :class:`Publisher`, started once the HMI's subscriber matches, or after 10 s); yields (HTTP
    port, publisher); stops both."""
    zport, http = headless.free_port(), headless.free_port()
    bus = ServiceBus(session, zport)
    hmi = subprocess.Popen([str(Path(sys.executable).parent / "coop-sim"), "hmi", "--port", str(http), "--session", session,
                            "--zenoh-port", str(zport)], stdout=subprocess.DEVNULL, env=HMI_ENV)  # fmt: skip
    pub = Publisher(bus, scene)
    try:
        headless.wait_http(f"http://127.0.0.1:{http}/api/config")
        deadline = time.monotonic() + 10
        while not bus.scene_pub.matching_status.matching and time.monotonic() < deadline:
            time.sleep(0.05)
        pub.start()
        yield http, pub
    finally:
        pub.stop.set()
        hmi.terminate()
        hmi.wait(timeout=10)
        bus.close()


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--seconds", type=float, default=10.0)
    args = ap.parse_args()
    from playwright.sync_api import sync_playwright

    with synthetic_hmi("bench-hmi") as (http, pub), sync_playwright() as p:
        browser = headless.launch(p)
        adaptive = measure(browser, f"http://127.0.0.1:{http}/?token={HMI_TOKEN}", args.seconds)
        full = measure(browser, f"http://127.0.0.1:{http}/?render_scale=1&token={HMI_TOKEN}", args.seconds)
        browser.close()
    status = f"{pub.sent} scenes published at {RATE_HZ:g} Hz"
    print(f"HMI benchmark: {N_VEHICLES} vehicles per scene, {status}, headless Chromium (SwiftShader) 1280 x 720")
    for name, m in (("adaptive resolution (default)", adaptive), ("full resolution (?render_scale=1)", full)):
        lat = sorted(m["latencies"])
        p95 = lat[int(0.95 * (len(lat) - 1))]
        print(
            f"  {name}: {m['vehicles']} vehicles drawn, render scale {m['scale']:.2f}; "
            f"{m['fps']:.1f} frames/s (worst second {m['fps_min_1s']:.1f}) = {m['fps'] / 30:.2f} x the 30 fps target; "
            f"{m['scenes_per_s']:.1f} scenes drawn/s (building one {m['timing']['scene_ms']:.1f} ms, issuing a frame's draw "
            f"{m['timing']['render_ms']:.1f} ms on the page's thread); publish -> drawn latency median {statistics.median(lat):.1f} ms, "
            f"p95 {p95:.1f} ms, max {lat[-1]:.1f} ms (n = {len(lat)}) = p95 {p95 / 100:.2f} x the 100 ms target "
            f"(of which publish -> HMI service: median {statistics.median(m['service']):.1f} ms)"
        )
    return 0


if __name__ == "__main__":
    sys.exit(main())
