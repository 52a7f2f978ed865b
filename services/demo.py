"""The study session (``make study``), one live drive (``make drive``) and the demo (``make demo``): processes on loopback, stopped together.

``--study FILE`` (``make study GAZE=pointer|lsl``): the HMI and the experimenter console
(``coop-sim study console FILE --out OUT``) in place of the co-simulation: the console starts each
drive of the protocol as its own ``coop-sim serve`` (docs/STUDY.md); with ``--gaze lsl`` the drives
publish their LSL streams for LabRecorder.

``--gaze pointer`` (study): the HMI service with ``--pointer-gaze``: the driver view's pointer is the
gaze, its space key / mouse / gamepad the button; ``--gaze lsl``: the LSL bridge on
``gaze/lsl/coop_sim.toml`` (buttons from the driver view); ``--gaze replay`` (the demo): the replay
bridge on the recorded session. With ``--out`` the co-simulation writes each run and its recorded
live session (``session.gaze.jsonl``) to ``OUT/run=N/``; Ctrl-C leaves them on disk.

1. the HMI web service (``coop-sim hmi``), the page at http://127.0.0.1:8080/?token=... (the
   HMI's secret, made here for this launch and printed with the addresses);
2. the co-simulation service (``coop-sim serve s2_sports_car --repeat``) at wall-clock pace,
   publishing scenes and press feedback;
3. the replay eye-tracker bridge (``coop-sim bridge replay --live``) playing the recorded s2 session.

Open the URL: the sports car waiting behind the truck turns red when the driver (the recording)
presses while looking at it, a red arrow shows its predicted lane change, and the ego changes lanes
early. The scenario starts over when it ends. Ctrl-C (or SIGTERM) stops all three; if one of them
exits on its own, the others are stopped too.

    python services/demo.py [--scenario s2_sports_car] [--http-port 8080] [--zenoh-port 7447] [--session demo]
"""

from __future__ import annotations

import argparse
import os
import secrets
import signal
import subprocess
import sys
import time
from pathlib import Path

from coop_sim.bridges.args import port_number

REPO = Path(__file__).resolve().parent.parent
BIN = Path(sys.executable).parent


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--scenario", default="s2_sports_car")
    ap.add_argument("--http-port", type=port_number, default=8080)
    ap.add_argument("--zenoh-port", type=port_number, default=7447)
    ap.add_argument("--session", default="demo")
    ap.add_argument("--gaze", choices=("replay", "pointer", "lsl"), default="replay")
    ap.add_argument("--out", default=None, help="results and recorded sessions (study)")
    ap.add_argument("--display", default=None)
    ap.add_argument("--study", default=None, help="a study file: the experimenter console runs its drives (needs --out)")
    ap.add_argument("--console-port", type=port_number, default=8090)
    ap.add_argument(
        "--driver-layers", choices=("on", "off"), default="off",
        help="on: the driver view shows the GUI's layers too (coop-sim serve --driver-layers); a study's [drives] driver_layers decides its own",
    )  # fmt: skip
    args = ap.parse_args(argv)
    if args.study and (args.gaze == "replay" or not args.out):
        print("demo: --study needs a person's gaze (--gaze pointer or lsl) and the study dataset (--out)", file=sys.stderr)
        return 2
    if args.study and args.driver_layers == "on":
        print("demo: with --study the study file's [drives] driver_layers says whether the driver view shows the layers", file=sys.stderr)
        return 2
    gaze = REPO / "gaze" / f"{args.scenario}.gaze.jsonl"
    if args.gaze == "replay" and not gaze.exists():
        print(f"demo: no recorded gaze session {gaze}; record one with `coop-sim make-gaze --scenarios {args.scenario}`", file=sys.stderr)
        return 2
    zenoh = ["--session", args.session, "--zenoh-port", str(args.zenoh_port)]
    disp = ["--display", args.display] if args.display else []
    serve = [str(BIN / "coop-sim"), "serve", args.scenario, "--mode", "cooperative", "--wait", "600", *zenoh, *disp]
    serve += ["--driver-layers", args.driver_layers]
    serve += ["--out", args.out] if args.out else ["--repeat"]
    commands = {
        "hmi": [
            str(BIN / "coop-sim"),
            "hmi",
            "--port",
            str(args.http_port),
            *zenoh,
            *disp,
            *(["--pointer-gaze"] if args.gaze == "pointer" else []),
        ],
        "co-simulation": serve,
    }
    if args.study:  # the console starts each drive's co-simulation itself
        del commands["co-simulation"]
        commands["console"] = [str(BIN / "coop-sim"), "study", "console", args.study, "--out", args.out, "--port", str(args.console_port),
                               *zenoh, *disp, *(["--lsl"] if args.gaze == "lsl" else [])]  # fmt: skip
    if args.gaze == "replay":
        commands["bridge"] = [
            str(BIN / "coop-sim"),
            "bridge",
            "replay",
            str(gaze),
            "--session",
            args.session,
            "--port",
            str(args.zenoh_port),
            "--live",
        ]
    elif args.gaze == "lsl":
        commands["bridge"] = [str(BIN / "coop-sim"), "bridge", "lsl", "--session", args.session, "--port", str(args.zenoh_port), *disp]  # fmt: skip
    stop = {"now": False}

    def on_signal(*_: object) -> None:
        stop["now"] = True

    signal.signal(signal.SIGINT, on_signal)
    signal.signal(signal.SIGTERM, on_signal)
    procs: dict[str, subprocess.Popen[bytes]] = {}
    token = secrets.token_urlsafe(24)  # the HMI's secret (its WebSockets need it): in the addresses printed below
    env = {**os.environ, "COOP_SIM_HMI_TOKEN": token}
    try:
        for name, cmd in commands.items():
            # own process groups: a Ctrl-C in the terminal reaches this launcher only, which stops them in order
            procs[name] = subprocess.Popen(cmd, cwd=REPO, start_new_session=True, env=env if name == "hmi" else None)
        base = f"http://127.0.0.1:{args.http_port}"
        starts = (
            f"the experimenter console at http://127.0.0.1:{args.console_port}/ starts each drive, the questionnaires at "
            f"http://127.0.0.1:{args.console_port}/participant (beside the GUI)"
            if args.study
            else "the scenario starts when the page is open"
        )
        print(
            f"\ndemo: open {base}/?token={token} in a browser (the GUI, second screen) and the driver view "
            f"{base}/driver?token={token} (one window per panel: /driver?panel=N&token=...): {starts} (Ctrl-C stops all)\n",
            flush=True,
        )
        while not stop["now"]:
            for name, p in procs.items():
                if p.poll() is not None:
                    print(f"demo: {name} exited with {p.returncode}; stopping the others", file=sys.stderr, flush=True)
                    stop["now"] = True
            time.sleep(0.2)
    finally:
        for p in reversed(list(procs.values())):
            if p.poll() is None:
                p.send_signal(signal.SIGINT)
        deadline = time.monotonic() + 10
        for name, p in procs.items():
            try:
                p.wait(timeout=max(0.1, deadline - time.monotonic()))
            except subprocess.TimeoutExpired:
                print(f"demo: {name} did not stop within 10 s; killed", file=sys.stderr)
                p.kill()
                p.wait()
        print("demo: stopped", flush=True)
    failed = [n for n, p in procs.items() if p.returncode not in (0, -signal.SIGINT, 130)]
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
