"""Why a Zenoh session has not linked to the co-simulation service, in one line: told apart by
what the session sees (a peer or none) and whether anything listens on the endpoint. Takes the
session of :mod:`coop_sim.transport.zenoh_bus` (the one zenoh importer) as an argument."""

from __future__ import annotations

import socket
from typing import Any

from coop_sim.contracts.wire import SERVICE_TOKEN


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


def link_problem(session: Any, connect: list[str], session_name: str) -> str:
    """Why a session that connects to ``connect`` has not linked to the service of
    ``session_name``, in one line with the likeliest causes: nothing listens there (port), a peer
    that refused our link (credentials of another set, or not a coop-sim service), or a service of
    another session."""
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
            "credentials from another set (on the service's PC: coop-sim credentials export --role bridge, then import the file "
            "here), or that port is not the coop-sim service's"
        )
    return (
        f"no Zenoh link to {where} (session {session_name!r}): nothing listens there; likeliest: a wrong port or host (the service "
        "prints its Zenoh endpoint at start), the service not started yet, or a firewall"
    )
