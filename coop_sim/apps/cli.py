"""``coop-sim``: the command line.

coop-sim run SCENARIO --mode reactive --out DIR [--seed N] [--planner NAME] [--set key=value ...]
coop-sim batch --scenarios a,b --modes reactive --seeds N --out DIR [--planner NAME] [--set key=value ...]
coop-sim sweep FILE --out DIR [--engine local|ray] [--address ADDR]
coop-sim report DATASET | make-gaze
coop-sim serve [SCENARIO] --session S --zenoh-port P [--repeat]   (live co-simulation service)
coop-sim hmi --port H [--replay RUN_DIR|BATCH_OUT]                 (the driver HMI web service; a batch: a run picker)
coop-sim export-sumocfg SCENARIO --out DIR                         (the scenario for sumo-gui)
coop-sim bridge replay|lsl ...                                     (an eye-tracker bridge: coop_sim.bridges)
coop-sim study check|simulate|console|report ...                   (user studies: coop_sim.study)
coop-sim list scenarios|displays|sweeps|studies|planners|configs   (what there is to run)
coop-sim credentials make|export|import ...                        (the Zenoh credentials, one file per role)
coop-sim --version

The parser and ``main``; the commands' handlers are :mod:`coop_sim.apps.commands`. Importing this
module is cheap: each command imports what it needs when it runs, so ``coop-sim hmi`` and
``coop-sim report`` never load SUMO.
"""

from __future__ import annotations

import argparse
import sys
from typing import Any, NoReturn

from coop_sim.apps.commands import (
    cmd_batch,
    cmd_bridge,
    cmd_credentials,
    cmd_export,
    cmd_hmi,
    cmd_list,
    cmd_make_gaze,
    cmd_report,
    cmd_run,
    cmd_serve,
    cmd_sweep,
    display_spec,
    study_runner,
)
from coop_sim.bridges.args import listen_port, port_number
from coop_sim.contracts.columns import MAX_SEED, MODES
from coop_sim.contracts.errors import CoopSimError

PAPER_SCENARIOS = ("s1_truck_overtake", "s2_sports_car", "s3_ramp_merge")
MODE_HELP = "reactive: SUMO drives the ego; automated: our prediction and planner; cooperative: the same with the driver's input"
SET_HELP = "override a scenario value, e.g. ego.speed_mps=25 or planner.least_risk.decel_mps2=8 (repeatable)"
PLANNER_HELP = (
    "the ego's planner in automated and cooperative runs (coop-sim list planners); default: the scenario's [planner], else longitudinal"
)
SEED_HELP = "0: nominal scenario; k >= 1: variant k (default: the file's seed)"
SUMO_OUTPUT_HELP = "also write SUMO's own outputs (any of fcd, ssm, lanechange; the SSM device on the ego) into the run's sumo/ folder"


class _HelpFormatter(argparse.ArgumentDefaultsHelpFormatter):
    """``--help`` names each option's default, unless there is none to name (None, a flag's False)
    or its help text already says it."""

    def _get_help_string(self, action: argparse.Action) -> str | None:
        text = action.help or ""
        if action.default in (None, False, [], argparse.SUPPRESS) or action.required or "default" in text:
            return text
        return super()._get_help_string(action)


class _Parser(argparse.ArgumentParser):
    """Bad arguments are one line naming the problem and where to look, exit code 2 (no usage dump);
    ``--help`` shows the defaults."""

    def __init__(self, *args: Any, **kwargs: Any) -> None:
        kwargs.setdefault("formatter_class", _HelpFormatter)
        super().__init__(*args, **kwargs)

    def error(self, message: str) -> NoReturn:
        self.exit(2, f"{self.prog}: error: {message} (see {self.prog} --help)\n")


def count(text: str) -> int:
    """A positive whole number argument (seeds, jobs)."""
    try:
        n = int(text)
    except ValueError:
        n = 0
    if n < 1:
        raise argparse.ArgumentTypeError(f"{text!r}: give a whole number >= 1")
    return n


def seed_number(text: str) -> int:
    """A run's seed: SUMO's ``--seed``, 0..:data:`MAX_SEED`."""
    try:
        n = int(text)
    except ValueError:
        n = -1
    if not 0 <= n <= MAX_SEED:
        raise argparse.ArgumentTypeError(f"{text!r}: give 0 (the nominal scenario) to {MAX_SEED} (SUMO's seed is a 32-bit integer)")
    return n


def drive_info(text: str) -> dict[str, Any]:
    """``serve --drive-info``: a JSON object of texts, numbers and flags (at most 4 KiB)."""
    import json

    try:
        value = json.loads(text) if len(text) <= 4096 else None
    except ValueError:
        value = None
    if not isinstance(value, dict) or not all(isinstance(v, str | int | float | bool) or v is None for v in value.values()):
        raise argparse.ArgumentTypeError(
            f'{text[:60]!r}: give a JSON object of at most 4 KiB, e.g. \'{{"participant": "P07", "drive": 3}}\''
        )
    return value


def seed_count(text: str) -> int:
    """How many seeds (0..N-1), each within SUMO's range."""
    n = count(text)
    if n - 1 > MAX_SEED:
        raise argparse.ArgumentTypeError(f"{text!r}: give 1 to {MAX_SEED + 1} (seeds 0..N-1; SUMO's seed is a 32-bit integer)")
    return n


def _engine_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "--engine",
        choices=("local", "ray"),
        default="local",
        help="local: this machine's worker processes (--jobs); ray: one Ray task per run (pip install 'coop-sim[ray]')",
    )
    p.add_argument(
        "--address",
        default=None,
        help="--engine ray: the Ray cluster to join (e.g. auto, or HEAD_IP:6379); default: a Ray instance of this machine with --jobs CPUs",
    )


def _live_options(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "--display", default=None, metavar="NAME|FILE.toml[:NAME]",
        help="the driver's display set-up: paper3 (default), monitor, laptop (services/displays.toml) or a table of another file",
    )  # fmt: skip
    p.add_argument("--zenoh-config", default=None, metavar="FILE", help="a Zenoh config (JSON5) used as it is instead of services/*.json5")


def build_parser() -> argparse.ArgumentParser:
    from coop_sim import __version__

    p = _Parser(prog="coop-sim", description="Prediction-level human-vehicle cooperation in SUMO.")
    p.add_argument("--version", action="version", version=f"coop-sim {__version__}", help="print the version and exit")
    sub = p.add_subparsers(dest="command", required=True, parser_class=_Parser)
    r = sub.add_parser("run", help="run one scenario and write its result files")
    r.add_argument("scenario", help="scenario file or name in scenarios/ (e.g. s1_truck_overtake; coop-sim list scenarios)")
    r.add_argument("--mode", choices=MODES, default="reactive", help=MODE_HELP)
    r.add_argument("--out", required=True, help="output directory")
    r.add_argument("--seed", type=seed_number, default=None, help=SEED_HELP)
    r.add_argument("--set", action="append", metavar="KEY=VALUE", help=SET_HELP)
    r.add_argument("--planner", default=None, metavar="NAME", help=PLANNER_HELP)
    r.add_argument(
        "--transport",
        choices=("inprocess", "zenoh"),
        default="inprocess",
        help="cooperative mode: replay the gaze session in this process, or through the bridge process over Zenoh (lockstep)",
    )
    r.add_argument(
        "--zenoh-port",
        type=listen_port,
        default=None,
        help="--transport zenoh: loopback port of this run's Zenoh peer (default or 0: a free one)",
    )
    r.add_argument("--sumo-output", default=None, metavar="fcd,ssm,lanechange", help=SUMO_OUTPUT_HELP)
    r.set_defaults(func=cmd_run)
    b = sub.add_parser("batch", help="run scenarios x modes x seeds")
    b.add_argument("--scenarios", default=",".join(PAPER_SCENARIOS), help="comma-separated scenario names or files")
    b.add_argument("--modes", default="reactive", help=f"comma-separated modes, any of {','.join(MODES)}")
    b.add_argument("--seeds", type=seed_count, default=1, help="seeds 0..N-1 (0 is the nominal scenario)")
    b.add_argument("--planner", default=None, metavar="NAME", help=PLANNER_HELP)
    b.add_argument("--set", action="append", metavar="KEY=VALUE", help=SET_HELP + "; every run of the batch")
    b.add_argument("--out", required=True, help="the batch dataset's directory (a batch into it again does only what is missing)")
    b.add_argument("--jobs", type=count, default=2, help="worker processes (one libsumo each)")
    b.add_argument("--force", action="store_true", help="redo runs that are already done")
    b.add_argument(
        "--sumo-output", default=None, metavar="fcd,ssm,lanechange", help=SUMO_OUTPUT_HELP + " (OUT/sumo/scenario=/mode=/seed=/)"
    )
    _engine_arguments(b)
    b.set_defaults(func=cmd_batch)
    ex = sub.add_parser(
        "export-sumocfg", help="write a scenario as a .sumocfg with its network, vehicle types and routes (sumo-gui opens it)"
    )
    ex.add_argument("scenario", help="scenario file or name (coop-sim list scenarios)")
    ex.add_argument("--out", required=True, help="output directory")
    ex.add_argument("--seed", type=seed_number, default=None, help=SEED_HELP)
    ex.add_argument("--set", action="append", metavar="KEY=VALUE", help=SET_HELP)
    ex.set_defaults(func=cmd_export)
    rp = sub.add_parser("report", help="HTML report of a batch dataset (DATASET/report/index.html)")
    rp.add_argument("dataset", help="a batch's output directory (coop-sim batch --out)")
    rp.set_defaults(func=cmd_report)
    sw = sub.add_parser(
        "sweep", help="a sweep file (TOML: scenarios, modes, seeds, grid or Latin hypercube axes) as runs of a batch dataset"
    )
    sw.add_argument("file", help="the sweep file, e.g. sweeps/intervention_timing.toml")
    sw.add_argument("--out", required=True, help="the batch dataset to add the runs to")
    sw.add_argument("--jobs", type=count, default=2, help="local: worker processes (one libsumo each); ray without --address: CPUs")
    sw.add_argument("--force", action="store_true", help="redo runs that are already done")
    _engine_arguments(sw)
    sw.set_defaults(func=cmd_sweep)
    g = sub.add_parser("make-gaze", help="record the virtual participants' gaze sessions of the nominal scenarios (<scenario>.gaze.jsonl)")
    g.add_argument("--scenarios", default=",".join(PAPER_SCENARIOS), help="comma-separated scenario names or files")
    g.add_argument(
        "--out", default=None, help="directory (default: the user's, ~/.local/share/coop-sim/gaze/; a checkout's committed ones: gaze)"
    )
    g.set_defaults(func=cmd_make_gaze)
    sv = sub.add_parser("serve", help="the live co-simulation service: one scenario at wall-clock pace, scenes for the HMI over Zenoh")
    sv.add_argument("scenario", nargs="?", default="s2_sports_car", help="scenario file or name (coop-sim list scenarios)")
    sv.add_argument("--mode", choices=MODES, default="cooperative", help=MODE_HELP)
    sv.add_argument("--session", default="demo", help="Zenoh session name (key expressions coop/v1/<session>/...)")
    sv.add_argument(
        "--zenoh-port", type=listen_port, default=7447, help="loopback port the service's Zenoh peer listens on (0: a free one, printed)"
    )
    sv.add_argument("--speed", type=float, default=1.0, help="simulation speed as a multiple of real time")
    sv.add_argument("--scene-hz", type=float, default=10.0, help="scene messages per second of simulation time")
    sv.add_argument("--repeat", action="store_true", help="start the scenario over when it ends (a demo)")
    sv.add_argument("--seed", type=seed_number, default=None, help=SEED_HELP)
    sv.add_argument("--set", action="append", metavar="KEY=VALUE", help=SET_HELP)
    sv.add_argument("--planner", default=None, metavar="NAME", help=PLANNER_HELP)
    sv.add_argument("--out", default=None, help="write each run's result files to OUT/run=N/")
    sv.add_argument(
        "--wait",
        type=float,
        default=10.0,
        help="seconds to wait at the start for the bridge and an HMI page open in a browser (0: start at once)",
    )
    _live_options(sv)
    sv.add_argument(
        "--clock-tolerance",
        type=float,
        default=0.5,
        help="refuse live gaze and presses whose simulation time is further than this from the clock (s)",
    )
    sv.add_argument(
        "--lsl", action="store_true", help="also publish the events and the ego's state as LSL streams (pip install 'coop-sim[lsl]')"
    )
    sv.add_argument(
        "--layers", choices=("on", "off"), default="on",
        help="off: the HMI shows no plan, prediction arrows or selection (a study's layers factor; scenes say layers: off)",
    )  # fmt: skip
    sv.add_argument(
        "--lsl-wait", type=float, default=0.0, metavar="S",
        help="with --lsl: before the drive starts, wait up to S s for a recorder (LabRecorder) on both LSL streams, "
        "so it records the drive from its first step (it finds a service's new streams some seconds after they appear)",
    )  # fmt: skip
    sv.add_argument(
        "--driver-layers", choices=("on", "off"), default="off",
        help="on: the driver view shows the GUI's layers over its world too (default: the GUI screen only, as in the paper; "
        "scenes say driver_layers: on)",
    )  # fmt: skip
    sv.add_argument(
        "--drive-info", type=drive_info, default=None, metavar="JSON",
        help="a JSON object of what identifies the drive (participant, drive, attempt, condition, ...): added to the LSL drive markers",
    )  # fmt: skip
    sv.set_defaults(func=cmd_serve)
    h = sub.add_parser(
        "hmi",
        help="the driver HMI in the browser: live over Zenoh, or --replay RUN_DIR",
        epilog="Live, the pages' WebSockets need this process's secret: open the addresses it prints (?token=...); "
        "COOP_SIM_HMI_TOKEN sets the token (at least 16 letters, digits, - or _) instead of a fresh one.",
    )
    h.add_argument("--port", type=listen_port, default=8080, help="HTTP port of the page (0: a free one, printed)")
    h.add_argument("--host", default="127.0.0.1", help="address to bind (default: loopback only)")
    h.add_argument(
        "--replay",
        default=None,
        metavar="RUN_DIR|OUT",
        help="replay a finished run (its Parquet files), or pick one of a batch's runs, instead of live",
    )
    h.add_argument("--session", default="demo", help="live: Zenoh session name")
    h.add_argument("--zenoh-port", type=port_number, default=7447, help="live: loopback port of the co-simulation service's Zenoh peer")
    h.add_argument(
        "--allow-host",
        action="append",
        default=[],
        metavar="NAME",
        help="also accept requests for this host name (Host and Origin; default: loopback names only)",
    )
    _live_options(h)
    h.add_argument("--pointer-gaze", action="store_true", help="the driver view's pointer stands in for gaze (source 'pointer')")
    h.set_defaults(func=cmd_hmi)
    from coop_sim.bridges.commands import BRIDGES

    br = sub.add_parser(
        "bridge",
        help="an eye-tracker bridge process: replay (a recorded session) or lsl (a tracker's LSL stream)",
        description="An eye-tracker bridge process; its own options: coop-sim bridge NAME --help.",
    )
    br.add_argument("bridge", choices=sorted(BRIDGES), help="which bridge")
    br.add_argument("bridge_args", nargs=argparse.REMAINDER, metavar="...", help="the bridge's arguments")
    br.set_defaults(func=cmd_bridge)
    from coop_sim.apps.capture import study_capture
    from coop_sim.study.commands import add_parser as add_study_parser

    add_study_parser(sub, _engine_arguments, study_runner, count, study_capture)
    from coop_sim.apps.listing import KINDS

    ls = sub.add_parser(
        "list", help="list the scenarios, display set-ups, sweep files, study files, planners or Zenoh configs, one line each"
    )
    ls.add_argument("what", choices=KINDS, help="what to list")
    ls.set_defaults(func=cmd_list)
    cr = sub.add_parser(
        "credentials",
        help="the Zenoh credentials, one file per role: make them, export one for its PC, import it there",
        description="The Zenoh credentials, one file per role; its own options: coop-sim credentials {make,export,import} --help.",
    )
    cr.add_argument("credentials_args", nargs=argparse.REMAINDER, metavar="...", help="make | export --role ROLE --out FILE | import FILE")
    cr.set_defaults(func=cmd_credentials)
    from coop_sim.apps.capture import add_parser as add_capture_parser

    add_capture_parser(sub, display_spec)
    return p


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    try:
        return int(args.func(args))
    except KeyboardInterrupt:
        print("coop-sim: interrupted", file=sys.stderr)
        return 130
    except OSError as exc:
        print(f"coop-sim: error: {_os_error_text(exc, getattr(args, 'out', None))}", file=sys.stderr)
        return 2
    except (CoopSimError, RuntimeError, ValueError) as exc:
        print(f"coop-sim: error: {exc}", file=sys.stderr)
        return 2


def _os_error_text(exc: OSError, out: str | None) -> str:
    """A full disk or quota says where and what to do (pyarrow's own text names neither)."""
    import errno

    if exc.errno in (errno.ENOSPC, errno.EDQUOT):
        where = f"the disk of {out}" if out else "the disk"
        return f"no space left on {where} ({exc.strerror or exc}); free space there (or give another --out) and run the same command again"
    return str(exc)


if __name__ == "__main__":
    sys.exit(main())
