"""The replay eye-tracker bridge: publishes a recorded gaze session on Zenoh.

    python gaze/replay_bridge.py SESSION.gaze.jsonl --session NAME [--port P | --zenoh-config FILE] [--lockstep | --live]

The session's device times are simulation times: on each clock message of the co-simulation
service the bridge publishes every message with device time up to that clock.
``--lockstep`` (deterministic batch): then it answers with a sync, and the service waits for it;
it exits when the service's clock stops for ``--idle-timeout``. ``--live`` (the wall-clock
co-simulation service, ``make demo``): no sync, the service never waits; it waits for the service
as long as it takes and starts the session over when the service's clock goes back (a new run).
It announces itself with a liveliness token. Ctrl-C / SIGTERM close the session. The logic is
``coop_sim.human.replay_bridge``; this file is the process.
"""

from __future__ import annotations

import argparse
import signal
import sys
from pathlib import Path
from typing import NoReturn

try:
    import coop_sim  # noqa: F401 - installed (pip install .) or on the path
except ImportError:  # run from a checkout without installing
    sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from coop_sim.contracts.errors import CoopSimError, SessionError
from coop_sim.contracts.wire import check_session_name
from coop_sim.human.replay_bridge import replay
from coop_sim.human.session import read_session
from coop_sim.transport.zenoh_bus import BridgeBus


class _Parser(argparse.ArgumentParser):
    """Bad arguments are one line with the fix, exit code 2 (no usage dump)."""

    def error(self, message: str) -> NoReturn:
        self.exit(2, f"replay bridge: error: {message} (see --help)\n")


def main(argv: list[str] | None = None) -> int:
    ap = _Parser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("file", type=Path)
    ap.add_argument("--session", required=True, help="Zenoh session name (key expressions coop/v1/<session>/...)")
    ap.add_argument("--port", type=port_number, default=7447, help="loopback port of the co-simulation service's Zenoh peer")
    ap.add_argument(
        "--zenoh-config",
        default=None,
        metavar="FILE",
        help="a Zenoh config (JSON5) used as it is, e.g. services/lan/bridge.json5 (then --port is not used)",
    )
    mode = ap.add_mutually_exclusive_group()
    mode.add_argument("--lockstep", action="store_true", default=True)
    mode.add_argument("--live", action="store_true")
    ap.add_argument(
        "--idle-timeout", type=float, default=60.0, help="lockstep: exit after this long without a clock (longer than the service's waits)"
    )
    ap.add_argument("--start-timeout", type=float, default=300.0, help="lockstep: exit if no first clock comes within this long")
    ap.add_argument("--name", default="replay", help="the bridge's name (its liveliness token and the source of its messages)")
    args = ap.parse_args(argv)
    try:
        check_session_name(args.session)
        if len(args.name) > 64:
            raise ValueError(f"bridge name {args.name[:20]!r}...: at most 64 characters")
        check_session_name(args.name)
    except ValueError as exc:
        print(f"replay bridge: error: {exc}", file=sys.stderr)
        return 2
    try:
        session = read_session(args.file)
    except SessionError as exc:
        print(f"replay bridge: error: {exc}", file=sys.stderr)
        return 2
    stop = {"now": False}

    def on_signal(*_: object) -> None:
        stop["now"] = True

    signal.signal(signal.SIGTERM, on_signal)
    signal.signal(signal.SIGINT, on_signal)
    try:
        bus = BridgeBus(args.session, args.port, args.name, args.zenoh_config)
    except CoopSimError as exc:
        print(f"replay bridge: error: {exc}", file=sys.stderr)
        return 2
    try:
        replay(session, bus, live=args.live, idle_timeout_s=args.idle_timeout, start_timeout_s=args.start_timeout, stop=lambda: stop["now"])
    finally:
        bus.close()
    if bus.bad.total:
        print(f"replay bridge: refused {bus.bad.total} bad clock messages: {bus.bad.as_dict()}", file=sys.stderr)
    return 0


def port_number(text: str) -> int:
    try:
        port = int(text)
    except ValueError:
        port = -1
    if not 1 <= port <= 65535:
        raise argparse.ArgumentTypeError(f"{text!r} is not a TCP port: give 1..65535 (the co-simulation service's --zenoh-port)")
    return port


if __name__ == "__main__":
    sys.exit(main())
