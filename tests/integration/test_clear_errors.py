"""Every user error is one line naming the problem and the fix, exit code 2 (never a traceback).

The real programs (``coop-sim``, ``coop-sim bridge replay``) as processes: what SUMO would refuse,
ports out of range or in use, every kind of malformed gaze session file, silently ignored values.
"""

from __future__ import annotations

import socket
import subprocess
import sys
from pathlib import Path

import pytest

from coop_sim.apps import headless
from coop_sim.paths import scenarios_dir
from tests.helpers import REPO

CLI = [sys.executable, "-m", "coop_sim.apps.cli"]
BRIDGE = [*CLI, "bridge", "replay"]


def one_clear_line(cmd: list[str], *must: str, timeout_s: float = 120.0) -> str:
    done = subprocess.run(cmd, capture_output=True, text=True, cwd=REPO, timeout=timeout_s, stdin=subprocess.DEVNULL)
    lines = [ln for ln in done.stderr.splitlines() if ln.strip()]
    assert done.returncode == 2, (done.returncode, done.stderr)
    assert "Traceback" not in done.stderr and len(lines) == 1, done.stderr
    for text in must:
        assert text in lines[0], (text, lines[0])
    return lines[0]


@pytest.fixture(scope="module")
def held_port():
    """A loopback port something else listens on."""
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        s.listen()
        yield s.getsockname()[1]


def test_an_ego_faster_than_the_speed_limit(tmp_path) -> None:
    one_clear_line(
        [*CLI, "run", "s2_sports_car", "--out", str(tmp_path / "x"), "--set", "ego.speed_mps=45", "--set", "ego.desired_speed_mps=50"],
        "ego.speed_mps", "above the speed limit", "use speed_mps <= 40",
    )  # fmt: skip
    assert not (tmp_path / "x").exists()


def test_an_actor_departing_above_the_lanes_limit(tmp_path) -> None:
    text = (scenarios_dir() / "s2_sports_car.toml").read_text()
    bad = tmp_path / "fast_actor.toml"
    bad.write_text(
        text + '\n[[actors]]\nid = "racer"\ntype = "car"\nlane = 2\nrel_s_m = 150.0\nspeed_mps = 41.0\ndesired_speed_mps = 41.0\n'
    )
    one_clear_line([*CLI, "run", str(bad), "--out", str(tmp_path / "x")], "actors[", "speed_mps", "use speed_mps <= 40")


@pytest.mark.parametrize("command", [["run", "s2_sports_car", "--out", "x", "--transport", "zenoh"], ["serve"], ["hmi"]])
def test_a_port_out_of_range(command: list[str]) -> None:
    one_clear_line([*CLI, *command, "--zenoh-port", "99999"], "--zenoh-port", "'99999' is not a TCP port: give 1..65535")


def test_the_bridge_with_a_port_out_of_range(tmp_path) -> None:
    one_clear_line([*BRIDGE, str(REPO / "gaze" / "s2_sports_car.gaze.jsonl"), "--session", "x", "--port", "99999"], "is not a TCP port")


def test_serve_on_a_port_in_use(held_port: int) -> None:
    one_clear_line(
        [*CLI, "serve", "s2_sports_car", "--zenoh-port", str(held_port), "--wait", "0"],
        f"Zenoh port {held_port} is in use", "choose another --zenoh-port",
    )  # fmt: skip


def test_a_zenoh_run_on_a_port_in_use(held_port: int, tmp_path) -> None:
    one_clear_line(
        [*CLI, "run", "s2_sports_car", "--mode", "cooperative", "--transport", "zenoh", "--zenoh-port", str(held_port), "--out", str(tmp_path)],
        f"Zenoh port {held_port} is in use",
    )  # fmt: skip


SESSIONS = {
    "empty": (b"", "empty gaze session"),
    "bad head": (b'{"schema": "coop.other/1"}\n', "the first line must be a header"),
    "not JSON": (b'{"schema": "coop.gaze-session/1"}\n{oops\n', "not JSON"),
    "a list": (b'{"schema": "coop.gaze-session/1"}\n[1, 2]\n', "a JSON list, expected an object"),
    "a string time": (b'{"schema": "coop.gaze-session/1"}\n{"topic": "gaze", "device_time_us": "5"}\n', "device_time_us must be"),
    "binary": (b"\x89PNG\r\n\x1a\n\x00\xff\xfe", "cannot read it as UTF-8"),
    "deep": (b'{"schema": "coop.gaze-session/1"}\n' + b"[" * 100_000 + b"\n", "not JSON"),
}


@pytest.mark.parametrize("kind", [*SESSIONS, "missing"])
def test_a_malformed_session_file_for_the_bridge(kind: str, tmp_path: Path) -> None:
    path = tmp_path / f"{kind.replace(' ', '_')}.gaze.jsonl"
    if kind == "missing":
        want = "no such gaze session file"
    else:
        content, want = SESSIONS[kind]
        path.write_bytes(content)
    one_clear_line([*BRIDGE, str(path), "--session", "x", "--port", "7447"], "coop-sim bridge replay: error:", want, timeout_s=60)


@pytest.mark.parametrize(
    ("args", "must"),
    [
        (["run", "s2_sports_car", "--out", "x", "--set", "seed=5"], "use --seed N instead"),
        (["run", "s2_sports_car", "--out", "x", "--set", "seed=-3"], "use --seed N instead"),
        (["run", "s2_sports_car", "--out", "x", "--set", "background.speed_range_mps=[true, 30]"], "background.speed_range_mps"),
        (["batch", "--seeds", "-1", "--out", "x"], "--seeds: '-1': give a whole number >= 1"),
        (["run", "s2_sports_car", "--out", "x", "--seed", "-2"], "--seed: '-2': give 0 (the nominal scenario) to 2147483647"),
    ],
)
def test_values_that_were_silently_ignored(args: list[str], must: str, tmp_path) -> None:
    one_clear_line([*CLI, *[str(tmp_path / a) if a == "x" else a for a in args]], must)


def test_the_lsl_bridge_without_pylsl_says_which_extra_to_install() -> None:
    """A wheel installed without the ``[lsl]`` extra: one line, no ModuleNotFoundError traceback."""
    no_pylsl = "import sys; sys.modules['pylsl'] = None; from coop_sim.apps.cli import main; sys.exit(main(sys.argv[1:]))"
    line = one_clear_line([sys.executable, "-c", no_pylsl, "bridge", "lsl", "--session", "x"], timeout_s=60)
    assert line == "coop-sim bridge lsl: error: the LSL bridge needs pylsl: pip install 'coop-sim[lsl]'", line


def test_the_study_console_with_lsl_without_pylsl_refuses_to_start(tmp_path) -> None:
    """``study console --lsl`` needs pylsl for its live markers: said at start, in one line, never
    later from the running console (whose drives would then go unrecorded)."""
    no_pylsl = "import sys; sys.modules['pylsl'] = None; from coop_sim.apps.cli import main; sys.exit(main(sys.argv[1:]))"
    cmd = [sys.executable, "-c", no_pylsl, "study", "console", "paper_pilot", "--out", str(tmp_path / "out"), "--lsl",
           "--port", str(headless.free_port())]  # fmt: skip
    line = one_clear_line(cmd, timeout_s=60)
    assert line == "coop-sim: error: pylsl is not installed: pip install 'coop-sim[lsl]'", line


@pytest.fixture
def damaged_bridge_file(tmp_path) -> tuple[dict[str, str], Path]:
    """A credentials folder whose bridge file's certificate is cut in half (as a bad copy leaves it)."""
    import json
    import os

    from coop_sim.transport import credentials

    folder = tmp_path / "zenoh"
    credentials.make(folder)
    path = credentials.role_file("bridge", folder)
    data = json.loads(path.read_text())
    cert = data["cert_pem"]
    data["cert_pem"] = cert[: len(cert) // 2] + "\n-----END CERTIFICATE-----\n"
    path.write_text(json.dumps(data))
    return {**os.environ, credentials.ENV_DIR: str(folder)}, path


@pytest.mark.parametrize("bridge", ["replay", "lsl"])
def test_a_bridge_with_a_damaged_certificate_names_its_file_at_start(bridge: str, damaged_bridge_file) -> None:
    """Not "no eye-tracker bridge appeared" from the service 20 s later: the bridge itself, at once
    (the LSL bridge before it looks for its streams)."""
    env, path = damaged_bridge_file
    args = [str(REPO / "gaze" / "s2_sports_car.gaze.jsonl")] if bridge == "replay" else ["--resolve-timeout", "60"]
    cmd = [*CLI, "bridge", bridge, *args, "--session", "x", "--port", str(headless.free_port())]
    done = subprocess.run(
        cmd, capture_output=True, text=True, cwd=REPO, timeout=45, env=env, stdin=subprocess.DEVNULL
    )  # < the 60 s resolve: at once, not after it
    lines = [ln for ln in done.stderr.splitlines() if ln.strip() and "INFO|" not in ln]
    assert done.returncode == 2 and "Traceback" not in done.stderr and len(lines) == 1, done.stderr
    assert f"{path}: cert_pem (the bridge's certificate) is damaged" in lines[0] and "credentials export" in lines[0], lines[0]


def test_port_0_is_a_free_port_and_the_program_prints_it(tmp_path) -> None:
    """``serve --zenoh-port 0`` and ``hmi --port 0`` listen on a free port and print the one they got."""
    import re

    from tests.helpers import Process

    done = subprocess.run([*CLI, "serve", "--zenoh-port", "0", "--wait", "0", "--mode", "automated", "--set", "duration_s=0.5"],
                          capture_output=True, text=True, cwd=REPO, timeout=60, stdin=subprocess.DEVNULL)  # fmt: skip
    assert done.returncode == 0, done.stderr
    port = int(re.search(r"on tls/127\.0\.0\.1:(\d+)", done.stdout).group(1))  # type: ignore[union-attr]
    assert 0 < port <= 65535, done.stdout
    run = tmp_path / "run"
    subprocess.run([*CLI, "run", "s1_truck_overtake", "--set", "duration_s=1", "--out", str(run)], cwd=REPO, timeout=60, check=True)
    with Process(*CLI[1:], "hmi", "--port", "0", "--replay", str(run), log=tmp_path / "hmi.log") as hmi:
        out = hmi.wait_for_output("HMI: http://127.0.0.1:", 30)
        port = int(re.search(r"HMI: http://127\.0\.0\.1:(\d+)/", out).group(1))  # type: ignore[union-attr]
        headless.wait_http(f"http://127.0.0.1:{port}/", 20)
    assert port > 0
