"""The Zenoh credentials, one file per role: its password, the private authority's certificate,
its own certificate and key.

The co-simulation service (``cosim``), the eye-tracker bridge (``bridge``) and the HMI web service
(``hmi``) authenticate with Zenoh's user/password scheme (a challenge and response: the password
never crosses the wire) on TLS links with certificates both ways (mutual TLS), so that a peer also
knows whom it connected to: a password proves the connecting peer to the listening one, never the
other way round, and a fake service squatting the port would otherwise be believed. The usernames
are in ``services/<role>.json5``.

Each role's credentials are one JSON file, ``<role>.json``, in the credentials folder
(``COOP_SIM_ZENOH_CREDENTIALS`` if set, else ``$XDG_CONFIG_HOME/coop-sim/zenoh``, i.e.
``~/.config/coop-sim/zenoh``), owner-only::

    {"schema": "coop-sim.zenoh-credentials/1", "role": "bridge", "password": "...",
     "ca_pem": "...", "cert_pem": "...", "key_pem": "..."}

The service's file also holds ``users``, the passwords of the bridge and the HMI: Zenoh checks a
connecting peer against a dictionary of passwords, so the listening side must know them. A PC
needs only its own role's file (the eye-tracker PC ``bridge.json``; the HMI PC ``hmi.json``, and
``bridge.json`` too when its driver view is an input device). ``coop-sim credentials make``
(``make install``) writes all three, atomically, on the machine that runs the service; ``coop-sim
credentials export --role R --out FILE`` copies one out, ``coop-sim credentials import FILE``
puts it in place on the role's PC. A process on loopback makes the set at first use if the folder
holds none; a process with its own ``--zenoh-config`` (a LAN set-up) never makes one: a missing
file is an error that says where to get it.

The certificates: the service's may only serve (extended key usage ``serverAuth``), the bridge's and
the HMI's may only connect (``clientAuth``), so no one holding a bridge's or the HMI's file can pose
as the service. The authority's own key is never written: new certificates mean a new set (delete
the folder; it is made again). Zenoh reads certificates and the users' dictionary from files: they
are written from the role's file beside it (``<role>.tls/``, ``cosim.users``), owner-only.
"""

from __future__ import annotations

import argparse
import json
import os
import secrets
import shutil
import sys
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from coop_sim import atomic
from coop_sim.contracts.errors import CoopSimError
from coop_sim.paths import user_config_dir

ROLES = ("cosim", "bridge", "hmi")
ENV_DIR = "COOP_SIM_ZENOH_CREDENTIALS"
SCHEMA = "coop-sim.zenoh-credentials/1"
#: The role whose certificate may serve (listen); the others may only connect.
SERVER_ROLE = "cosim"
TLS_VALID_DAYS = 3650
_PEMS = ("ca_pem", "cert_pem", "key_pem")


class CredentialsError(CoopSimError):
    """A role's credentials are missing or not ours; the message says what to do."""


@dataclass(frozen=True, slots=True, kw_only=True)
class RoleCredentials:
    """One role's file: ``users`` (the service's only) are the passwords it accepts, by role."""

    role: str
    password: str
    ca_pem: str
    cert_pem: str
    key_pem: str
    users: dict[str, str] = field(default_factory=dict)

    def as_json(self) -> dict[str, Any]:
        out: dict[str, Any] = {"schema": SCHEMA, "role": self.role, "password": self.password}
        out |= {k: getattr(self, k) for k in _PEMS}
        return out | ({"users": self.users} if self.users else {})


def credentials_dir() -> Path:
    env = os.environ.get(ENV_DIR)
    path = Path(env) if env else user_config_dir() / "zenoh"
    if path.is_file():
        raise CredentialsError(f"{ENV_DIR}={path} is a file: it names the folder of the roles' files (cosim.json, bridge.json, hmi.json)")
    return path


def role_file(role: str, directory: Path | None = None) -> Path:
    if role not in ROLES:
        raise CredentialsError(f"no role {role!r}: the roles are {', '.join(ROLES)}")
    return (directory or credentials_dir()) / f"{role}.json"


def _write_private(path: Path, data: bytes) -> None:
    """Write ``path`` owner-only, atomically (a reader sees the old file or the new one)."""
    with atomic.replacing(path) as tmp, os.fdopen(os.open(tmp, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o600), "wb") as f:
        f.write(data)


def _dump(creds: RoleCredentials) -> bytes:
    return (json.dumps(creds.as_json(), indent=1) + "\n").encode()


def make(directory: Path | None = None) -> bool:
    """Write a new set (one authority, a file per role) into the folder unless it holds a role's
    file already; True if this call made it (processes starting together agree on one set)."""
    d = directory or credentials_dir()
    if any(role_file(r, d).exists() for r in ROLES):
        return False
    d.parent.mkdir(parents=True, exist_ok=True, mode=0o700)
    tmp = d.with_name(f".{d.name}.{os.getpid()}.{secrets.token_hex(4)}.tmp")
    tmp.mkdir(mode=0o700)
    try:
        for creds in new_set():
            _write_private(tmp / f"{creds.role}.json", _dump(creds))
        try:
            os.rename(tmp, d)  # onto a missing or empty folder only: if another process was first, its set counts
        except OSError as exc:
            if not any(role_file(r, d).exists() for r in ROLES):
                raise CredentialsError(
                    f"cannot make the Zenoh credentials in {d} ({exc.strerror or exc}): it is not empty; delete it to make new "
                    f"ones, or set {ENV_DIR} to another folder"
                ) from None
            return False
    finally:
        if tmp.exists():
            shutil.rmtree(tmp)
    return True


def new_set() -> list[RoleCredentials]:
    """A private authority's certificate for every role (its key dropped) and a password each."""
    import datetime

    from cryptography import x509
    from cryptography.hazmat.primitives import hashes, serialization
    from cryptography.hazmat.primitives.asymmetric import ec
    from cryptography.x509.oid import ExtendedKeyUsageOID, NameOID

    now = datetime.datetime.now(datetime.UTC) - datetime.timedelta(minutes=5)
    until = now + datetime.timedelta(days=TLS_VALID_DAYS)

    def name(cn: str) -> x509.Name:
        return x509.Name([x509.NameAttribute(NameOID.ORGANIZATION_NAME, "coop-sim"), x509.NameAttribute(NameOID.COMMON_NAME, cn)])

    def pem(cert: x509.Certificate) -> str:
        return cert.public_bytes(serialization.Encoding.PEM).decode()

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
    passwords = {role: secrets.token_urlsafe(32) for role in ROLES}
    out = []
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
        key_pem = key.private_bytes(serialization.Encoding.PEM, serialization.PrivateFormat.PKCS8, serialization.NoEncryption()).decode()
        users = {r: passwords[r] for r in ROLES if r != SERVER_ROLE} if role == SERVER_ROLE else {}
        out.append(RoleCredentials(role=role, password=passwords[role], ca_pem=pem(ca), cert_pem=pem(cert), key_pem=key_pem, users=users))
    return out


def _missing(role: str, path: Path) -> CredentialsError:
    return CredentialsError(
        f"no Zenoh credentials of the {role} ({path}): on the PC that holds them (the simulator's) run `coop-sim credentials export "
        f"--role {role} --out {role}.json`, copy the file here and run `coop-sim credentials import {role}.json` (on that PC itself, "
        "`coop-sim credentials make` makes them)"
    )


def parse(text: str, origin: str, role: str | None = None) -> RoleCredentials:
    """A role's file from its text (``role``: the role it must be); a clear error if it is not one."""
    fix = "export it again from the PC that made the credentials (coop-sim credentials export)"
    try:
        data = json.loads(text)
    except ValueError as exc:
        raise CredentialsError(f"{origin}: not a coop-sim credentials file ({exc}); {fix}") from None
    if not isinstance(data, dict) or data.get("schema") != SCHEMA or data.get("role") not in ROLES:
        raise CredentialsError(f"{origin}: not a coop-sim credentials file (no schema {SCHEMA!r} and role); {fix}")
    if role is not None and data["role"] != role:
        raise CredentialsError(f"{origin} holds the {data['role']}'s credentials, not the {role}'s; import the {role}'s file")
    bad = [k for k in ("password", *_PEMS) if not isinstance(data.get(k), str) or not data[k]]
    if bad or len(data["password"]) < 16 or not all(data[k].startswith("-----BEGIN ") for k in _PEMS):
        raise CredentialsError(f"{origin}: {', '.join(bad) or 'a password of 16+ characters and PEM blocks'} missing or damaged; {fix}")
    if (damage := _damage(data)) is not None:
        raise CredentialsError(f"{origin}: {damage}; {fix}")
    users = data.get("users") or {}
    if data["role"] == SERVER_ROLE and set(users) != set(ROLES) - {SERVER_ROLE}:
        raise CredentialsError(f"{origin}: the service's file must hold the passwords of {', '.join(ROLES[1:])} (users); {fix}")
    return RoleCredentials(role=data["role"], password=data["password"], users=dict(users), **{k: data[k] for k in _PEMS})


def _damage(data: dict[str, Any]) -> str | None:
    """What is wrong with a role file's certificates and key (None: they parse, the key is the
    certificate's, and the authority issued it). Checked when a process loads its file, so that a
    damaged one is named at start, not seen later as a peer that never connects (TLS fails quietly)."""
    from cryptography import x509
    from cryptography.exceptions import InvalidSignature
    from cryptography.hazmat.primitives import serialization

    try:
        ca = x509.load_pem_x509_certificate(data["ca_pem"].encode())
    except ValueError as exc:
        return f"ca_pem (the authority's certificate) is damaged ({exc})"
    try:
        cert = x509.load_pem_x509_certificate(data["cert_pem"].encode())
    except ValueError as exc:
        return f"cert_pem (the {data['role']}'s certificate) is damaged ({exc})"
    try:
        key = serialization.load_pem_private_key(data["key_pem"].encode(), password=None)
    except (ValueError, TypeError) as exc:
        return f"key_pem (the {data['role']}'s private key) is damaged ({exc})"
    raw = serialization.Encoding.DER, serialization.PublicFormat.SubjectPublicKeyInfo
    if key.public_key().public_bytes(*raw) != cert.public_key().public_bytes(*raw):
        return "key_pem is not the key of cert_pem"
    try:
        cert.verify_directly_issued_by(ca)
    except (ValueError, TypeError, InvalidSignature) as exc:
        return f"cert_pem was not issued by ca_pem ({type(exc).__name__}: {exc})"
    return None


def load(role: str, directory: Path | None = None, *, create: bool = True) -> RoleCredentials:
    """``role``'s credentials from its file (``create``: the set made first if the folder holds none)."""
    path = role_file(role, directory)
    if create and not path.exists():
        make(path.parent)
    try:
        mode = path.stat().st_mode
        text = path.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise _missing(role, path) from None
    except OSError as exc:
        raise CredentialsError(f"{path}: cannot read it ({exc.strerror or exc}); it must be readable by this user") from None
    if mode & 0o077:  # as ssh refuses a private key others can read: its password and key are the role's identity
        raise CredentialsError(
            f"{path}: readable or writable by others (mode {mode & 0o777:o}); its password and key must be the owner's only: "
            f"chmod 600 {path}"
        )
    return parse(text, str(path), role)


def password(role: str, directory: Path | None = None, *, create: bool = True) -> str:
    return load(role, directory, create=create).password


def _derived(path: Path, text: str) -> Path:
    """``path`` holding ``text`` (rewritten only if it differs), owner-only."""
    if not path.exists() or path.read_text() != text:
        _write_private(path, text.encode())
    return path


def tls_files(role: str, directory: Path | None = None, *, create: bool = True) -> dict[str, str]:
    """The paths of ``role``'s TLS files for Zenoh: ``ca`` (the authority's certificate), ``cert``
    and ``key``, written from its credentials file into ``<role>.tls/`` beside it."""
    creds = load(role, directory, create=create)
    folder = role_file(role, directory).with_suffix(".tls")
    folder.mkdir(mode=0o700, exist_ok=True)
    return {k.removesuffix("_pem"): str(_derived(folder / f"{k.removesuffix('_pem')}.pem", getattr(creds, k))) for k in _PEMS}


def dictionary_file(directory: Path | None = None, *, create: bool = True) -> Path:
    """The ``user:password`` dictionary the listening service checks peers against (from its file)."""
    creds = load(SERVER_ROLE, directory, create=create)
    text = "".join(f"{user}:{pw}\n" for user, pw in sorted(creds.users.items()))
    return _derived(role_file(SERVER_ROLE, directory).with_name(f"{SERVER_ROLE}.users"), text)


def export(role: str, out: Path, directory: Path | None = None) -> Path:
    """Copy ``role``'s file to ``out`` (owner-only), for the role's PC."""
    creds = load(role, directory)
    try:
        _write_private(out, _dump(creds))
    except OSError as exc:
        raise CredentialsError(f"--out {out}: cannot write it ({exc.strerror or exc}); give a file in an existing folder") from None
    return out


def import_file(file: Path, directory: Path | None = None) -> Path:
    """Put a role's file (from ``export``) in place in this PC's credentials folder (owner-only)."""
    try:
        creds = parse(file.read_text(encoding="utf-8"), str(file))
    except OSError as exc:
        raise CredentialsError(f"{file}: cannot read it ({exc.strerror or exc})") from None
    dest = role_file(creds.role, directory)
    dest.parent.mkdir(parents=True, exist_ok=True, mode=0o700)
    _write_private(dest, _dump(creds))
    return dest


def main(argv: list[str] | None = None) -> int:
    """``coop-sim credentials make|export|import`` (``python -m coop_sim.transport.credentials``: make)."""
    ap = argparse.ArgumentParser(prog="coop-sim credentials", description="The Zenoh credentials, one file per role.")
    sub = ap.add_subparsers(dest="action", required=True)
    sub.add_parser("make", help="make the three roles' files on this PC (the simulator's) unless there are some")
    ex = sub.add_parser("export", help="copy one role's file out, for the PC of that role")
    ex.add_argument("--role", required=True, choices=ROLES, help="whose file")
    ex.add_argument("--out", required=True, type=Path, help="the file to write (owner-only); copy it over a trusted channel")
    im = sub.add_parser("import", help="put a role's file (from export) in place on this PC")
    im.add_argument("file", type=Path, help="the role's file")
    args = ap.parse_args(["make"] if argv is None else argv)
    d = credentials_dir()
    try:
        if args.action == "make":
            made = make(d)
            have = [r for r in ROLES if role_file(r, d).exists()]
            print(f"Zenoh credentials {'made' if made else 'kept'} in {d}: {', '.join(f'{r}.json' for r in have)} (owner-only)")
        elif args.action == "export":
            print(
                f"{export(args.role, args.out, d)}: the {args.role}'s credentials; on its PC: coop-sim credentials import {args.out.name}"
            )
        else:
            print(f"{import_file(args.file, d)}: in place")
    except CredentialsError as exc:
        print(f"coop-sim credentials: error: {exc}", file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":
    sys.exit(main())
