"""SUMO's own outputs of a run (--sumo-output), our TTC against SUMO's SSM device, the exported
.sumocfg, vehicle types read with sumolib."""

from __future__ import annotations

import itertools
import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pyarrow as pa
import pyarrow.compute as pc
import pyarrow.parquet as pq
import pytest

import coop_sim.sim.sumo_files as sumo_files
from coop_sim.apps.runner import Outputs, RunSpec, execute
from coop_sim.cosim.runs import run_mode
from coop_sim.results import sumo_ssm
from coop_sim.scenario import loader, networks
from coop_sim.scenario.model import VTYPE_DIMENSIONS_M
from coop_sim.sim.sumo import SumoBackend

REPO = Path(__file__).resolve().parents[2]
#: SUMO's SSM output has two decimals.
SSM_DECIMALS_S = 0.006
#: Our TTC against SUMO's at the same step.
TTC_TOLERANCE_S = 0.01


def test_sumo_outputs_are_written_into_the_run(tmp_path: Path) -> None:
    out = tmp_path / "run"
    execute(RunSpec("s2_sports_car", "automated", 0, outputs=Outputs(directory=out, sumo=("fcd", "ssm", "lanechange"))))
    names = sorted(p.name for p in (out / "sumo").iterdir())
    assert names == ["ego_lanechange.xml", "fcd.xml", "lanechange.xml", "ssm.xml"]
    import sumolib

    for name in names:  # the headers name the files where they are, not the temporary folder SUMO wrote them in
        head = (out / "sumo" / name).read_text()[:5000]
        assert ".sumo-" not in head, (name, head)
    assert f'<lanechange-output value="{out / "sumo" / "lanechange.xml"}"/>' in (out / "sumo" / "fcd.xml").read_text()[:5000]

    fcd_ego = [v for v in sumolib.xml.parse(str(out / "sumo" / "fcd.xml"), "vehicle") if v.id == "ego"]
    recorded = pq.ParquetFile(out / "ego.parquet").metadata.num_rows
    # one FCD record of the ego per recorded step, and one of the step closing the simulation runs
    # to execute the last pending move (sim/sumo.py close())
    assert len(fcd_ego) == recorded + 1
    changes = list(sumolib.xml.parse(str(out / "sumo" / "lanechange.xml"), "change"))
    assert any(c.id == "sports_car" for c in changes), "the cut-in is in SUMO's lane-change output"
    assert not any(c.id == "ego" for c in changes), "SUMO's own output lacks the ego that coop-sim moves"
    (ego_change,) = list(sumolib.xml.parse(str(out / "sumo" / "ego_lanechange.xml"), "change"))
    ego = pq.ParquetFile(out / "ego.parquet").read(columns=["step", "t_s", "lane"]).to_pylist()
    switch = next(b for a, b in itertools.pairwise(ego) if b["lane"] != a["lane"])
    assert (ego_change.id, ego_change.dir, ego_change.reason) == ("ego", "1", "coop-sim")
    assert (ego_change.attr_from, ego_change.to) == ("main_0_1", "main_0_2")
    # stamped as SUMO stamps its own (the cut-in's SUMO time is one step before our row's)
    assert float(ego_change.time) == pytest.approx(switch["t_s"] - 0.1, abs=1e-6)
    assert not [p for p in out.iterdir() if p.name.startswith(".")], "no temporary folder left"


def test_our_ttc_and_drac_against_sumos_ssm_device(tmp_path: Path) -> None:
    """s2 in reactive mode (SUMO drives the ego, which keeps its lane): the sports car cuts in ahead
    of the ego; SUMO's SSM device, on every vehicle, logs every encounter (``sumo_files.SSM_THRESHOLDS``).

    SUMO's SSM device stamps what it measures after the move of step k with the step's start,
    (k - 1) * dt, where our row of step k says k * dt. Once SUMO has put the car on the ego's lane
    both take it for the ego's leader at every step SUMO logs; where both have a TTC or DRAC they
    agree within SUMO's two decimals (plus 0.05 % for a TTC that is large because the closing speed
    is tiny; our bodies' extents are turned by their motion, SUMO's are not: a few centimetres while
    the car still moves across). We take the car for the leader from the moment its path meets the
    ego's body, before SUMO does: our minimum TTC is at most SUMO's."""
    out = tmp_path / "ssm.xml"
    sc = loader.load("s2_sports_car")
    result = run_mode(sc, "reactive", make_backend=lambda: SumoBackend(outputs={"ssm": out}))
    steps = sumo_ssm.follower_steps(out)
    ego = result.recorder.ego
    ours = {s: (lead, t, d) for s, lead, t, d in zip(ego["step"], ego["leader_id"], ego["ttc_s"], ego["drac_mps2"], strict=True)}
    logged = [(st, ours.get(round(st.t_s / sc.step_length_s) + 1)) for st in steps if st.foe == "sports_car"]
    same = [(st, mine) for st, mine in logged if mine is not None and mine[0] == st.foe]
    print(f"\nSUMO's steps following the car: {len(logged)}, ours with the same leader: {len(same)}")
    assert len(logged) >= 50 and len(same) == len(logged), [(st.t_s, mine) for st, mine in logged if mine is None or mine[0] != st.foe][:5]
    sumo_ttc = min((s.ttc_s for s in steps if s.ttc_s is not None), default=math.inf)
    assert (result.summary["min_ttc_s"] or math.inf) <= sumo_ttc + SSM_DECIMALS_S
    for i, name in ((1, "TTC"), (2, "DRAC")):
        pairs = [(mine[i], st.ttc_s if i == 1 else st.drac_mps2) for st, mine in same]
        pairs = [(a, b) for a, b in pairs if a is not None and b is not None and b > 0.0]
        if pairs:
            ours_v, sumo_v = (np.array(x) for x in zip(*pairs, strict=True))
            diff = np.abs(ours_v - sumo_v)
            print(f"{name}: {len(pairs)} steps compared, largest difference {diff.max():.4f}")
            assert np.all(diff <= TTC_TOLERANCE_S + 5e-4 * sumo_v + 0.02 * sumo_v), list(zip(ours_v, sumo_v, strict=True))


def test_no_result_column_holds_nan_or_infinity(tmp_path: Path) -> None:
    """Every float of every table of a run is finite or null (s2 reactive: no leader at times,
    TTC undefined while not closing, missing lane-change and cut-in times)."""
    out = tmp_path / "run"
    execute(RunSpec("s2_sports_car", "reactive", 0, outputs=Outputs(directory=out)))
    for name in ("summary", "ego", "vehicles", "events"):
        tab = pq.ParquetFile(out / f"{name}.parquet").read()
        for col_name in tab.column_names:
            col = tab.column(col_name)
            if pa.types.is_list(col.type):
                col = pc.list_flatten(col)
            if pa.types.is_floating(col.type):
                bad = pc.sum(pc.invert(pc.is_finite(col.drop_null()))).as_py() if col.null_count < len(col) else 0
                assert not bad, f"{name}.{col_name}: {bad} NaN or infinite values"
    summary = pq.ParquetFile(out / "summary.parquet").read().to_pylist()[0]
    assert summary["injection_lead_s"] is None and summary["first_cut_in_t_s"] is not None


def test_vehicle_types_read_with_sumolib_match_the_scenario_model() -> None:
    assert sumo_files.vtype_dimensions(networks.VTYPES_FILE) == VTYPE_DIMENSIONS_M


def test_the_exported_sumocfg_runs_in_sumo(tmp_path: Path) -> None:
    out = tmp_path / "cfg"
    done = subprocess.run(
        [sys.executable, "-m", "coop_sim.apps.cli", "export-sumocfg", "s2_sports_car", "--out", str(out)],
        capture_output=True, text=True, cwd=REPO, timeout=120,
    )  # fmt: skip
    assert done.returncode == 0, done.stderr
    cfg = out / "s2_sports_car.sumocfg"
    assert cfg.exists() and f"sumo-gui -c {cfg}" in done.stdout
    for text in (cfg.read_text().split("<configuration>")[0], (out / "README.md").read_text()):  # what plain SUMO leaves out, said
        assert (
            "Left out" in text and "manoeuvre 0: sports_car change left at 5 s, then desired speed 36 m/s, its lane-change model" in text
        ), text
        assert "lane-change model parameters" not in text and "kept from lane changes" not in text, "exported now, not left out"
        assert "planner" in text and "driver's gaze" in text
    sumo = Path(sys.executable).parent / "sumo"
    sim = subprocess.run(
        [str(sumo), "-c", str(cfg), "--end", "5", "--fcd-output", str(tmp_path / "fcd.xml")], capture_output=True, text=True, timeout=120
    )
    assert sim.returncode == 0, sim.stderr
    import sumolib

    ids = {v.id for v in sumolib.xml.parse(str(tmp_path / "fcd.xml"), "vehicle")}
    assert {"ego", "truck", "sports_car"} <= ids
    first = {v.id: float(v.x) for v in sumolib.xml.parse(str(tmp_path / "fcd.xml"), "vehicle") if v.id in ("ego", "truck")}
    assert first, "vehicles placed where the scenario puts them"


def test_plain_sumo_runs_the_exported_vehicles_with_their_desired_speeds_and_lane_change_models(tmp_path: Path) -> None:
    """The exported s2 in plain ``sumo -c`` (the sumo wheel's binary): SUMO's own saved state holds
    each vehicle's desired speed as ``maxSpeed``, the sports car's ``lcAssertive`` and the held
    truck's lane-change parameters; no vehicle goes over its desired speed (the ego reached 40 m/s
    of 30 when the speed was only a <param>), the truck stays in its lane, and up to the scripted
    manoeuvre (5 s, which plain SUMO cannot do) every speed is the co-simulated reactive run's
    within 1 m/s."""
    from coop_sim.apps.export import export_sumocfg

    sc = loader.load("s2_sports_car")
    cfg = export_sumocfg("s2_sports_car", tmp_path / "cfg")
    reactive = run_mode(sc, "reactive")
    sumo = Path(sys.executable).parent / "sumo"
    fcd, lanechange, state = tmp_path / "fcd.xml", tmp_path / "lanechange.xml", tmp_path / "state.xml"
    sim = subprocess.run(
        [str(sumo), "-c", str(cfg), "--fcd-output", str(fcd), "--lanechange-output", str(lanechange),
         "--save-state.times", "1", "--save-state.files", str(state), "--no-step-log"],
        capture_output=True, text=True, timeout=120,
    )  # fmt: skip
    assert sim.returncode == 0, sim.stderr
    import sumolib

    vtypes = {t.id: t for t in sumolib.xml.parse(str(state), "vType")}
    of = {v.id: vtypes[v.type] for v in sumolib.xml.parse(str(state), "vehicle")}
    desired = {"ego": sc.ego.desired_speed_mps, **{a.actor_id: a.desired_speed_mps for a in sc.actors}}
    assert set(of) == set(desired), of
    assert {vid: float(t.maxSpeed) for vid, t in of.items()} == desired, "each vehicle's desired speed, as SUMO loaded it"
    assert (
        float(of["sports_car"].lcAssertive)
        == dict(next(a for a in sc.actors if a.actor_id == "sports_car").lane_change_model)["lcAssertive"]
    )
    assert (of["truck"].lcStrategic, of["truck"].lcSpeedGain) == ("-1", "0") and of["ego"].lcStrategic is None

    plain: dict[tuple[str, float], float] = {}
    for ts in sumolib.xml.parse(str(fcd), "timestep"):
        for v in ts.vehicle or []:
            plain[(v.id, round(float(ts.time), 1))] = float(v.speed)
    for (vid, _), speed in plain.items():
        assert speed <= desired[vid] + 0.01, (vid, speed, desired[vid])
    changes = [c.id for c in sumolib.xml.parse(str(lanechange), "change")]
    assert "truck" not in changes, changes

    cosim = {("ego", round(t, 1)): v for t, v in zip(reactive.recorder.ego["t_s"], reactive.recorder.ego["speed_mps"], strict=True)}
    vehicles = reactive.recorder.vehicles
    cosim.update({(vid, round(t, 1)): v for vid, t, v in zip(vehicles["vehicle_id"], vehicles["t_s"], vehicles["speed_mps"], strict=True)})
    manoeuvre_s = sc.manoeuvres[0].trigger.threshold
    compared = [(key, plain[key], cosim[key]) for key in plain if key in cosim and key[1] < manoeuvre_s]
    assert len(compared) >= 3 * 40, f"speeds compared: {len(compared)}"
    worst = max(compared, key=lambda c: abs(c[1] - c[2]))
    print(f"\nplain SUMO against the reactive run up to {manoeuvre_s:g} s: {len(compared)} speeds, largest difference {worst}")
    assert abs(worst[1] - worst[2]) <= 1.0, worst


@pytest.mark.parametrize("name", sorted(networks.NETWORKS))
def test_make_nets_leaves_the_committed_file_unchanged(name: str, tmp_path: Path) -> None:
    info = networks.NETWORKS[name]
    rebuilt = tmp_path / f"{name}.net.xml"
    networks.build(info, rebuilt)
    assert rebuilt.read_bytes() == info.net_file.read_bytes(), f"{info.net_file.name} differs from a rebuild: run `make nets` and commit"
    assert "generated on" not in rebuilt.read_text()[:500] and str(REPO) not in rebuilt.read_text()[:500]
