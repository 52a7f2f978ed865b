"""Bad input is one line, never a traceback or a hang: what a vehicle type cannot do,
a service's numbers that cannot work, a process missing one of its credentials, an ego removed
from SUMO in the middle of a run (the run ends with its reason and its files)."""

from __future__ import annotations

import subprocess
import sys

import pytest

from coop_sim.apps import headless
from tests.helpers import REPO, read
from tests.integration.test_clear_errors import CLI, one_clear_line

#: A hang is for ever: a generous deadline catches one, and a loaded machine's slow start-up (the
#: imports of a process run beside others) is not a failure.
DEADLINE_S = 60.0


def test_a_truck_faster_than_its_type_is_one_line(tmp_path) -> None:
    """The truck's type is limited to 25 m/s; the road allows 40 (SUMO refused it mid-start, a traceback)."""
    one_clear_line(
        [*CLI, "run", "s1_truck_overtake", "--out", str(tmp_path / "x"), "--set", "actors.truck.speed_mps=30",
         "--set", "actors.truck.desired_speed_mps=30"],
        "actors[1].speed_mps", "truck type's maxSpeed (25 m/s", "use speed_mps <= 25", timeout_s=DEADLINE_S,
    )  # fmt: skip
    assert not (tmp_path / "x").exists()


@pytest.mark.parametrize(
    ("args", "must"),
    [
        (["--speed", "0"], "--speed 0"),
        (["--speed", "nan"], "--speed nan"),
        (["--speed", "-2"], "--speed -2"),
        (["--scene-hz", "0"], "--scene-hz 0"),
        (["--wait", "-1"], "--wait -1"),
        (["--wait", "inf"], "--wait inf"),
        (["--clock-tolerance", "0"], "--clock-tolerance 0"),
        (["--speed", "1e-300"], "--speed 1e-300: a multiple of real time from 0.01 to 1000"),
        (["--speed", "1e300"], "--speed 1e+300"),
        (["--wait", "1e300"], "--wait 1e+300: seconds from 0 (start at once) to 3600"),
        (["--seed", "1000000000000000000000000000000"], "--seed: '1000000000000000000000000000000'"),
    ],
)
def test_serve_with_numbers_that_cannot_work_exits_at_once(args: list[str], must: str) -> None:
    one_clear_line([*CLI, "serve", "--zenoh-port", str(headless.free_port()), *args], must, timeout_s=DEADLINE_S)


def test_the_service_refuses_its_speed_before_it_opens_a_session() -> None:
    """The function behind the command (what demo scripts call): the refusal comes before the
    session, so the process exits (an open session held it at exit for ever)."""
    code = (
        "from coop_sim.apps.serve import serve\n"
        f"serve('s2_sports_car', 'cooperative', session='nohang', zenoh_port={headless.free_port()}, speed=0.0)\n"
    )
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=REPO, timeout=30)
    assert done.returncode == 1 and "ValueError: --speed must be a number from 0.01 to 1000" in done.stderr, done.stderr


def test_the_hmi_missing_the_bridge_files_exits_with_one_line(tmp_path) -> None:
    """The HMI opens its own session, then the driver input's (the bridge's file): when the
    second cannot open, the first is closed too (it held the process for ever)."""
    import os

    from coop_sim.transport import credentials

    partial = tmp_path / "hmi-pc"
    credentials.import_file(credentials.export("hmi", tmp_path / "hmi.json"), partial)  # a PC with the HMI's file only
    env = {**os.environ, credentials.ENV_DIR: str(partial)}
    cmd = [*CLI, "hmi", "--port", str(headless.free_port()), "--zenoh-port", str(headless.free_port())]
    done = subprocess.run(cmd, capture_output=True, text=True, cwd=REPO, timeout=DEADLINE_S + 5, env=env, stdin=subprocess.DEVNULL)
    lines = [ln for ln in done.stderr.splitlines() if ln.strip()]
    assert done.returncode == 2 and len(lines) == 1 and "Traceback" not in done.stderr, done.stderr
    assert "no Zenoh credentials of the bridge" in lines[0] and "credentials export --role bridge" in lines[0]


class RemoveTheEgo:
    """Loop observer that removes the ego from SUMO at ``at_s`` (as a TraCI client or SUMO itself may)."""

    def __init__(self, at_s: float) -> None:
        self.at_s = at_s

    def on_start(self, scenario, mode, corridor) -> None:
        pass

    def on_end(self, end_reason) -> None:
        pass

    def on_event(self, event) -> None:
        pass

    def on_step(self, snapshot, record, beliefs) -> None:
        import libsumo

        if abs(snapshot.t_s - self.at_s) < 1e-6:
            libsumo.vehicle.remove("ego")


@pytest.mark.parametrize("mode", ["reactive", "automated"])
def test_an_ego_removed_mid_run_ends_the_run_with_its_reason_and_files(mode: str, tmp_path) -> None:
    from coop_sim.cosim.runs import run_mode
    from coop_sim.results.run_files import write_result
    from coop_sim.scenario import loader

    sc = loader.load("s1_truck_overtake", overrides=["duration_s=10"])
    result = run_mode(sc, mode, observers=(RemoveTheEgo(2.0),))  # ends at 2 s of its 10 (sim_time_s below), not at its end
    write_result(result, tmp_path / "run")
    assert result.end_reason == "ego_left"
    assert {p.name for p in (tmp_path / "run").iterdir()} >= {"summary.parquet", "ego.parquet", "vehicles.parquet", "events.parquet"}
    summary = read(tmp_path / "run", "summary")
    assert summary["status"] == ["ok"] and summary["sim_time_s"][0] == pytest.approx(2.0)
    assert "ego_left" in read(tmp_path / "run", "events")["kind"]


def test_the_checked_limits_are_the_ones_sumo_applies() -> None:
    """maxSpeed (the file's, or SUMO's default for the class), length and emergencyDecel of every type, from libsumo."""
    import libsumo

    from coop_sim.scenario.limits import vehicle_limits
    from coop_sim.scenario.networks import NETWORKS, VTYPES_FILE

    libsumo.start(
        ["sumo", "--net-file", str(NETWORKS["highway3"].net_file), "--additional-files", str(VTYPES_FILE), "--no-step-log", "true"]
    )
    try:
        sumo = {
            t: (libsumo.vehicletype.getMaxSpeed(t), libsumo.vehicletype.getLength(t), libsumo.vehicletype.getEmergencyDecel(t))
            for t in vehicle_limits()
        }
    finally:
        libsumo.close()
    for t, lim in vehicle_limits().items():
        assert (lim.max_speed_mps, lim.length_m, lim.emergency_decel_mps2) == pytest.approx(sumo[t]), t
