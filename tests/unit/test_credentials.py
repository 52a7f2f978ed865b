"""The Zenoh credentials: passwords and the TLS files (a private authority, one certificate per
role, the service's alone able to serve), made once, atomically, owner-only."""

from __future__ import annotations

import threading
from pathlib import Path

import pytest
from cryptography import x509
from cryptography.x509.oid import ExtendedKeyUsageOID

from coop_sim.transport import credentials


@pytest.fixture
def creds(tmp_path, monkeypatch) -> Path:
    path = tmp_path / "cfg" / "zenoh-credentials.json"
    monkeypatch.setenv(credentials.ENV_FILE, str(path))
    monkeypatch.delenv(credentials.ENV_TLS_DIR, raising=False)
    return path


def test_each_role_gets_a_certificate_of_one_authority_and_only_the_service_may_serve(creds) -> None:
    files = {r: credentials.tls_files(r) for r in credentials.ROLES}
    directory = credentials.tls_dir()
    assert directory == creds.with_name("zenoh-credentials.tls")
    assert {f.name for f in directory.iterdir()} == {"ca.pem", *(f"{r}{e}" for r in credentials.ROLES for e in (".pem", ".key.pem"))}
    assert directory.stat().st_mode & 0o077 == 0 and all(f.stat().st_mode & 0o077 == 0 for f in directory.iterdir())
    ca = x509.load_pem_x509_certificate(Path(files["cosim"]["ca"]).read_bytes())
    assert ca.extensions.get_extension_for_class(x509.BasicConstraints).value.ca
    for role, f in files.items():
        cert = x509.load_pem_x509_certificate(Path(f["cert"]).read_bytes())
        cert.verify_directly_issued_by(ca)  # raises if not signed by the authority
        usage = set(cert.extensions.get_extension_for_class(x509.ExtendedKeyUsage).value)
        assert usage == ({ExtendedKeyUsageOID.SERVER_AUTH} if role == "cosim" else {ExtendedKeyUsageOID.CLIENT_AUTH}), role
        assert not cert.extensions.get_extension_for_class(x509.BasicConstraints).value.ca
    before = Path(files["hmi"]["cert"]).read_bytes()
    assert Path(credentials.tls_files("hmi")["cert"]).read_bytes() == before, "made once, then read"


def test_processes_starting_together_agree_on_one_authority(creds) -> None:
    got: list[bytes] = []
    errors: list[BaseException] = []

    def make() -> None:
        try:
            got.append(Path(credentials.tls_files("bridge")["ca"]).read_bytes())
        except BaseException as exc:  # reported below
            errors.append(exc)

    threads = [threading.Thread(target=make) for _ in range(4)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert not errors and len(set(got)) == 1
    assert not [p for p in creds.parent.iterdir() if p.name.endswith(".tmp")], "no temporary directory left"


def test_a_copied_directory_missing_a_file_names_the_files_and_what_to_do(creds, tmp_path, monkeypatch) -> None:
    credentials.tls_files("bridge")
    copy = tmp_path / "copy"
    copy.mkdir()
    (copy / "ca.pem").write_bytes((credentials.tls_dir() / "ca.pem").read_bytes())
    monkeypatch.setenv(credentials.ENV_TLS_DIR, str(copy))
    with pytest.raises(
        credentials.CredentialsError,
        match=r"bridge\.pem.*copy the bridge's files \(ca\.pem, bridge\.pem, bridge\.key\.pem\).*unset COOP_SIM_ZENOH_TLS_DIR",
    ):
        credentials.tls_files("bridge")
    assert sorted(p.name for p in copy.iterdir()) == ["ca.pem"], "a directory given by the environment is never filled in"
