"""The HMI and the co-simulation service say within seconds why they have not linked, as the
bridges do (tests/integration/test_bridge_link_errors.py): the HMI's peer that cannot reach the
service (nothing on the port, credentials of another set), and the service that waits for a
bridge and a page (nothing linked, a bridge of another session, an HMI without a page). Real
Zenoh sessions on loopback, scouting off (services/*.json5)."""

from __future__ import annotations

import time

import pytest

from coop_sim.apps import headless
from coop_sim.transport import credentials
from tests.helpers import Process, wait_until
from tests.integration.test_zenoh_hostile import status_of


def hmi(tmp_path, session: str, zenoh_port: int, env: dict[str, str] | None = None) -> tuple[Process, int]:
    http = headless.free_port()
    proc = Process("coop-sim", "hmi", "--port", str(http), "--session", session, "--zenoh-port", str(zenoh_port),
                   log=tmp_path / f"hmi-{session}.log", env=env)  # fmt: skip
    return proc, http


@pytest.mark.timeout(90)
def test_the_hmi_names_an_empty_port_in_its_output_and_status_then_links(tmp_path) -> None:
    from coop_sim.transport.zenoh_bus import ServiceBus

    port = headless.free_port()
    t0 = time.monotonic()
    proc, http = hmi(tmp_path, "nobody", port)
    with proc:
        out = proc.wait_for_output("nothing listens there", 15)
        assert time.monotonic() - t0 < 5 + 3, out  # 3 s after the peer opened, the process's start included
        assert f"tls/127.0.0.1:{port}" in out and "session 'nobody'" in out and "wrong port" in out, out
        status = wait_until(lambda: (s := status_of(http))["link_problem"] and s, 10, "the line in /api/status")
        assert "nothing listens there" in status["link_problem"] and not status["cosim_online"], status
        bus = ServiceBus("nobody", port)  # the service comes: the line goes, the HMI says it linked
        try:
            proc.wait_for_output("linked to the service of session 'nobody'", 30)
            status = wait_until(lambda: (s := status_of(http))["cosim_online"] and s, 10, "the service online in /api/status")
            assert status["link_problem"] is None, status
        finally:
            bus.close()


@pytest.mark.timeout(90)
def test_the_hmi_names_credentials_of_another_set(tmp_path) -> None:
    from coop_sim.transport.zenoh_bus import ServiceBus

    other = tmp_path / "other-set"
    credentials.make(other)
    port = headless.free_port()
    bus = ServiceBus("lab", port)
    try:
        proc, _ = hmi(tmp_path, "lab", port, env={credentials.ENV_DIR: str(other)})
        with proc:
            out = proc.wait_for_output("refused the link", 15)
        assert "credentials from another set" in out and "credentials export --role hmi" in out, out
    finally:
        bus.close()


@pytest.mark.timeout(60)
def test_the_service_names_what_it_waits_for(tmp_path, capsys) -> None:
    from coop_sim.apps.serve import wait_for_peers
    from coop_sim.transport.zenoh_bus import BridgeBus, HmiBus, ServiceBus

    port = headless.free_port()
    service = ServiceBus("lab", port)
    try:
        wait_for_peers(service, bridge=True, timeout_s=1.0, problem_after_s=0.3)  # nobody: said once, after 0.3 s
        out = capsys.readouterr().out
        assert out.count("nothing has linked to") == 1 and f"tls/127.0.0.1:{port} (session 'lab')" in out, out
        assert "credentials export --role bridge and --role hmi" in out and "starting without them" in out, out

        stray = BridgeBus("study-b", port, "tobii")  # a bridge of another session
        hmi_bus = HmiBus("lab", port, lambda b: None, lambda b: None, lambda n, o: None)  # this session's HMI, no page open
        try:
            wait_until(lambda: len(list(service.session.info.peers_zid())) >= 2, 20, "the bridge and the HMI linked")
            wait_until(lambda: service.scene_pub.matching_status.matching, 20, "the HMI following the scenes")
            line = service.wait_problem(bridge=True)
            assert "a bridge of session 'study-b' is linked, none of 'lab': give the bridge --session lab" in line, line
            assert "the HMI of session 'lab' has no page open" in line, line
            assert service.wait_problem(bridge=False).count("bridge") == 0, "a mode without a bridge does not ask for one"
            hmi_bus.set_viewing(True)
            wait_until(service.has_viewer, 20, "the page's viewer token")
            line = service.wait_problem(bridge=True)
            assert "no page open" not in line and "study-b" in line, line
        finally:
            hmi_bus.close()
            stray.close()
    finally:
        service.close()
