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

The links are TLS with certificates both ways (mutual TLS), so that a peer also knows whom it
connected to: a password proves the connecting peer to the listening one, never the other way
round, and a fake service squatting the port would otherwise be believed. Beside the file, in
``<file stem>.tls/`` (or ``COOP_SIM_ZENOH_TLS_DIR``), a private certificate authority's
certificate (``ca.pem``) and one certificate and key per role (``<role>.pem``,
``<role>.key.pem``): the service's may only serve (extended key usage ``serverAuth``), the
bridge's and the HMI's may only connect (``clientAuth``), so no one holding a bridge's or the
HMI's files can pose as the service. The authority's own key is never written: new certificates
mean a new directory (delete it; it is generated again, atomically, at first use).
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
ENV_TLS_DIR = "COOP_SIM_ZENOH_TLS_DIR"
#: The role whose certificate may serve (listen); the others may only connect.
SERVER_ROLE = "cosim"
TLS_VALID_DAYS = 3650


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


def tls_dir(path: Path | None = None) -> Path:
    env = os.environ.get(ENV_TLS_DIR)
    if env:
        return Path(env)
    path = path or credentials_file()
    return path.with_name(path.stem + ".tls")


def _write_tls(directory: Path) -> None:
    """A certificate authority and a certificate per role in ``directory`` (new, owner-only)."""
    import datetime

    from cryptography import x509
    from cryptography.hazmat.primitives import hashes, serialization
    from cryptography.hazmat.primitives.asymmetric import ec
    from cryptography.x509.oid import ExtendedKeyUsageOID, NameOID

    now = datetime.datetime.now(datetime.UTC) - datetime.timedelta(minutes=5)
    until = now + datetime.timedelta(days=TLS_VALID_DAYS)

    def name(cn: str) -> x509.Name:
        return x509.Name([x509.NameAttribute(NameOID.ORGANIZATION_NAME, "coop-sim"), x509.NameAttribute(NameOID.COMMON_NAME, cn)])

    def write(file: str, data: bytes) -> None:
        fd = os.open(directory / file, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o600)
        with os.fdopen(fd, "wb") as f:
            f.write(data)

    ca_key = ec.generate_private_key(ec.SECP256R1())
    ca_name = name(f"coop-sim local CA {secrets.token_hex(4)}")
    ca = (
        x509.CertificateBuilder().subject_name(ca_name).issuer_name(ca_name).public_key(ca_key.public_key())
        .serial_number(x509.random_serial_number()).not_valid_before(now).not_valid_after(until)
        .add_extension(x509.BasicConstraints(ca=True, path_length=0), critical=True)
        .add_extension(x509.KeyUsage(digital_signature=False, content_commitment=False, key_encipherment=False, data_encipherment=False,
                                     key_agreement=False, key_cert_sign=True, crl_sign=True, encipher_only=False, decipher_only=False),
                       critical=True)
        .sign(ca_key, hashes.SHA256())
    )  # fmt: skip
    write("ca.pem", ca.public_bytes(serialization.Encoding.PEM))
    for role in ROLES:
        key = ec.generate_private_key(ec.SECP256R1())
        usage = ExtendedKeyUsageOID.SERVER_AUTH if role == SERVER_ROLE else ExtendedKeyUsageOID.CLIENT_AUTH
        cert = (
            x509.CertificateBuilder().subject_name(name(role)).issuer_name(ca_name).public_key(key.public_key())
            .serial_number(x509.random_serial_number()).not_valid_before(now).not_valid_after(until)
            .add_extension(x509.BasicConstraints(ca=False, path_length=None), critical=True)
            .add_extension(x509.KeyUsage(digital_signature=True, content_commitment=False, key_encipherment=False, data_encipherment=False,
                                         key_agreement=False, key_cert_sign=False, crl_sign=False, encipher_only=False, decipher_only=False),
                           critical=True)
            .add_extension(x509.ExtendedKeyUsage([usage]), critical=False)
            .sign(ca_key, hashes.SHA256())
        )  # fmt: skip
        write(f"{role}.pem", cert.public_bytes(serialization.Encoding.PEM))
        write(
            f"{role}.key.pem",
            key.private_bytes(serialization.Encoding.PEM, serialization.PrivateFormat.PKCS8, serialization.NoEncryption()),
        )


def tls_files(role: str, path: Path | None = None, *, create: bool = True) -> dict[str, str]:
    """The TLS files of ``role``: ``ca`` (the authority's certificate), ``cert`` and ``key``
    (generated with the authority at first use if missing and ``create``)."""
    directory = tls_dir(path)
    if not (directory / "ca.pem").exists() and create and not os.environ.get(ENV_TLS_DIR):
        directory.parent.mkdir(parents=True, exist_ok=True, mode=0o700)
        tmp = directory.with_name(f".{directory.name}.{os.getpid()}.{secrets.token_hex(4)}.tmp")
        tmp.mkdir(mode=0o700)
        try:
            _write_tls(tmp)
            try:
                os.rename(tmp, directory)  # fails if another process was first: its directory counts
            except OSError:
                pass
        except OSError as exc:
            raise CredentialsError(
                f"cannot create the Zenoh TLS files in {directory} ({exc}); set {ENV_TLS_DIR} to a directory of them"
            ) from None
        finally:
            if tmp.exists():
                for f in tmp.iterdir():
                    f.unlink()
                tmp.rmdir()
    files = {"ca": directory / "ca.pem", "cert": directory / f"{role}.pem", "key": directory / f"{role}.key.pem"}
    missing = [str(f) for f in files.values() if not f.is_file()]
    if missing:
        other = (
            f"or unset {ENV_TLS_DIR} to use (or make) this machine's own"
            if os.environ.get(ENV_TLS_DIR)
            else f"or delete {directory} to generate new ones (then copy them to the other machines)"
        )
        raise CredentialsError(
            f"missing Zenoh TLS file(s) {', '.join(missing)}: copy the {role}'s files (ca.pem, {role}.pem, {role}.key.pem) from the "
            f"machine that made them into {directory}, {other}"
        )
    return {k: str(v) for k, v in files.items()}


def main() -> int:
    path = credentials_file()
    load(path)
    for role in ROLES:
        tls_files(role, path)
    print(f"Zenoh credentials: {path} and the TLS files in {tls_dir(path)} (owner-only; delete them to generate new ones)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
