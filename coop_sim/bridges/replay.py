"""The replay eye-tracker bridge: publishes a recorded gaze session on Zenoh.

    coop-sim bridge replay SESSION.gaze.jsonl --session NAME [--port P | --zenoh-config FILE] [--lockstep | --live]

The session's device times are simulation times: on each clock message of the co-simulation
service the bridge publishes every message with device time up to that clock.
``--lockstep`` (deterministic batch): then it answers with a sync, and the service waits for it;
it exits when the service's clock stops for ``--idle-timeout``. ``--live`` (the wall-clock
co-simulation service, ``make demo``): no sync, the service never waits; it waits for the service
as long as it takes and starts the session over when the service's clock goes back (a new run).
It announces itself with a liveliness token. Ctrl-C / SIGTERM close the session. The logic is
:mod:`coop_sim.human.replay_bridge`; this module is the process.
"""

from __future__ import annotations

import sys
from pathlib import Path

from coop_sim.bridges.args import bridge_bus, check_names, fail, parser, seconds, stop_flag
from coop_sim.contracts.errors import CoopSimError, SessionError
from coop_sim.human.replay_bridge import replay
from coop_sim.human.session import read_session

PROG = "coop-sim bridge replay"


def main(argv: list[str] | None = None) -> int:
    ap = parser(PROG, __doc__, "replay")
    ap.add_argument("file", type=Path, help="the recorded session (*.gaze.jsonl)")
    mode = ap.add_mutually_exclusive_group()
    mode.add_argument("--lockstep", action="store_true", default=True, help="sync every clock; the service waits (default)")
    mode.add_argument("--live", action="store_true", help="never sync; start over when the service's clock goes back")
    ap.add_argument(
        "--idle-timeout",
        type=seconds(0, 86400),
        default=60.0,
        help="lockstep: exit after this long without a clock, s (longer than the service's waits; default %(default)s)",
    )
    ap.add_argument(
        "--start-timeout",
        type=seconds(0, 86400),
        default=300.0,
        help="lockstep: exit if no first clock comes within this long, s (default %(default)s)",
    )
    args = ap.parse_args(argv)
    if (problem := check_names(args)) is not None:
        return fail(PROG, problem)
    try:
        session = read_session(args.file)
    except SessionError as exc:
        return fail(PROG, str(exc))
    stop = stop_flag()
    try:
        with bridge_bus(args, PROG) as bus:
            replay(session, bus, live=args.live, idle_timeout_s=args.idle_timeout, start_timeout_s=args.start_timeout, stop=stop)
    except CoopSimError as exc:
        return fail(PROG, str(exc))
    if bus.bad.total:
        print(f"{PROG}: refused {bus.bad.total} bad clock messages: {bus.bad.as_dict()}", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
