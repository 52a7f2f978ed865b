"""What every bridge program shares: its arguments (session, port, Zenoh config, name), one-line
errors, its bus on Zenoh, and a stop flag raised by Ctrl-C or SIGTERM."""

from __future__ import annotations

import argparse
import contextlib
import math
import signal
import sys
from collections.abc import Callable, Iterator
from typing import TYPE_CHECKING, NoReturn

from coop_sim.contracts.wire import check_session_name
from coop_sim.transport.link_check import LinkWatch

if TYPE_CHECKING:
    from coop_sim.transport.zenoh_bus import BridgeBus

#: The co-simulation service's default Zenoh port (``coop-sim serve --zenoh-port``).
DEFAULT_PORT = 7447


def port_number(text: str) -> int:
    """A TCP port to connect to (1..65535)."""
    try:
        port = int(text)
    except ValueError:
        port = -1
    if not 1 <= port <= 65535:
        raise argparse.ArgumentTypeError(f"{text!r} is not a TCP port: give 1..65535")
    return port


def listen_port(text: str) -> int:
    """A TCP port to listen on (0..65535; 0: a free one, which the program prints)."""
    try:
        port = int(text)
    except ValueError:
        port = -1
    if not 0 <= port <= 65535:
        raise argparse.ArgumentTypeError(f"{text!r} is not a TCP port: give 1..65535, or 0 for a free one")
    return port


def seconds(lo: float, hi: float) -> Callable[[str], float]:
    """A duration argument in seconds, ``lo < s <= hi`` (a timeout: NaN, an infinity or a
    negative one waited for ever, or raised in the middle of a wait)."""

    def parse(text: str) -> float:
        try:
            s = float(text)
        except ValueError:
            s = math.nan
        if not lo < s <= hi:  # NaN too
            raise argparse.ArgumentTypeError(f"{text!r}: give seconds > {lo:g} and at most {hi:g}")
        return s

    return parse


class BridgeParser(argparse.ArgumentParser):
    """Bad arguments are one line with the fix, exit code 2 (no usage dump)."""

    def error(self, message: str) -> NoReturn:
        self.exit(2, f"{self.prog}: error: {message} (see --help)\n")


def parser(prog: str, doc: str | None, name: str) -> BridgeParser:
    """A bridge's parser with the arguments every bridge takes: ``--session``, ``--port``,
    ``--zenoh-config`` and ``--name`` (default ``name``)."""
    ap = BridgeParser(prog=prog, description=doc, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--session", required=True, help="Zenoh session name (key expressions coop/v1/<session>/...)")
    ap.add_argument(
        "--port",
        type=port_number,
        default=DEFAULT_PORT,
        help="loopback port of the co-simulation service's Zenoh peer (default %(default)s)",
    )
    ap.add_argument(
        "--zenoh-config",
        default=None,
        metavar="FILE",
        help="a Zenoh config (JSON5) used with its own endpoints: a file, or a shipped one by name, e.g. lan/bridge "
        "(coop-sim list configs; then --port is not used)",
    )
    ap.add_argument(
        "--name", default=name, help="the bridge's name: its liveliness token and the source of its messages (default %(default)s)"
    )
    return ap


def check_names(args: argparse.Namespace) -> str | None:
    """What is wrong with ``--session`` or ``--name`` (None: both fine)."""
    try:
        check_session_name(args.session)
        if len(args.name) > 64:
            raise ValueError(f"bridge name {args.name[:20]!r}...: at most 64 characters")
        check_session_name(args.name)
    except ValueError as exc:
        return str(exc)
    return None


def credentials_problem(args: argparse.Namespace) -> str | None:
    """What is wrong with the bridge's own credentials file (None: it loads). Read at start, so a
    damaged file is named at once, not after the streams are found, nor seen by the service as a
    bridge that never appears; on loopback this machine's set is made at first use."""
    from coop_sim.contracts.errors import CoopSimError
    from coop_sim.transport import credentials

    try:
        credentials.load("bridge", create=args.zenoh_config is None)
    except CoopSimError as exc:
        return str(exc)
    return None


def fail(prog: str, message: str) -> int:
    print(f"{prog}: error: {message}", file=sys.stderr, flush=True)
    return 2


def stop_flag() -> Callable[[], bool]:
    """A function that says whether Ctrl-C or SIGTERM came (installed as their handlers)."""
    stop = {"now": False}

    def on_signal(*_: object) -> None:
        stop["now"] = True

    signal.signal(signal.SIGTERM, on_signal)
    signal.signal(signal.SIGINT, on_signal)
    return lambda: stop["now"]


@contextlib.contextmanager
def bridge_bus(args: argparse.Namespace, prog: str = "coop-sim bridge") -> Iterator[BridgeBus]:
    """The bridge's bus (``--session``, ``--port``, ``--name``, ``--zenoh-config``), closed when the
    block ends (a session left open hangs the process at exit), watched by a :class:`LinkWatch`.
    Zenoh is imported only here, when the bridge starts, so that ``--help`` and bad arguments stay
    fast."""
    from coop_sim.transport.zenoh_bus import BridgeBus

    bus = BridgeBus(args.session, args.port, args.name, args.zenoh_config)
    watch = LinkWatch(bus, lambda line: print(f"{prog}: {line}", file=sys.stderr, flush=True))
    try:
        yield bus
    finally:
        watch.stop()
        bus.close()
