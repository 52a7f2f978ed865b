"""A study's layers factor reaches the drive: ``serve --layers off`` publishes scenes that say so and
carry no layer, the HMI hub tells a joining page, and the live runner passes the drive's level. The
driver view shows the layers only when the drive asks (``serve --driver-layers on``, a study's
``[drives] driver_layers``; off by default): scenes say so, and the runner passes it."""

from __future__ import annotations

import asyncio
import json
from pathlib import Path

import pytest

from coop_sim.apps import cli
from coop_sim.hmi.hub import HmiStats, Hub
from coop_sim.hmi.scene import ScenePublisher, scene_message, validate_scene
from coop_sim.study import design, live, loader
from tests.unit.test_wire_schemas import HIGHWAY, _ego, _vehicle, assert_valid

REPO = Path(__file__).resolve().parents[2]


def _scene(layers: str, **extra: str) -> dict:
    vehicles = [_vehicle("cutter", 340.0, 0.0, p_change_left=0.9, p_change_right=0.0, injected=True)]
    planned = _ego(plan_s_m=[310.0 + 10 * i for i in range(40)], plan_d_m=[3.5] * 40, behaviour="keep")
    return scene_message(seq=1, t_s=0.1, scenario="s2", mode="cooperative", corridor=HIGHWAY, ego=planned, vehicles=vehicles,
                         bridge_online=True, threshold=0.5, layers=layers, **extra)  # fmt: skip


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


def test_a_scene_says_whether_the_driver_view_shows_the_layers_too_off_by_default() -> None:
    default, on = _scene("on"), _scene("on", driver_layers="on")
    assert default["driver_layers"] == "off" and on["driver_layers"] == "on"
    assert _scene("off")["driver_layers"] == "off"
    assert on["plan"] == default["plan"] and on["vehicles"] == default["vehicles"], "the same layers, shown in one more place"
    for m in (default, on):
        assert validate_scene(m) is None
        assert_valid("scene", json.loads(json.dumps(m)))
    assert validate_scene({k: v for k, v in on.items() if k != "driver_layers"}) is None, "absent: off (older producers)"
    assert validate_scene({**on, "driver_layers": True}) == "scene.driver_layers not on, off or absent"
    with pytest.raises(ValueError, match="driver_layers 'yes'"):
        _scene("on", driver_layers="yes")
    with pytest.raises(ValueError, match="layers off with driver_layers on: a drive without the GUI's layers has none to show"):
        _scene("off", driver_layers="on")
    with pytest.raises(ValueError, match="--layers off with --driver-layers on"):
        ScenePublisher(lambda _: None, lambda: None, layers="off", driver_layers="on")
    sent: list[bytes] = []
    pub = ScenePublisher(sent.append, lambda: None, driver_layers="on")
    assert (pub.layers, pub.driver_layers) == ("on", "on")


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
        hub._scene(json.dumps(_scene("on", driver_layers="on")).encode())
        assert json.loads(client.scene)["driver_layers"] == "on", "the driver view gets the drive's say as sent"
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


def _study(tmp_path: Path, factors: str, drives: str = "", practice: bool = False) -> Path:
    f = tmp_path / "s.toml"
    f.write_text(
        f'name = "s"\nquestionnaire_dir = "{REPO / "studies" / "questionnaires"}"\n[factors]\nmode = ["automated", "cooperative"]\n{factors}\n'
        f'[drives]\nscenarios = ["s2_sports_car"]\n{drives}\n' + ('[practice]\nscenario = "s1_truck_overtake"\n' if practice else "")
    )
    return f


def test_the_live_runner_asks_for_the_layers_in_the_driver_view_as_the_study_says(tmp_path: Path) -> None:
    config = live.RunnerConfig(kind="live", session="x", zenoh_port=7500)
    plain = loader.load(_study(tmp_path, 'layers = ["on", "off"]'))
    assert plain.driver_layers == "off"
    for d in design.schedule(plain, 1):
        cmd = live.command(config, d, tmp_path)
        assert cmd[cmd.index("--driver-layers") + 1] == "off", "off by default: the layers are the GUI screen's"
    study = loader.load(_study(tmp_path, 'layers = ["on", "off"]', 'driver_layers = "on"', practice=True))
    assert study.driver_layers == "on"
    drives = design.schedule(study, 1)
    for d in drives:
        cmd = live.command(config, d, tmp_path)
        want = "on" if d.condition.layers == "on" else "off"  # a drive without layers has none to show
        assert (cmd[cmd.index("--layers") + 1], cmd[cmd.index("--driver-layers") + 1]) == (d.condition.layers, want), d
        cli.build_parser().parse_args(cmd[3:])  # the service takes what the runner gives it
    cmd = live.command(config, drives[0], tmp_path)
    assert drives[0].practice
    assert cmd[cmd.index("--driver-layers") + 1] == "on", "the practice drive shows what the study's drives show"
    assert live.command(live.RunnerConfig(kind="headless"), drives[1], tmp_path)[3] == "run", "headless: no view, no flag"


@pytest.mark.parametrize(
    ("factors", "drives", "must"),
    [
        ("", "driver_layers = true", 'drives.driver_layers: expected "on" or "off", got True; write driver_layers = "on"'),
        ("", 'driver_layers = "gui"', 'drives.driver_layers: expected "on" or "off", got \'gui\''),
        ('layers = ["off"]', 'driver_layers = "on"', 'drives.driver_layers: "on", but no drive shows the GUI\'s layers'),
        ("", 'driver_layer = "on"', "drives.driver_layer: unknown key; did you mean `driver_layers`?"),
    ],
)
def test_study_check_refuses_a_driver_layers_setting_it_cannot_honour(tmp_path: Path, capsys, factors: str, drives: str, must: str) -> None:
    f = _study(tmp_path, factors, drives)
    assert cli.main(["study", "check", str(f), "--participants", "1"]) == 2
    err = capsys.readouterr().err
    assert must in err, err


def test_study_check_accepts_and_names_the_driver_layers_setting(tmp_path: Path, capsys) -> None:
    assert cli.main(["study", "check", str(_study(tmp_path, 'layers = ["on", "off"]', 'driver_layers = "on"')), "--participants", "1"]) == 0
    assert "the GUI's layers, where a drive's layers are on: on the GUI screen and in the driver view" in capsys.readouterr().out
    assert cli.main(["study", "check", str(_study(tmp_path, ""))]) == 0
    assert "on the GUI screen only ([drives] driver_layers = 'off')" in capsys.readouterr().out
