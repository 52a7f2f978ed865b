"""The LAN pair of Zenoh configs (services/lan/): the same security as the loopback configs, and a
service and a replay bridge in two processes that find each other through them alone."""

from __future__ import annotations

import re

import pytest

from coop_sim.apps import headless
from coop_sim.apps.bridge import start_replay_bridge, stop_process
from coop_sim.cosim.runs import run_mode
from coop_sim.cosim.sessions import session_path
from coop_sim.human.session import read_session
from coop_sim.human.sources import BusSource, ReplaySource
from coop_sim.paths import services_dir
from coop_sim.scenario import loader
from coop_sim.transport.zenoh_bus import ServiceBus

SERVICES = services_dir()


def body(text: str) -> str:
    """The config without its comments and endpoints."""
    text = re.sub(r"^\s*//.*$", "", text, flags=re.M)
    text = re.sub(r"endpoints: \[[^\]]*\]", "endpoints: []", text)
    return "\n".join(line for line in text.splitlines() if line.strip())


@pytest.mark.parametrize("role", ["cosim", "bridge", "hmi"])
def test_the_lan_config_differs_from_the_loopback_one_only_in_its_endpoints(role) -> None:
    lan, loopback = (SERVICES / "lan" / f"{role}.json5").read_text(), (SERVICES / f"{role}.json5").read_text()
    assert body(lan) == body(loopback), "authentication and access control as on loopback"
    assert "127.0.0.1" not in lan


def edited(tmp_path, role: str, port: int):
    """What a lab does to the pair: the simulator PC's address in the clients, the port if 7447 is taken."""
    text = (SERVICES / "lan" / f"{role}.json5").read_text()
    text = text.replace("SIMULATOR-PC", "127.0.0.1").replace(":7447", f":{port}").replace("tls/0.0.0.0", "tls/127.0.0.1")
    path = tmp_path / f"{role}.json5"
    path.write_text(text)
    return path


@pytest.mark.timeout(300)
def test_a_service_and_a_bridge_process_meet_through_the_lan_pair(tmp_path) -> None:
    port = headless.free_port()
    sc = loader.load("s2_sports_car", overrides=["duration_s=8"])
    want = run_mode(sc, "cooperative", source=ReplaySource(read_session(session_path(sc.name))))
    bus = ServiceBus("lan-test", None, config_file=edited(tmp_path, "cosim", port))
    proc = start_replay_bridge(session_path(sc.name), "lan-test", 1, lockstep=True, zenoh_config=edited(tmp_path, "bridge", port))
    try:
        assert bus.wait_for_bridge(60), "the bridge connected through its LAN config"
        bus.take_presence_changes()
        got = run_mode(sc, "cooperative", source=BusSource(bus))
    finally:
        stop_process(proc)
        bus.close()

    def inputs(r) -> list[tuple]:
        ev = r.recorder.events
        return [
            (k, t, v) for k, t, v in zip(ev["kind"], ev["t_s"], ev["vehicle_id"], strict=True) if k in ("button", "selection", "injection")
        ]

    assert [k for k, _, _ in inputs(got)] == ["button", "selection", "injection"]
    assert inputs(got) == inputs(want)
