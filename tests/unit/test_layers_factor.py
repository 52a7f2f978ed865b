"""A study's layers factor reaches the drive: ``serve --layers off`` publishes scenes that say so and
carry no layer, the HMI hub tells a joining page, and the live runner passes the drive's level."""

from __future__ import annotations

import asyncio
import json
from pathlib import Path

import pytest

from coop_sim.hmi.hub import HmiStats, Hub
from coop_sim.hmi.scene import ScenePublisher, scene_message, validate_scene
from coop_sim.study import design, live, loader
from tests.unit.test_wire_schemas import HIGHWAY, _ego, _vehicle, assert_valid

REPO = Path(__file__).resolve().parents[2]


def _scene(layers: str) -> dict:
    vehicles = [_vehicle("cutter", 340.0, 0.0, p_change_left=0.9, p_change_right=0.0, injected=True)]
    planned = _ego(plan_s_m=[310.0 + 10 * i for i in range(40)], plan_d_m=[3.5] * 40, behaviour="keep")
    return scene_message(seq=1, t_s=0.1, scenario="s2", mode="cooperative", corridor=HIGHWAY, ego=planned, vehicles=vehicles,
                         bridge_online=True, threshold=0.5, layers=layers)  # fmt: skip


def test_a_layers_off_scene_says_so_and_carries_no_plan_prediction_or_selection() -> None:
    on, off = _scene("on"), _scene("off")
    assert on["layers"] == "on" and on["plan"] is not None
    assert on["vehicles"][0]["predicted"] == "left" and on["vehicles"][0]["selected"] is True
    assert off["layers"] == "off" and off["plan"] is None
    assert off["vehicles"][0]["predicted"] is None and off["vehicles"][0]["selected"] is False
    assert off["vehicles"][0]["s_m"] == on["vehicles"][0]["s_m"], "the vehicles themselves are still drawn"
    for m in (on, off):
        assert validate_scene(m) is None
        assert_valid("scene", json.loads(json.dumps(m)))
    assert validate_scene({**off, "layers": "dim"}) == "scene.layers not on, off or absent"
    with pytest.raises(ValueError, match="layers 'dim'"):
        _scene("dim")
    with pytest.raises(ValueError, match="--layers 'dim'"):
        ScenePublisher(lambda _: None, lambda: None, layers="dim")


class Sock:
    closed = False

    def __init__(self) -> None:
        self.sent: list[str] = []

    async def send_str(self, data: str) -> None:
        self.sent.append(data)

    async def close(self) -> bool:
        return True


def test_the_hub_status_names_the_drives_layers_and_is_resent_when_they_change() -> None:
    loop = asyncio.new_event_loop()
    try:
        hub = Hub(loop, "s", HmiStats())
        assert hub.status()["layers"] is None, "before any scene nobody knows"
        sock = Sock()
        client = hub.join(sock)
        hub._scene(json.dumps(_scene("off")).encode())
        hub._scene(json.dumps({**_scene("off"), "seq": 2}).encode())
        hub._scene(json.dumps(_scene("on")).encode())
        sent = [json.loads(t) for t in [*client.queue, *([client.scene] if client.scene else [])]]
        statuses = [m["layers"] for m in sent if m["schema"] == "coop.hmi-status/1"]
        assert statuses == [None, "off", "on"], "a status at join, then one per change of the drive's layers"
        assert hub.status()["layers"] == "on"
        later = Hub(loop, "s", HmiStats())
        later._scene(json.dumps(_scene("off")).encode())
        first = json.loads(later.join(Sock()).queue[0])
        assert first["layers"] == "off", "a page that joins mid-drive learns the layers from its first message"
    finally:
        loop.close()


def test_the_live_runner_passes_the_drives_layers_and_identity(tmp_path: Path) -> None:
    f = tmp_path / "s.toml"
    f.write_text(
        f'name = "s"\nquestionnaire_dir = "{REPO / "studies" / "questionnaires"}"\n[factors]\nmode = ["automated", "cooperative"]\n'
        'layers = ["on", "off"]\n[drives]\nscenarios = ["s2_sports_car"]\n'
    )
    study = loader.load(f)
    drives = design.schedule(study, 1)
    config = live.RunnerConfig(kind="live", session="x", zenoh_port=7500)
    for d in drives:
        cmd = live.command(config, d, tmp_path, {"participant": "P01", "drive": d.number})
        assert cmd[cmd.index("--layers") + 1] == d.condition.layers
        assert json.loads(cmd[cmd.index("--drive-info") + 1]) == {"participant": "P01", "drive": d.number}
    assert {d.condition.layers for d in drives} == {"on", "off"}
    assert "--lsl" not in cmd and "--lsl-wait" not in cmd
    waits = live.command(live.RunnerConfig(kind="live", lsl=True, lsl_wait_s=30), drives[0], tmp_path)
    assert waits[waits.index("--lsl") + 1 : waits.index("--lsl") + 3] == ["--lsl-wait", "30"], "each drive waits for the recorder"
    assert "--lsl-wait" not in live.command(live.RunnerConfig(kind="live", lsl=True), drives[0], tmp_path)


def test_the_console_refuses_a_recorder_wait_without_lsl(capsys) -> None:
    from coop_sim.apps.cli import build_parser
    from coop_sim.study.commands import cmd_console

    args = build_parser().parse_args(["study", "console", "mode_layers", "--out", "x", "--lsl-wait", "10"])
    with pytest.raises(ValueError, match="--lsl-wait needs --lsl"):
        cmd_console(args)


def test_the_service_says_whether_a_recorder_came(capsys) -> None:
    from coop_sim.apps.serve import _wait_for_recorder

    class Outlets:
        def __init__(self, comes: bool) -> None:
            self.comes, self.waited = comes, None

        def wait_for_recorder(self, timeout_s: float) -> bool:
            self.waited = timeout_s
            return self.comes

    came, gone = Outlets(True), Outlets(False)
    _wait_for_recorder(came, 20.0)
    _wait_for_recorder(gone, 5.0)
    out = capsys.readouterr().out
    assert (came.waited, gone.waited) == (20.0, 5.0)
    assert "waiting up to 20 s for a recorder on the LSL streams\nco-simulation service: a recorder is on both LSL streams" in out
    assert "co-simulation service: starting without a recorder on both LSL streams" in out


def test_a_headless_console_refuses_a_layers_factor_it_cannot_show(tmp_path: Path) -> None:
    from coop_sim.contracts.errors import CoopSimError
    from coop_sim.study.console import Console

    f = tmp_path / "s.toml"
    f.write_text(
        f'name = "s"\nquestionnaire_dir = "{REPO / "studies" / "questionnaires"}"\n[factors]\nmode = ["automated"]\n'
        'layers = ["on", "off"]\n[drives]\nscenarios = ["s2_sports_car"]\n'
    )
    with pytest.raises(CoopSimError, match="the headless runner cannot realise"):
        Console(loader.load(f), tmp_path / "out", live.RunnerConfig(kind="headless"))
    Console(loader.load(f), tmp_path / "out2", live.RunnerConfig(kind="live"))
