"""Screenshots of the HMI for the paper's three scenarios (``make screenshots`` -> ``docs/hmi/``).

Each scenario's nominal cooperative run is simulated, replayed by the HMI service (its own process,
``coop-sim hmi --replay``) and photographed in headless Chromium: the GUI at the moment that shows
the most layers (after the driver's press, a vehicle with a prediction arrow, and the ego's
indicator lit), and with ``--driver`` the driver view from the driver's seat (the paper's three
panels) at the moment the driver decides: the step of the press (``driver_<scenario>.png``).

    python -m coop_sim.apps.screenshots --out docs/hmi [--scenarios s1_truck_overtake,...] [--driver]
"""

from __future__ import annotations

import argparse
import math
import subprocess
import sys
import tempfile
from pathlib import Path
from typing import Any

from coop_sim.apps import headless
from coop_sim.cosim.runs import run_mode
from coop_sim.hmi.replay import load_replay
from coop_sim.results.run_files import write_result
from coop_sim.scenario import loader as scenario

BLINK_PERIOD_S = 0.6  # as in services/hmi/js/state.js


def moment(replay: dict[str, Any]) -> float:
    """The time to show: after the press, a vehicle with a prediction arrow 10-45 m ahead of the
    ego (preferably while the ego's indicator is lit), else when a predicted vehicle ahead is
    nearest, else a second after the press."""
    pressed = [f["t_s"] for f in replay["feedback"]]
    after = pressed[0] if pressed else 0.0
    frames = [f for f in replay["frames"] if f["t_s"] >= after + 0.5]

    def near(f: dict[str, Any]) -> bool:
        return any(v["predicted"] and 10.0 <= v["s_m"] - f["ego"]["s_m"] <= 45.0 for v in f["vehicles"])

    def lit(f: dict[str, Any]) -> bool:
        on = f["ego"]["indicator_left"] or f["ego"]["indicator_right"]
        return bool(on) and math.floor(f["t_s"] / BLINK_PERIOD_S + 1e-6) % 2 == 0

    for choice in ([f for f in frames if near(f) and lit(f)], [f for f in frames if near(f)]):
        if choice:
            return float(choice[0]["t_s"])
    ahead = [
        (v["s_m"] - f["ego"]["s_m"], f["t_s"])
        for f in frames
        for v in f["vehicles"]
        if v["predicted"] and v["s_m"] - f["ego"]["s_m"] >= 10.0
    ]
    return float(min(ahead)[1]) if ahead else after + 1.0


def shoot(run_dir: Path, t_s: float, out: Path, browser: Any) -> None:
    port = headless.free_port()
    exe = Path(sys.executable).parent / "coop-sim"
    proc = subprocess.Popen([str(exe), "hmi", "--replay", str(run_dir), "--port", str(port)], stdout=subprocess.DEVNULL)
    try:
        url = f"http://127.0.0.1:{port}/"
        headless.wait_http(url + "api/config")
        page = browser.new_page(viewport={"width": 1280, "height": 720})
        page.goto(f"{url}?render_scale=1")
        page.wait_for_function("window.hmi && window.hmi.state.ready && window.hmi.state.scenesDrawn > 0", timeout=20_000)
        page.evaluate("t => window.hmi.seek(t)", t_s)
        page.wait_for_function("t => Math.abs(window.hmi.state.t_s - t) < 0.051", arg=t_s)
        page.wait_for_timeout(400)
        page.screenshot(path=str(out))
        page.close()
    finally:
        proc.terminate()
        proc.wait(timeout=10)


#: the driver view's shots: paper3's three 16:9 panels side by side
DRIVER_VIEWPORT = {"width": 2880, "height": 540}


def decision(replay: dict[str, Any]) -> float:
    """The time the driver decides: the step of the first press (its feedback), else 4 s in."""
    pressed = [f["t_s"] for f in replay["feedback"]]
    return float(pressed[0]) if pressed else 4.0


def shoot_driver(run_dir: Path, t_s: float, out: Path, browser: Any) -> None:
    port = headless.free_port()
    exe = Path(sys.executable).parent / "coop-sim"
    proc = subprocess.Popen([str(exe), "hmi", "--replay", str(run_dir), "--port", str(port)], stdout=subprocess.DEVNULL)
    try:
        url = f"http://127.0.0.1:{port}/"
        headless.wait_http(url + "api/config")
        page = browser.new_page(viewport=DRIVER_VIEWPORT)
        page.goto(f"{url}driver?render_scale=1")
        page.wait_for_function("window.driver && window.driver.state.ready && window.driver.state.replay", timeout=30_000)
        page.evaluate("t => window.driver.seek(t)", t_s)
        page.screenshot(path=str(out))
        page.close()
    finally:
        proc.terminate()
        proc.wait(timeout=10)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--out", default="docs/hmi")
    ap.add_argument("--scenarios", default="s1_truck_overtake,s2_sports_car,s3_ramp_merge")
    ap.add_argument("--driver", action="store_true", help="the driver view at the press instead of the GUI")
    args = ap.parse_args(argv)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory() as tmp, headless.chromium() as browser:
        for name in args.scenarios.split(","):
            run_dir = Path(tmp) / name
            write_result(run_mode(scenario.load(name), "cooperative"), run_dir)
            replay = load_replay(run_dir)
            if args.driver:
                t, png = decision(replay), out / f"driver_{name}.png"
                shoot_driver(run_dir, t, png, browser)
            else:
                t, png = moment(replay), out / f"{name}.png"
                shoot(run_dir, t, png, browser)
            print(f"{png}: {name} cooperative (nominal) at t = {t:.1f} s", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
