"""``coop-sim study check|simulate|console|report``: the study commands (their parser and what they do).

The batch engine and the video capture live above this package (``coop_sim.apps``): the command
line hands ``simulate`` a runner (:data:`coop_sim.study.simulate.Runner`) built from ``--engine``,
``--jobs`` and ``--address``, and ``report --videos`` a capture (:data:`coop_sim.study.videos.Capture`).
"""

from __future__ import annotations

import argparse
from collections.abc import Callable
from pathlib import Path
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from coop_sim.study.simulate import Runner
    from coop_sim.study.videos import Capture

RunnerFactory = Callable[[argparse.Namespace], Any]
"""Builds the :data:`~coop_sim.study.simulate.Runner` of ``simulate`` from its arguments."""
CaptureFactory = Callable[[argparse.Namespace], Any]
"""Builds the :data:`~coop_sim.study.videos.Capture` of ``report --videos`` from its arguments."""


def cmd_check(args: argparse.Namespace) -> int:
    from coop_sim.study import design, loader

    study = loader.load(args.study)
    groups = design.order_groups(study)
    print(f"{study.file}: study {study.name!r} is valid (sha256 {study.file_sha256[:12]})")
    print(
        f"conditions: {', '.join(c.label for c in study.conditions)}; order {study.order}" + (f" ({groups} order groups)" if groups else "")
    )
    where = "on the GUI screen and in the driver view" if study.driver_layers == "on" else "on the GUI screen only"
    print(f"the GUI's layers, where a drive's layers are on: {where} ([drives] driver_layers = {study.driver_layers!r})")
    plan = study.session
    stages = [
        f"consent ({plan.consent_file})" if plan.consent else "no consent stage",
        f"before the first drive: {', '.join(plan.before)}" if plan.before else "",
        "the drives" + (f" (after each: {', '.join(study.after_drive)})" if study.after_drive else ""),
        f"after the last drive: {', '.join(plan.after)}" if plan.after else "",
    ]
    print("session: " + " -> ".join(x for x in stages if x))
    for rule in plan.stop_rules:
        print(f"stop rule: the session stops when {rule.questionnaire} {rule.score} is above {rule.above:g}")
    print(f"data of a withdrawn participant: {plan.withdrawn}; of a stopped session: {plan.stopped}")
    for h in study.hypotheses:
        print(f"hypothesis {h.name}: {h.measure}, {h.contrast}, {h.direction} (alpha {h.alpha:g})" + (f": {h.text}" if h.text else ""))
    for k in range(1, args.participants + 1):
        drives = design.schedule(study, k)
        group, _ = design.condition_order(study, k)
        print(f"participant {k} (group {group}): " + ", ".join(f"{d.number}:{d.condition.label}/{d.scenario}/{d.seed}" for d in drives))
    return 0


def cmd_simulate(args: argparse.Namespace, runner: Runner) -> int:
    import signal

    from coop_sim.study import loader
    from coop_sim.study.simulate import simulate

    signal.signal(signal.SIGTERM, signal.default_int_handler)  # SIGTERM stops the runs as Ctrl-C does
    return simulate(loader.load(args.study), args.participants, Path(args.out), runner)


def cmd_console(args: argparse.Namespace) -> int:
    from coop_sim.study import live, loader
    from coop_sim.study.console import Console, serve_console

    if args.lsl_wait and not args.lsl:
        raise ValueError("--lsl-wait needs --lsl (the drives' LSL streams a recorder records)")
    runner = live.RunnerConfig(
        kind=args.runner, session=args.session, zenoh_port=args.zenoh_port, display=args.display, lsl=args.lsl, lsl_wait_s=args.lsl_wait
    )
    return serve_console(Console(loader.load(args.study), Path(args.out), runner), args.port, args.participant)


def cmd_report(args: argparse.Namespace, capture: Capture | None) -> int:
    from coop_sim.study.report import write_report

    if args.videos < 0:
        raise ValueError(f"--videos {args.videos}: give how many participants' presses to capture (0 or more)")
    index = write_report(Path(args.dataset), args.videos, capture)
    print(f"study report: {index}")
    return 0


def _port(text: str, lo: int) -> int:
    try:
        port = int(text)
    except ValueError:
        port = -1
    if not lo <= port <= 65535:
        raise argparse.ArgumentTypeError(f"{text!r} is not a TCP port: give {lo}..65535" + (" (0: a free one)" if lo == 0 else ""))
    return port


def _listen_port(text: str) -> int:
    """The console's HTTP port: 0..65535, 0 a free one (the console prints the one it got)."""
    return _port(text, 0)


def _zenoh_port(text: str) -> int:
    """The drives' Zenoh port: 1..65535 (the HMI and the bridge are told it, so it cannot be a free one)."""
    return _port(text, 1)


def _size(text: str) -> tuple[int, int]:
    w, sep, h = text.lower().partition("x")
    if not sep or not w.isdigit() or not h.isdigit():
        raise argparse.ArgumentTypeError(f"{text!r}: give WIDTHxHEIGHT in pixels, e.g. 1920x360")
    return int(w), int(h)


def add_parser(
    sub: argparse._SubParsersAction,
    engine_arguments: Callable[[argparse.ArgumentParser], None],
    runner: RunnerFactory,
    count: Callable[[str], int],
    capture: CaptureFactory,
) -> None:  # type: ignore[type-arg]
    st = sub.add_parser("study", help="user studies: check a study file, simulate it with a virtual cohort, report a study dataset")
    ss = st.add_subparsers(dest="study_command", required=True)
    c = ss.add_parser("check", help="validate a study file and print the participants' orders")
    c.add_argument("study", help="a study file (studies/NAME.toml) or its name")
    c.add_argument("--participants", type=count, default=4, help="how many participants' orders to print")
    c.set_defaults(func=cmd_check)
    s = ss.add_parser("simulate", help="run the whole protocol headless with virtual participants (synthetic answers)")
    s.add_argument("study", help="a study file (studies/NAME.toml) or its name")
    s.add_argument("--participants", type=count, required=True, help="how many virtual participants")
    s.add_argument("--out", required=True, help="the study dataset (resumable: run again to finish)")
    s.add_argument("--jobs", type=count, default=2, help="local: worker processes (one libsumo each); ray without --address: CPUs")
    engine_arguments(s)
    s.set_defaults(func=lambda args: cmd_simulate(args, runner(args)))
    k = ss.add_parser("console", help="the experimenter console and the participant's questionnaire page (a live session; resumable)")
    k.add_argument("study", help="a study file (studies/NAME.toml) or its name")
    k.add_argument("--out", required=True, help="the study dataset; the same command resumes a session")
    k.add_argument("--participant", default=None, help="open this participant's session at once (a pseudonymous code such as P07)")
    k.add_argument("--port", type=_listen_port, default=8090, help="loopback HTTP port of the console (0: a free one, printed)")
    k.add_argument(
        "--runner",
        choices=("headless", "live"),  # coop_sim.study.live's runners (not imported here: it loads numpy)
        default="live",
        help="live: each drive as coop-sim serve for the driver station; headless: as coop-sim run (a pilot)",
    )
    k.add_argument("--session", default="study", help="live: the Zenoh session name the HMI and the bridge use")
    k.add_argument("--zenoh-port", type=_zenoh_port, default=7447, help="live: the co-simulation's Zenoh port")
    k.add_argument("--display", default=None, help="live: the display set-up (services/displays.toml)")
    k.add_argument("--lsl", action="store_true", help="live: the drives publish their events and the ego's state on LSL (for LabRecorder)")
    k.add_argument(
        "--lsl-wait", type=float, default=0.0, metavar="S",
        help="live, with --lsl: each drive waits up to S s for a recorder (LabRecorder) on its LSL streams before it starts (0: none)",
    )  # fmt: skip
    k.set_defaults(func=cmd_console)
    r = ss.add_parser("report", help="HTML report of a study dataset (DATASET/report/index.html)")
    r.add_argument("dataset", help="a study dataset (coop-sim study simulate --out)")
    r.add_argument("--videos", type=int, default=0, metavar="N",
                   help="first capture a video of one press for each of the first N participants who pressed (report/videos/)")  # fmt: skip
    r.add_argument("--video-seconds", type=float, default=3.0, metavar="S", help="with --videos: S seconds before and after the press")
    r.add_argument("--video-fps", type=float, default=30.0, help="with --videos: frames per second of run time (default 30)")
    r.add_argument(
        "--video-size", type=_size, default=(1920, 360), metavar="WxH", help="with --videos: the driver view's size (default 1920x360)"
    )
    r.set_defaults(func=lambda args: cmd_report(args, capture(args) if args.videos else None))
