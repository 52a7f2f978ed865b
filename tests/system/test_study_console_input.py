"""The study console refuses what it cannot take: the console's real process on loopback, real
drives (headless runner), raw HTTP. Each reported bad request is refused with a 4xx and one line
that says why, and changes nothing; a fuzz over every endpoint never gets a 5xx; the console's
output never has a traceback. ``--port 0`` prints the port it got; a bad port is refused by the
parser."""

from __future__ import annotations

import http.client
import json
import re
import signal
import subprocess
import sys
from pathlib import Path

import pyarrow.parquet as pq
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from tests.helpers import wait_until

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


def refused(c: Console, path: str, body: object, words: str) -> None:
    status, answer = c.post(path, body)
    assert status == 400 and words in answer["error"], (path, body, status, answer)


def test_bad_requests_are_refused_with_the_reason_and_change_nothing(console: Console) -> None:
    c = console
    assert c.post("/api/open", {"code": "P01"})[0] == 200
    before = c.state()
    # answers for a drive not driven yet
    comfort = {"participant": "P01", "drive": 1, "questionnaire": "comfort", "positions": {"1": 4}}
    refused(c, "/api/answers", comfort, "drive 1 is planned: its questionnaires are answered once it is done")
    # a drive that is not a whole number does not start drive 1
    for drive in (1.5, True, "1", 1.0):
        refused(c, "/api/start", {"drive": drive}, "drive: expected a whole number")
    refused(c, "/api/start", {"drive": 99}, "drive 99: participant P01 has drives 1..")
    for raw, words in ((b'{"drive": 1e400}', "drive: expected a whole number"), (b'{"drive": NaN}', "expected a JSON object"),
                       (b'{"drive": 1' + b"0" * 5000 + b"}", "expected a JSON object"), (b"[" * 30_000 + b"]" * 30_000, "nested more than 4 deep"),
                       (b'{"a": ' * 10 + b"1" + b"}" * 10, "nested more than 4 deep"), (b"\xff\xfe", "expected a JSON object")):  # fmt: skip
        status, answer = c.request("POST", "/api/start", raw, {"Content-Type": "application/json"})
        assert status == 400 and words in json.loads(answer)["error"], (raw[:40], status, answer)
    status, answer = c.request("POST", "/api/note", json.dumps({"text": "x" * 70_000}).encode())
    assert status == 413 and "more than 64 KiB" in json.loads(answer)["error"], (status, answer)
    refused(c, "/api/note", {"text": "x" * 2001}, "text: 2001 characters, at most 2000")
    refused(c, "/api/note", {"text": ["a note"]}, "text: expected a text")
    refused(c, "/api/open", {"code": 7}, "code: expected a text")
    assert c.state() == before, "nothing changed"
    # a drive done: its answers
    assert c.post("/api/start", {"drive": 1})[0] == 200
    wait_until(lambda: c.state()["drives"][0]["status"] == "done", 300, "drive 1 done")
    refused(
        c, "/api/answers", {**comfort, "questionnaire": "nasa_tlx"}, "questionnaire 'nasa_tlx': study 'input' uses comfort, van_der_laan"
    )
    for positions, words in (({"1": 3.7}, "1: expected a whole number, got 3.7"), ({"1": True}, "1: expected a whole number"),
                             ({"1": 0}, "position 0 is not in 1..7"), ({"1": 8}, "position 8 is not in 1..7"),
                             ({"1": 10**30}, "is not in 1..7"), ({"one": 3}, 'item "one" is not an item number'),
                             ({"1": 3, "2": 3}, "comfort: no item 2"), ({}, "comfort: item 1 unanswered"), ([3], "expected an object")):  # fmt: skip
        refused(c, "/api/answers", {**comfort, "positions": positions}, words)
    status, answer = c.request(
        "POST", "/api/answers", b'{"participant": "P01", "drive": 1, "questionnaire": "comfort", "positions": {"1": 1e400}}'
    )
    assert status == 400 and "1: expected a whole number, got Infinity" in json.loads(answer)["error"], answer
    refused(c, "/api/answers", {**comfort, "drive": 2}, "drive 2 is planned")
    refused(c, "/api/answers", {**comfort, "questionnaire": "van_der_laan", "drive": 2}, "drive 2 is planned")
    assert c.state()["drives"][0]["answered"] == []
    # a re-submit replaces the answers and is recorded once
    for position in (4, 6):
        assert c.post("/api/answers", {**comfort, "positions": {"1": position}})[0] == 200
    assert c.state()["drives"][0]["answered"] == ["comfort"]
    rows = pq.ParquetFile(next((c.log.parent / "out" / "responses").rglob("*.parquet"))).read().to_pylist()
    assert [(r["questionnaire"], r["item"], r["position"]) for r in rows] == [("comfort", 1, 6)]


ROUTES = [("GET", p) for p in ("/", "/participant", "/api/state", "/api/participant")] + [
    ("POST", f"/api/{p}") for p in ("open", "start", "pause", "resume", "abort", "close", "note", "answers", "consent", "end_session")
]
FIELDS = ("code", "drive", "text", "participant", "questionnaire", "positions", "answers", "stage", "agree", "outcome", "reason", "1")
scalars = (
    st.none()
    | st.booleans()
    | st.integers()
    | st.floats()
    | st.text(max_size=30)
    | st.sampled_from(["P01", "P02", "comfort", "1", "", "before", "after", "withdrawn", "stopped"])
)
values = st.recursive(
    scalars, lambda inner: st.lists(inner, max_size=4) | st.dictionaries(st.text(max_size=5), inner, max_size=4), max_leaves=12
)
objects = st.dictionaries(st.sampled_from(FIELDS), values | st.dictionaries(st.sampled_from(["1", "2", "x", "-1"]), values), max_size=5)
bodies = st.one_of(
    objects.map(lambda v: json.dumps(v).encode()),
    values.map(lambda v: json.dumps(v).encode()),
    st.binary(max_size=64),
    st.integers(1, 3000).map(lambda n: b'{"positions": ' * n + b"1" + b"}" * n),
)


@pytest.mark.timeout(420)
def test_no_request_to_any_endpoint_gets_a_server_error(console: Console) -> None:
    """Random bodies (JSON of any shape, NaN and huge numbers, bytes, deep nesting) to every
    endpoint, with and without a participant, a drive started now and then: always a 2xx or a 4xx,
    a 4xx of the API with an error line. Bounded: 300 requests, each within the client's 60 s."""
    c = console
    seen: set[int] = set()

    @settings(max_examples=300, deadline=None, database=None, suppress_health_check=list(HealthCheck))
    @given(route=st.sampled_from(ROUTES), body=bodies, participant=st.booleans())
    def one(route: tuple[str, str], body: bytes, participant: bool) -> None:
        if participant and c.state()["participant"] is None:
            c.post("/api/open", {"code": "P02"})
        method, path = route
        status, raw = c.request(method, path, body if method == "POST" else None)
        seen.add(status)
        assert status < 500, (route, body[:80], status, raw[:200])
        if 400 <= status < 500 and path.startswith("/api/"):
            assert json.loads(raw)["error"], raw

    one()
    assert 200 in seen and 400 in seen, seen


def test_port_0_is_a_free_port_and_the_console_prints_it(console: Console) -> None:
    assert console.state()["study"] == "input"  # at the port printed (Console read it)


@pytest.mark.parametrize(("port", "words"), [("-1", "'-1' is not a TCP port: give 0..65535"), ("70000", "'70000' is not a TCP port")])
def test_a_port_out_of_range_is_refused_by_the_parser(tmp_path, port: str, words: str) -> None:
    cmd = [*CLI, "study", "console", str(study_file(tmp_path)), "--out", str(tmp_path / "out"), "--port", port]
    done = subprocess.run(cmd, cwd=REPO, capture_output=True, text=True, timeout=120)
    assert done.returncode == 2 and words in done.stderr and "Traceback" not in done.stderr, done.stderr
    assert len(done.stderr.strip().splitlines()) == 1, done.stderr
