"""Driver station benchmark: key press in the page -> injection applied in the controller, and the
world view's frame rate at full resolution with 50 and 100 vehicles against today's view
(headless Chromium, software WebGL).

1. Press latency, through the real processes: ``coop-sim serve`` (the live service, wall-clock
   pace, a 0.1 s controller tick), ``coop-sim hmi --pointer-gaze`` and the driver view (/driver,
   the paper's three panels) in Chromium. The pointer is put on a vehicle in another lane (as the
   person's gaze), then the space key goes down; the press travels page -> WebSocket -> HMI service
   -> Zenoh -> the service, which takes it in at its next tick, selects, injects and plans that
   tick with it, and publishes the press feedback. Latency: the keydown event's time on the page's
   clock (``performance.timeOrigin + event.timeStamp``) to the feedback's ``published_unix_ms``
   (the service's wall clock when its human stage handled the press; the injection is in the plan
   of that same tick), both on this machine's clock. Targets (issue 13): median <= one controller
   tick + 20 ms, p95 <= two ticks.
2. Frame rate: the driver view drawing 50 and 100 vehicles of every type (synthetic 20 Hz scenes,
   some braking and indicating) at full resolution: one panel at 1920 x 1080 (``?panel=1``, one
   browser window per physical panel, as a study runs it) and all three panels in one 5760 x 1080
   canvas; the driver's world and today's boxes (``?world=plain``) in the same page, switched in
   alternating windows so both see the same load, printed as a ratio (issue 34: at least 0.7),
   with each frame's draw calls, triangles and fragments (those that pass the depth test, counted
   by drawing the frame additively: the pixel work, the same on a loaded machine as on an idle
   one; software WebGL: SwiftShader on the CPU).

    python benchmarks/bench_driver.py [--presses 30] [--seconds 8] [--vehicles 50,100]
"""

from __future__ import annotations

import argparse
import json
import math
import statistics
import subprocess
import sys
import tempfile
from collections.abc import Callable
from pathlib import Path

REPO = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(REPO))
sys.path.insert(0, str(REPO / "benchmarks"))

from bench_hmi import CORRIDOR, HMI_ENV, HMI_TOKEN, synthetic_hmi  # noqa: E402

from coop_sim.apps import headless  # noqa: E402
from coop_sim.hmi.scene import scene_message  # noqa: E402
from coop_sim.human.display import load_display  # noqa: E402
from coop_sim.scenario import loader  # noqa: E402

COOP_SIM = str(Path(sys.executable).parent / "coop-sim")
SCENARIO = "s2_sports_car"


def wait_for(page, expression: str, seconds: float, what: str) -> None:
    try:
        page.wait_for_function(expression, timeout=seconds * 1000)
    except Exception as exc:
        raise SystemExit(f"bench_driver: timed out waiting for {what}") from exc


def aim_at_a_vehicle(page, model) -> str | None:
    """Put the pointer on a vehicle in another lane than the ego's; its id (None: none in view)."""
    st = page.evaluate("({ego: window.driver.state.ego, shown: window.driver.state.shown})")
    ego = st["ego"]
    if ego is None:
        return None
    for car in sorted(st["shown"], key=lambda v: abs(v["s_m"] - ego["s_m"])):
        if abs(car["d_m"] - ego["d_m"]) < 2.0 or not 8.0 < car["s_m"] - ego["s_m"] < 120.0:
            continue
        hit = model.project((car["s_m"], car["d_m"], 0.75), ego["s_m"], ego["d_m"], ego["yaw_rad"])
        where = page.evaluate("([p, x, y]) => window.driver.pagePixel(p, x, y)", list(hit)) if hit else None
        if where is not None:
            page.mouse.move(where["x"], where["y"])
            return str(car["id"])
    return None


def press_latency(browser, presses: int, tick_s: float, work: Path) -> dict:
    zport, http, session = headless.free_port(), headless.free_port(), "bench-driver"
    duration_s = 40.0 + 1.2 * presses
    logs = [open(work / "serve.log", "w"), open(work / "hmi.log", "w")]  # noqa: SIM115
    serve = subprocess.Popen([COOP_SIM, "serve", SCENARIO, "--session", session, "--zenoh-port", str(zport), "--out", str(work / "live"),
                              "--wait", "60", "--set", f"duration_s={duration_s:g}"], stdout=logs[0], stderr=subprocess.STDOUT)  # fmt: skip
    hmi = subprocess.Popen([COOP_SIM, "hmi", "--port", str(http), "--session", session, "--zenoh-port", str(zport), "--pointer-gaze"],
                           stdout=logs[1], stderr=subprocess.STDOUT, env=HMI_ENV)  # fmt: skip
    model = load_display("paper3")
    latencies_ms: list[float] = []
    reasons: dict[str, int] = {}
    missed = 0
    try:
        headless.wait_http(f"http://127.0.0.1:{http}/api/config")
        page = browser.new_page(viewport={"width": 1536, "height": 288})
        page.goto(f"http://127.0.0.1:{http}/driver?token={HMI_TOKEN}")
        wait_for(page, "window.driver && window.driver.state.ready && window.driver.state.t_s !== null", 90, "the first scene on /driver")
        page.wait_for_timeout(1500)  # the page's clock measured against the service's (ping-pong)
        for i in range(presses):
            if aim_at_a_vehicle(page, model) is None:
                page.wait_for_timeout(300)
                continue
            page.wait_for_timeout(250)  # gaze samples on the vehicle before the press
            before = page.evaluate("window.driver.state.feedback.length")
            page.keyboard.press("Space")
            try:
                page.wait_for_function(f"window.driver.state.feedback.length > {before}", timeout=3000)
            except Exception:
                missed += 1
                continue
            pressed_us = page.evaluate("window.driver.state.presses.at(-1).device_time_us")
            fb = page.evaluate("window.driver.state.feedback.at(-1)")
            latencies_ms.append(fb["published_unix_ms"] - pressed_us / 1000)
            reasons[fb["reason"]] = reasons.get(fb["reason"], 0) + 1
            print(f"  press {i + 1}/{presses}: {latencies_ms[-1]:.1f} ms ({fb['reason']})", file=sys.stderr, flush=True)
            page.wait_for_timeout(400)
        page.close()
    finally:
        hmi.terminate()
        serve.terminate()
        for proc in (hmi, serve):
            proc.wait(timeout=30)
        for f in logs:
            f.close()
    if not latencies_ms:
        raise SystemExit(f"bench_driver: no press got feedback ({missed} missed); see {work}/serve.log and hmi.log")
    return {"latencies_ms": latencies_ms, "reasons": reasons, "missed": missed}


VTYPES = (
    ("car", 4.5, 1.8),
    ("car", 4.5, 1.8),
    ("van", 5.5, 2.0),
    ("sports_car", 4.4, 1.9),
    ("truck", 16.5, 2.55),
    ("car", 4.5, 1.8),
    ("bus", 12.0, 2.55),
)


def mixed_scene(n: int) -> Callable[[int, float], bytes]:
    """Synthetic 20 Hz scenes of ``n`` vehicles of every type (80 m behind to 300 m ahead of the
    ego), moving relative to it, some braking and some indicating."""

    def scene(seq: int, t_s: float) -> bytes:
        ego_s = 500.0 + 30.0 * t_s
        ego = {"s_m": ego_s, "d_m": 3.5, "yaw_rad": 0.0, "lane": 1, "speed_mps": 30.0, "accel_mps2": -0.5, "length_m": 4.8, "width_m": 1.9,
               "indicator_left": True, "indicator_right": False, "brake_light": True, "behaviour": "left",
               "plan_s_m": [ego_s + 15.0 * k for k in range(1, 17)], "plan_d_m": [3.5 + min(3.5, 0.5 * k) for k in range(1, 17)]}  # fmt: skip
        rows, gap = [], 370.0 / -(-n // 3)
        for i in range(n):
            lane = i % 3
            vtype, length, width = VTYPES[i % len(VTYPES)] if lane == 0 or i % len(VTYPES) not in (4, 6) else VTYPES[0]
            rows.append({
                "vehicle_id": f"v{i:03d}", "vtype": vtype, "s_m": ego_s - 70.0 + (i // 3) * gap + 2.0 * math.sin(0.3 * t_s + i), "d_m": 3.5 * lane,
                "yaw_rad": 0.0, "length_m": length, "width_m": width, "speed_mps": 28.0, "brake_light": i % 4 == 0,
                "indicator_left": i % 6 == 0, "indicator_right": i % 9 == 4, "track_confirmed": True, "injected": i == 10,
                "p_change_left": 0.9 if i % 6 == 0 else 0.05, "p_change_right": 0.8 if i % 9 == 4 else 0.0,
            })  # fmt: skip
        msg = scene_message(seq=seq, t_s=t_s, scenario="bench", mode="cooperative", corridor=CORRIDOR, ego=ego, vehicles=rows,
                            bridge_online=True, threshold=0.5)  # fmt: skip
        return json.dumps(msg).encode()

    return scene


#: the views compared in one run: today's (boxes, ?world=plain) and the driver's world
VIEWS = ("plain", "world")
LAYOUTS = (("one panel 1920 x 1080 (?panel=1)", "panel=1", (1920, 1080)), ("three panels 5760 x 1080 (one canvas)", "", (5760, 1080)))
ROUNDS = 3


def frame_rate(browser, seconds: float, counts: tuple[int, ...]) -> list[dict]:
    """Frames/s of each view, layout and vehicle count: one page per layout and count, the views
    switched in it (``window.driver.world``) in ROUNDS alternating windows of ``seconds / ROUNDS``
    each, so both see the same machine load; a view's rate is its frames over its windows' time."""
    out = []
    frames = "[window.driver.state.framesRendered, window.driver.state.scenesDrawn, performance.now()]"
    for n in counts:
        with synthetic_hmi(f"bench-driver-fps-{n}", mixed_scene(n)) as (http, _):
            for layout, query, viewport in LAYOUTS:
                ctx = browser.new_context(viewport={"width": viewport[0], "height": viewport[1]}, device_scale_factor=1)
                page = ctx.new_page()
                page.goto(f"http://127.0.0.1:{http}/driver?{'&'.join(x for x in (query, 'render_scale=1', f'token={HMI_TOKEN}') if x)}")
                wait_for(page, "window.driver && window.driver.state.scenesDrawn > 0", 30, "scenes on /driver")
                for view in VIEWS:  # warm-up: each view's shaders compiled
                    page.evaluate("v => window.driver.world(v)", view)
                    page.wait_for_timeout(2000)
                sums = {v: [0.0, 0.0, 0.0] for v in VIEWS}
                for _ in range(ROUNDS):
                    for view in VIEWS:
                        page.evaluate("v => window.driver.world(v)", view)
                        page.wait_for_timeout(500)
                        a = page.evaluate(frames)
                        page.wait_for_timeout(seconds * 1000 / ROUNDS)
                        b = page.evaluate(frames)
                        for k in range(3):
                            sums[view][k] += b[k] - a[k]
                drawn = page.evaluate("window.driver.state.shown.length")
                for view in VIEWS:
                    page.evaluate("v => window.driver.world(v)", view)
                    page.wait_for_timeout(300)
                    work = page.evaluate("window.driver.frameWork()")
                    work["fragments"] = page.evaluate("window.driver.frameFragments()")["fragments"]
                    f, sc, ms = sums[view]
                    out.append(
                        {"n": n, "layout": layout, "view": view, "fps": f / (ms / 1000), "scenes": sc / (ms / 1000), "drawn": drawn, **work}
                    )
                ctx.close()
    return out


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--presses", type=int, default=30, help="presses to time (0: none, the frame rates only)")
    ap.add_argument("--seconds", type=float, default=8.0, help="seconds of frames per view, layout and count")
    ap.add_argument("--vehicles", default="50,100", help="vehicle counts of the frame-rate scenes")
    args = ap.parse_args()
    from playwright.sync_api import sync_playwright

    tick_s = loader.load(SCENARIO).controller_period_s
    counts = tuple(int(x) for x in args.vehicles.split(","))
    with tempfile.TemporaryDirectory(prefix="bench-driver-") as tmp, sync_playwright() as p:
        browser = headless.launch(p)
        lat = press_latency(browser, args.presses, tick_s, Path(tmp)) if args.presses > 0 else None
        fps = frame_rate(browser, args.seconds, counts)
        browser.close()
    tick_ms = tick_s * 1e3
    print(f"Driver station benchmark ({SCENARIO} live, controller tick {tick_ms:g} ms; headless Chromium, SwiftShader)")
    if lat is not None:
        ms = sorted(lat["latencies_ms"])
        med, p95 = statistics.median(ms), ms[int(0.95 * (len(ms) - 1))]
        print(
            f"  key press -> injection applied: median {med:.1f} ms = {med / (tick_ms + 20):.2f} x the target (one tick + 20 ms), "
            f"p95 {p95:.1f} ms = {p95 / (2 * tick_ms):.2f} x the target (two ticks), min {ms[0]:.1f}, max {ms[-1]:.1f} ms "
            f"(n = {len(ms)}, {lat['missed']} without feedback; outcomes {lat['reasons']})"
        )
    print("  world view, frames/s (full resolution; today's view is ?world=plain, measured in this run; target: world >= 0.7 x plain)")
    for n in counts:
        for layout, _, _ in LAYOUTS:
            got = {r["view"]: r for r in fps if r["n"] == n and r["layout"] == layout}
            plain, world = got["plain"], got["world"]
            print(
                f"    {n} vehicles, {layout}: world {world['fps']:.1f}, plain {plain['fps']:.1f} = {world['fps'] / plain['fps']:.2f} x "
                f"({world['drawn']} vehicles in view; {world['scenes']:.1f} and {plain['scenes']:.1f} scenes drawn/s; a frame "
                f"{world['calls']} and {plain['calls']} draw calls, {world['triangles']} and {plain['triangles']} triangles, "
                f"{world['fragments'] / 1e6:.2f} and {plain['fragments'] / 1e6:.2f} million fragments, plain / world {plain['fragments'] / world['fragments']:.2f})"
            )
    return 0


if __name__ == "__main__":
    sys.exit(main())
