"""The Zenoh credentials, one file per role: a set made once, atomically, owner-only (one private
authority; only the service's certificate may serve), a role's file exported and imported alone,
and a PC with one role's file unable to be another role."""

from __future__ import annotations

import json
import threading
from pathlib import Path

import pytest
from cryptography import x509
from cryptography.x509.oid import ExtendedKeyUsageOID, NameOID

from coop_sim.transport import credentials


@pytest.fixture
def folder(tmp_path, monkeypatch) -> Path:
    path = tmp_path / "cfg" / "zenoh"
    monkeypatch.setenv(credentials.ENV_DIR, str(path))
    return path


def test_a_set_is_a_file_per_role_of_one_authority_and_only_the_service_may_serve(folder) -> None:
    assert credentials.make() and not credentials.make(), "made once, then kept"
    assert sorted(p.name for p in folder.iterdir()) == ["bridge.json", "cosim.json", "hmi.json"]
    assert folder.stat().st_mode & 0o077 == 0 and all(p.stat().st_mode & 0o077 == 0 for p in folder.iterdir())
    files = {r: json.loads((folder / f"{r}.json").read_text()) for r in credentials.ROLES}
    passwords = {r: f["password"] for r, f in files.items()}
    assert len(set(passwords.values())) == 3
    assert files["cosim"]["users"] == {"bridge": passwords["bridge"], "hmi": passwords["hmi"]}, "the service checks the others"
    for role in ("bridge", "hmi"):
        text = (folder / f"{role}.json").read_text()
        others = [r for r in credentials.ROLES if r != role]
        assert not any(passwords[r] in text for r in others), f"the {role}'s file holds no other role's password"
        assert not any(files[r]["key_pem"] in text for r in others), f"the {role}'s file holds no other role's key"
    ca = x509.load_pem_x509_certificate(files["cosim"]["ca_pem"].encode())
    assert ca.extensions.get_extension_for_class(x509.BasicConstraints).value.ca
    for role, f in files.items():
        assert f["ca_pem"] == files["cosim"]["ca_pem"], "one authority"
        cert = x509.load_pem_x509_certificate(f["cert_pem"].encode())
        cert.verify_directly_issued_by(ca)  # raises if not signed by the authority
        assert cert.subject.get_attributes_for_oid(NameOID.COMMON_NAME)[0].value == role
        usage = set(cert.extensions.get_extension_for_class(x509.ExtendedKeyUsage).value)
        assert usage == ({ExtendedKeyUsageOID.SERVER_AUTH} if role == "cosim" else {ExtendedKeyUsageOID.CLIENT_AUTH}), role
    assert "PRIVATE KEY" not in files["cosim"]["ca_pem"], "the authority's key is never written"


def test_zenoh_reads_files_written_from_the_role_file_owner_only(folder) -> None:
    tls = credentials.tls_files("bridge")
    assert {k: Path(v).name for k, v in tls.items()} == {"ca": "ca.pem", "cert": "cert.pem", "key": "key.pem"}
    assert Path(tls["key"]).parent == folder / "bridge.tls" and Path(tls["key"]).parent.stat().st_mode & 0o077 == 0
    role = json.loads((folder / "bridge.json").read_text())
    assert all(Path(tls[k]).read_text() == role[f"{k}_pem"] and Path(tls[k]).stat().st_mode & 0o077 == 0 for k in tls)
    users = credentials.dictionary_file()
    assert users.read_text().splitlines() == [f"bridge:{role['password']}", f"hmi:{credentials.password('hmi')}"]
    assert users.stat().st_mode & 0o077 == 0


def test_processes_starting_together_agree_on_one_set(folder) -> None:
    got: list[str] = []
    errors: list[BaseException] = []

    def make() -> None:
        try:
            got.append(credentials.load("bridge").ca_pem)
        except BaseException as exc:  # reported below
            errors.append(exc)

    threads = [threading.Thread(target=make) for _ in range(4)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert not errors and len(set(got)) == 1
    assert not [p for p in folder.parent.iterdir() if p.name.endswith(".tmp")], "no temporary folder left"


def test_a_role_file_exported_and_imported_alone_is_that_role_and_nothing_more(folder, tmp_path) -> None:
    credentials.make()
    out = credentials.export("bridge", tmp_path / "bridge-for-the-tracker.json")
    assert out.stat().st_mode & 0o077 == 0
    tracker = tmp_path / "tracker-pc"
    placed = credentials.import_file(out, tracker)
    assert placed == tracker / "bridge.json" and sorted(p.name for p in tracker.iterdir()) == ["bridge.json"]
    assert credentials.load("bridge", tracker) == credentials.load("bridge")
    for role in ("cosim", "hmi"):  # never made here: the folder holds a role's file already
        with pytest.raises(credentials.CredentialsError, match=rf"no Zenoh credentials of the {role} .*credentials export --role {role}"):
            credentials.load(role, tracker)
    assert sorted(p.name for p in tracker.iterdir()) == ["bridge.json"]


def test_a_file_that_is_not_a_roles_is_refused_with_what_to_do(folder, tmp_path) -> None:
    credentials.make()
    hmi = json.loads((folder / "hmi.json").read_text())
    cases = {
        "not JSON": ("{", r"not a coop-sim credentials file"),
        "another schema": (json.dumps({**hmi, "schema": "x"}), r"not a coop-sim credentials file"),
        "no key": (json.dumps({k: v for k, v in hmi.items() if k != "key_pem"}), r"key_pem missing or damaged"),
    }
    for name, (text, match) in cases.items():
        bad = tmp_path / f"{name}.json"
        bad.write_text(text)
        with pytest.raises(credentials.CredentialsError, match=match):
            credentials.import_file(bad, tmp_path / "pc")
    (folder / "bridge.json").write_text((folder / "hmi.json").read_text())  # the HMI's file under the bridge's name
    with pytest.raises(credentials.CredentialsError, match=r"holds the hmi's credentials, not the bridge's"):
        credentials.load("bridge")


def test_the_command_makes_exports_and_imports(folder, tmp_path, capsys) -> None:
    assert credentials.main(["make"]) == 0 and "made in" in capsys.readouterr().out
    assert credentials.main(["export", "--role", "hmi", "--out", str(tmp_path / "hmi.json")]) == 0
    assert credentials.main(["import", str(tmp_path / "hmi.json")]) == 0
    assert credentials.main(["export", "--role", "hmi", "--out", str(tmp_path / "no" / "such" / "dir" / "x.json")]) == 2
    assert credentials.main(["import", str(tmp_path / "missing.json")]) == 2
    assert "cannot read it" in capsys.readouterr().err


def test_an_old_single_credentials_file_is_named_as_such(tmp_path, monkeypatch) -> None:
    old = tmp_path / "zenoh-credentials.json"
    old.write_text("{}")
    monkeypatch.setenv(credentials.ENV_DIR, str(old))
    with pytest.raises(credentials.CredentialsError, match="is a file: it names the folder"):
        credentials.load("bridge")


def test_a_file_readable_by_others_is_refused_as_ssh_does(folder) -> None:
    credentials.make()
    (folder / "bridge.json").chmod(0o644)
    with pytest.raises(credentials.CredentialsError, match=r"readable or writable by others \(mode 644\).*chmod 600"):
        credentials.load("bridge")
    (folder / "bridge.json").chmod(0o600)
    assert credentials.load("bridge").role == "bridge"


def test_a_certificate_truncated_after_its_first_line_is_refused_at_import(folder, tmp_path) -> None:
    credentials.make()
    role = json.loads((folder / "bridge.json").read_text())
    for field in ("ca_pem", "cert_pem", "key_pem"):
        bad = tmp_path / f"{field}.json"
        bad.write_text(json.dumps({**role, field: role[field].splitlines()[0] + "\n"}))  # "-----BEGIN ...-----" alone
        with pytest.raises(credentials.CredentialsError, match=rf"{field} .*damaged"):
            credentials.import_file(bad, tmp_path / "pc")
