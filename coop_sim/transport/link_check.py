"""Why a Zenoh session has not linked to its peers, in one line: a bridge's or the HMI's session
that has not linked to the co-simulation service (:func:`link_problem`: told apart by what the
session sees, a peer or none, and whether anything listens on the endpoint), and the service that
waits for a bridge and an HMI page (:func:`wait_problem`). :class:`LinkWatch` says it after a few
seconds of silence. Takes the sessions and buses of :mod:`coop_sim.transport.zenoh_bus` (the one
zenoh importer) as arguments."""

from __future__ import annotations

import socket
import threading
import time
from collections.abc import Callable
from typing import Any, Protocol

from coop_sim.contracts.wire import SERVICE_TOKEN, VIEWER_TOKEN

#: How long a process waits for its peer before it says why it is not linked, s: a peer links about
#: 0.5 s after its listener appears, so 3 s of silence is a set-up that is wrong.
LINK_WARNING_S = 3.0


def _listens(endpoint: str, timeout_s: float = 1.0) -> bool | None:
    """Whether a TCP listener answers at ``proto/HOST:PORT`` (None: not an address we can try)."""
    try:
        host, port = endpoint.split("/", 1)[1].split("#")[0].rsplit(":", 1)
        with socket.create_connection((host.strip("[]"), int(port)), timeout=timeout_s):
            return True
    except ValueError:
        return None
    except OSError:
        return False


def link_problem(session: Any, connect: list[str], session_name: str, role: str = "bridge") -> str:
    """Why a session of ``role`` (``bridge``, ``hmi``) that connects to ``connect`` has not linked
    to the service of ``session_name``, in one line with the likeliest causes: nothing listens
    there (port), a peer that refused our link (credentials of another set, or not a coop-sim
    service), or a service of another session."""
    where = ", ".join(connect) or "no endpoint"
    if list(session.info.peers_zid()):
        others: list[str] = []
        try:  # the services online on that peer, by their liveliness tokens (queries allowed by the ACL)
            for reply in session.liveliness().get(f"coop/v1/*/{SERVICE_TOKEN}", timeout=1.0):
                if reply.ok is not None:
                    others.append(str(reply.ok.key_expr).split("/")[2])
        except Exception:  # zenoh's error (not imported here: zenoh_bus is its one importer); a diagnosis must not fail
            pass
        seen = f"the service there runs session {', '.join(repr(o) for o in sorted(set(others)))}" if others else "no service answered"
        return (
            f"linked to a Zenoh peer at {where} but not to a coop-sim service of session {session_name!r} ({seen}): "
            f"give the service's --session"
        )
    listening = [_listens(e) for e in connect]
    if any(listening):
        return (
            f"no Zenoh link to {where} (session {session_name!r}): a process listens there but refused the link; likeliest: "
            f"credentials from another set (on the service's PC: coop-sim credentials export --role {role}, then import the file "
            "here), or that port is not the coop-sim service's"
        )
    return (
        f"no Zenoh link to {where} (session {session_name!r}): nothing listens there; likeliest: a wrong port or host (the service "
        "prints its Zenoh endpoint at start), the service not started yet, or a firewall"
    )


def _tokens_elsewhere(session: Any, topic: str, session_name: str, wait_s: float = 0.5) -> list[str]:
    """The other sessions that hold a liveliness token of ``topic`` on the linked peers (a
    subscriber with history: the service's access-control list lets no liveliness query out)."""
    found: set[str] = set()
    try:
        sub = session.liveliness().declare_subscriber(f"coop/v1/*/{topic}", history=True)
    except Exception:  # zenoh's error (zenoh_bus is its one importer); a diagnosis must not fail
        return []
    try:
        deadline = time.monotonic() + wait_s
        while time.monotonic() < deadline:
            sample = sub.try_recv()
            if sample is None:
                time.sleep(0.02)
            elif (name := str(sample.key_expr).split("/")[2]) != session_name:
                found.add(name)
    finally:
        sub.undeclare()
    return sorted(found)


def wait_problem(session: Any, listen: list[str], session_name: str, *, bridge_missing: bool, hmi_linked: bool, viewer: bool) -> str:
    """Why the service listening on ``listen`` for session ``session_name`` still waits, in one line
    with the likeliest causes: nothing has linked (a port, credentials of another set, a firewall),
    or the peers that linked are of another session, or the HMI has no page open."""
    where = ", ".join(listen) or "no endpoint"
    if not list(session.info.peers_zid()):
        return (
            f"nothing has linked to {where} (session {session_name!r}); likeliest: the bridge or the HMI connects to another port or "
            "host (this endpoint is the one to give them), their credentials are from another set (this service refuses their link: "
            "on this PC coop-sim credentials export --role bridge and --role hmi, then import each file on its PC), or a firewall"
        )
    parts: list[str] = []
    if bridge_missing:
        others = _tokens_elsewhere(session, "bridge/*", session_name)
        parts.append(
            f"a bridge of session {', '.join(map(repr, others))} is linked, none of {session_name!r}: give the bridge --session {session_name}"
            if others
            else f"no eye-tracker bridge of session {session_name!r} (start one with --session {session_name})"
        )
    if not hmi_linked:
        others = _tokens_elsewhere(session, VIEWER_TOKEN, session_name)
        parts.append(
            f"an HMI page of session {', '.join(map(repr, others))} is open, none of {session_name!r}: give coop-sim hmi --session {session_name}"
            if others
            else f"no HMI of session {session_name!r} (start coop-sim hmi --session {session_name})"
        )
    elif not viewer:
        parts.append(f"the HMI of session {session_name!r} has no page open (open the address coop-sim hmi printed in a browser)")
    return f"linked to a Zenoh peer on {where} (session {session_name!r}) but " + "; ".join(parts or ["waiting"])


class Link(Protocol):
    """A session that links to a peer, as :class:`LinkWatch` asks it."""

    session_name: str

    def linked(self) -> bool: ...

    def link_problem(self) -> str: ...


class LinkWatch:
    """Says in one line (``say``) why ``link`` has not linked after ``after_s`` (the endpoint, the
    session, the likeliest causes), and once more when it links. A thread of its own: the process
    may be busy meanwhile (a bridge looking for its LSL streams, the HMI's event loop)."""

    def __init__(self, link: Link, say: Callable[[str], None], after_s: float = LINK_WARNING_S) -> None:
        self.link, self.after_s, self._say_line = link, after_s, say
        self._stop = threading.Event()
        self.said: list[str] = []
        self._thread = threading.Thread(target=self._run, name="link-watch", daemon=True)
        self._thread.start()

    def _say(self, line: str) -> None:
        self.said.append(line)
        self._say_line(line)

    def _run(self) -> None:
        if self._stop.wait(self.after_s) or self.link.linked():
            return
        self._say(self.link.link_problem())
        while not self._stop.wait(0.2):
            if self.link.linked():
                self._say(f"linked to the service of session {self.link.session_name!r}")
                return

    def stop(self) -> None:
        self._stop.set()
        self._thread.join(5)
