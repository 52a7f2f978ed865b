"""A bridge that cannot link to the service says why in one line (within 5 s of trying it: the unit
tier's tests/unit/test_link_watch.py), as the lab engineer's three mistakes across PCs give it: nothing on the port, a service of another session, credentials
of another set (the service's TLS and password refuse the link). Real Zenoh sessions on loopback;
the bridge is ``coop-sim bridge replay --live`` (the LSL bridge shares the watch, bridges/args.py)."""

from __future__ import annotations

import time

import pytest

from coop_sim.apps.headless import free_port
from coop_sim.transport import credentials
from coop_sim.transport.link_check import LINK_WARNING_S
from tests.helpers import REPO, Process, wait_until

SESSION = REPO / "gaze" / "s2_sports_car.gaze.jsonl"


def bridge(tmp_path, session: str, port: int, env: dict[str, str] | None = None) -> Process:
    return Process("coop-sim", "bridge", "replay", str(SESSION), "--session", session, "--port", str(port), "--live",
                   log=tmp_path / f"bridge-{session}.log", env=env)  # fmt: skip


def line_within(proc: Process, text: str, timeout_s: float = 60.0) -> str:
    """The bridge's output once it holds ``text`` (a generous deadline: its start-up on a loaded
    machine included; that the line comes LINK_WARNING_S after the link is tried, within 5 s, is
    tests/unit/test_link_watch.py's)."""
    return wait_until(lambda: text in proc.output() and proc.output(), timeout_s, f"{text!r} from the bridge", poll_s=0.05)


@pytest.mark.timeout(60)
def test_nothing_on_the_port_is_named(tmp_path) -> None:
    port = free_port()
    with bridge(tmp_path, "nobody", port) as proc:
        out = line_within(proc, "nothing listens there")
    assert f"tls/127.0.0.1:{port}" in out and "session 'nobody'" in out and "wrong port" in out, out


@pytest.mark.timeout(60)
def test_a_service_of_another_session_is_named(tmp_path) -> None:
    from coop_sim.transport.zenoh_bus import ServiceBus

    port = free_port()
    bus = ServiceBus("study-a", port)
    try:
        with bridge(tmp_path, "study-b", port) as proc:
            out = line_within(proc, "not to a coop-sim service of session 'study-b'")
    finally:
        bus.close()
    assert "the service there runs session 'study-a'" in out, out


@pytest.mark.timeout(60)
def test_credentials_of_another_set_are_named_and_a_right_set_links(tmp_path) -> None:
    from coop_sim.transport.zenoh_bus import ServiceBus

    other = tmp_path / "other-set"
    credentials.make(other)  # made on another PC: another authority, other passwords
    port = free_port()
    bus = ServiceBus("lab", port)
    try:
        with bridge(tmp_path, "lab", port, env={credentials.ENV_DIR: str(other)}) as proc:
            out = line_within(proc, "refused the link")
        assert "credentials from another set" in out and "credentials export --role bridge" in out, out
        with bridge(tmp_path, "lab", port) as good:  # this set's: links, and blames nothing for long
            wait_until(bus.bridges_online, 60, "the bridge online", poll_s=0.05)
            time.sleep(LINK_WARNING_S + 0.5)  # the watch's window passes (from its start, which is earlier)
            # a link that a loaded machine delays past the window is named, then its link is said
            said = "linked to the service of session 'lab'"
            wait_until(lambda: "no Zenoh link" not in good.output() or said in good.output(), 30, "the bridge's link said", poll_s=0.05)
            out = good.output()
            assert "not to a coop-sim service" not in out, out
    finally:
        bus.close()


def test_shipped_configs_are_named_from_anywhere(tmp_path, monkeypatch) -> None:
    """``--zenoh-config services/lan/bridge.json5`` as the docs write it, or ``lan/bridge``, from a
    directory that is not the checkout (a wheel's user): the shipped file; an unknown one lists them."""
    from coop_sim.contracts.errors import PeerError
    from coop_sim.paths import zenoh_configs
    from coop_sim.transport.zenoh_bus import config, endpoints

    monkeypatch.chdir(tmp_path)
    assert {"bridge", "cosim", "hmi", "lan/bridge", "lan/cosim", "lan/hmi"} <= set(zenoh_configs())
    for name in ("services/lan/bridge.json5", "lan/bridge"):
        assert endpoints(config("bridge", 7447, name)) == endpoints(config("bridge", 7447, zenoh_configs()["lan/bridge"]))
    with pytest.raises(PeerError, match=r"or a shipped one's name: bridge, cosim, hmi, lan/bridge"):
        config("bridge", 7447, "lan/brigde")


def test_the_service_names_the_endpoint_its_config_listens_on(tmp_path) -> None:
    """``serve --zenoh-config`` printed port 7447 whatever the file said: the bus now holds the
    config's listen endpoints, which the banner prints."""
    from coop_sim.paths import zenoh_configs
    from coop_sim.transport.zenoh_bus import ServiceBus

    port = free_port()
    text = zenoh_configs()["cosim"].read_text().replace("tls/127.0.0.1:7447", f"tls/127.0.0.1:{port}")
    assert f"tls/127.0.0.1:{port}" in text
    (tmp_path / "cosim.json5").write_text(text)
    bus = ServiceBus("banner", 7447, tmp_path / "cosim.json5")
    try:
        assert bus.listen == [f"tls/127.0.0.1:{port}"]
    finally:
        bus.close()
    loopback = ServiceBus("banner", None)
    try:
        assert loopback.listen == [f"tls/127.0.0.1:{loopback.port}"]
    finally:
        loopback.close()
