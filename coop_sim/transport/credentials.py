"""The Zenoh credentials of the three processes: one user and a random password per role.

The co-simulation service (``cosim``), the eye-tracker bridge (``bridge``) and the HMI web service
(``hmi``) authenticate with Zenoh's user/password scheme (a challenge and response: the password
never crosses the wire). The usernames are in ``services/<role>.json5``; the passwords are read

1. from ``COOP_SIM_ZENOH_PASSWORD_<ROLE>`` (e.g. ``COOP_SIM_ZENOH_PASSWORD_BRIDGE``) if set, else
2. from the credentials file: ``COOP_SIM_ZENOH_CREDENTIALS`` if set, else
   ``$XDG_CONFIG_HOME/coop-sim/zenoh-credentials.json`` (``~/.config/...``), a JSON object
   ``{"cosim": "...", "bridge": "...", "hmi": "..."}`` readable by its owner only.

The file is generated at first use (``make install`` does it too: ``python -m
coop_sim.transport.credentials``), atomically, so processes starting together agree on one. It is
never in the repository. The service also needs the users' dictionary (``user:password`` lines):
it is written beside the file, owner-only, when the service starts.
"""

from __future__ import annotations

import json
import os
import secrets
import sys
from pathlib import Path

from coop_sim.contracts.errors import CoopSimError

ROLES = ("cosim", "bridge", "hmi")
ENV_FILE = "COOP_SIM_ZENOH_CREDENTIALS"
ENV_PASSWORD = "COOP_SIM_ZENOH_PASSWORD_{}"


class CredentialsError(CoopSimError):
    """The credentials file cannot be read or is not ours; the message says what to do."""


def credentials_file() -> Path:
    env = os.environ.get(ENV_FILE)
    if env:
        return Path(env)
    base = Path(os.environ.get("XDG_CONFIG_HOME") or Path.home() / ".config")
    return base / "coop-sim" / "zenoh-credentials.json"


def _create(path: Path) -> None:
    """Write fresh passwords to ``path`` unless it exists (atomic: the first writer wins)."""
    path.parent.mkdir(parents=True, exist_ok=True, mode=0o700)
    tmp = path.with_name(f".{path.name}.{os.getpid()}.{secrets.token_hex(4)}.tmp")
    fd = os.open(tmp, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o600)
    try:
        with os.fdopen(fd, "w") as f:
            json.dump({role: secrets.token_urlsafe(32) for role in ROLES}, f)
            f.write("\n")
        try:
            os.link(tmp, path)  # fails if another process was first: its file counts
        except FileExistsError:
            pass
    finally:
        tmp.unlink(missing_ok=True)


def load(path: Path | None = None, *, create: bool = True) -> dict[str, str]:
    """The passwords by role (the file created first if missing and ``create``)."""
    path = path or credentials_file()
    if not path.exists() and create:
        try:
            _create(path)
        except OSError as exc:
            raise CredentialsError(f"cannot create the Zenoh credentials file {path} ({exc}); set {ENV_FILE} to a writable path") from None
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise CredentialsError(f"no Zenoh credentials file {path}; run `python -m coop_sim.transport.credentials` to create one") from None
    except (OSError, ValueError) as exc:
        raise CredentialsError(
            f"the Zenoh credentials file {path} is unreadable ({exc}); delete it (new ones are generated) or set {ENV_FILE}"
        ) from None
    if not isinstance(data, dict):
        raise CredentialsError(f"the Zenoh credentials file {path} is not a JSON object of role -> password; delete it to regenerate")
    out = {}
    for role in ROLES:
        pw = os.environ.get(ENV_PASSWORD.format(role.upper())) or data.get(role)
        if not isinstance(pw, str) or len(pw) < 16:
            raise CredentialsError(
                f"the Zenoh credentials file {path} has no password of 16+ characters for {role!r}; delete it to regenerate"
            )
        out[role] = pw
    return out


def password(role: str, path: Path | None = None) -> str:
    env = os.environ.get(ENV_PASSWORD.format(role.upper()))
    return env if env else load(path)[role]


def dictionary_file(users: dict[str, str], path: Path | None = None) -> Path:
    """The ``user:password`` dictionary the listening service checks peers against (owner-only)."""
    path = path or credentials_file()
    out = path.with_name(path.stem + ".users")
    text = "".join(f"{user}:{pw}\n" for user, pw in users.items())
    if not out.exists() or out.read_text() != text:
        tmp = out.with_name(f".{out.name}.{os.getpid()}.tmp")
        fd = os.open(tmp, os.O_WRONLY | os.O_CREAT | os.O_TRUNC, 0o600)
        with os.fdopen(fd, "w") as f:
            f.write(text)
        os.replace(tmp, out)
    return out


def main() -> int:
    path = credentials_file()
    load(path)
    print(f"Zenoh credentials: {path} (owner-only; delete it to generate new ones)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
