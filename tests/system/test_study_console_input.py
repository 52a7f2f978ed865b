"""The study console's input: the console's real process on loopback, raw HTTP. ``--port 0``
prints the port it got; a bad port is refused by the parser; the console's output never has a
traceback."""

from __future__ import annotations

import http.client
import json
import re
import signal
import subprocess
import sys
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[2]
CLI = [sys.executable, "-m", "coop_sim.apps.cli"]


def study_file(folder: Path) -> Path:
    f = folder / "input.toml"
    f.write_text(
        f'name = "input"\nquestionnaire_dir = "{REPO / "studies" / "questionnaires"}"\n'
        '[factors]\nmode = ["automated", "cooperative"]\n[drives]\nscenarios = ["s2_sports_car"]\nset = ["duration_s=2"]\n'
        '[questionnaires]\nafter_drive = ["comfort"]\nafter_block = ["van_der_laan"]\n'
    )
    return f


class Console:
    """``coop-sim study console --port 0`` as a process; its port is the one it printed."""

    def __init__(self, folder: Path) -> None:
        self.log = folder / "console.log"
        cmd = [*CLI, "study", "console", str(study_file(folder)), "--out", str(folder / "out"), "--port", "0", "--runner", "headless"]
        self.proc = subprocess.Popen(cmd, cwd=REPO, stdout=subprocess.PIPE, stderr=open(self.log, "wb"), text=True)  # noqa: SIM115
        assert self.proc.stdout is not None
        line = self.proc.stdout.readline()  # printed once the port is bound
        found = re.search(r"http://127\.0\.0\.1:(\d+)/ \(experimenter\)", line)
        assert found, line + self.output()
        self.port = int(found[1])
        assert self.port != 0

    def request(self, method: str, path: str, body: bytes | None = None, headers: dict | None = None) -> tuple[int, bytes]:
        conn = http.client.HTTPConnection("127.0.0.1", self.port, timeout=60)
        try:
            conn.request(method, path, body=body, headers=headers or {})
            r = conn.getresponse()
            return r.status, r.read()
        finally:
            conn.close()

    def post(self, path: str, body: object) -> tuple[int, dict]:
        status, raw = self.request("POST", path, json.dumps(body).encode(), {"Content-Type": "application/json"})
        return status, json.loads(raw)

    def state(self) -> dict:
        return json.loads(self.request("GET", "/api/state")[1])

    def output(self) -> str:
        return self.log.read_text(errors="replace")

    def stop(self) -> None:
        self.proc.send_signal(signal.SIGINT)
        try:
            self.proc.wait(timeout=60)
        except subprocess.TimeoutExpired:
            self.proc.kill()
            self.proc.wait()


@pytest.fixture
def console(tmp_path):
    c = Console(tmp_path)
    try:
        yield c
    finally:
        c.stop()
    assert "Traceback" not in c.output(), c.output()


def test_port_0_is_a_free_port_and_the_console_prints_it(console: Console) -> None:
    assert console.state()["study"] == "input"  # at the port printed (Console read it)


@pytest.mark.parametrize(("port", "words"), [("-1", "'-1' is not a TCP port: give 0..65535"), ("70000", "'70000' is not a TCP port")])
def test_a_port_out_of_range_is_refused_by_the_parser(tmp_path, port: str, words: str) -> None:
    cmd = [*CLI, "study", "console", str(study_file(tmp_path)), "--out", str(tmp_path / "out"), "--port", port]
    done = subprocess.run(cmd, cwd=REPO, capture_output=True, text=True, timeout=120)
    assert done.returncode == 2 and words in done.stderr and "Traceback" not in done.stderr, done.stderr
    assert len(done.stderr.strip().splitlines()) == 1, done.stderr
