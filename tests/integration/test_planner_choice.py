"""A run's planner, chosen from the command line, a scenario file, a batch, a sweep file and a study
file, reaches the run (the controller drives with it) and is recorded beside its results, so a
dataset compares planners with a GROUP BY. Real SUMO runs of 2 s."""

from __future__ import annotations

import json
from pathlib import Path

import duckdb
import pytest

from coop_sim.apps.cli import main
from coop_sim.results import parquet_io

REPO = Path(__file__).resolve().parents[2]
SHORT = ("--set", "duration_s=2")


def recorded(summary: Path) -> tuple[str | None, dict | None]:
    row = parquet_io.read_columns(summary, ["planner", "planner_params"])
    params = row["planner_params"][0]
    return row["planner"][0], (json.loads(params) if params is not None else None)


def test_run_records_the_planner_of_the_command_line(tmp_path: Path) -> None:
    out = tmp_path / "run"
    argv = ["run", "s1_truck_overtake", "--mode", "automated", "--planner", "longitudinal", "--set", "planner.hysteresis=4", *SHORT]
    assert main([*argv, "--out", str(out)]) == 0
    name, params = recorded(out / "summary.parquet")
    assert name == "longitudinal" and params is not None and params["hysteresis"] == 4.0 and params["least_risk.decel_mps2"] == 9.0


def test_run_records_the_planner_of_the_scenario_file(tmp_path: Path) -> None:
    f = tmp_path / "s1_planned.toml"
    f.write_text(
        (REPO / "scenarios" / "s1_truck_overtake.toml").read_text() + '\n[planner]\nname = "longitudinal"\nleast_risk.decel_mps2 = 8.0\n'
    )
    assert main(["run", str(f), "--mode", "automated", *SHORT, "--out", str(tmp_path / "run")]) == 0
    assert recorded(tmp_path / "run" / "summary.parquet")[1]["least_risk.decel_mps2"] == 8.0  # type: ignore[index]
    assert main(["run", str(f), "--mode", "reactive", *SHORT, "--out", str(tmp_path / "reactive")]) == 0
    assert recorded(tmp_path / "reactive" / "summary.parquet") == (None, None)  # SUMO drove: no planner


def runs(out: Path) -> list[tuple]:
    return duckdb.execute(
        f"SELECT mode, planner, json_extract(planner_params, '$.\"least_risk.decel_mps2\"')::DOUBLE FROM read_parquet('{out}/runs.parquet') ORDER BY mode"
    ).fetchall()


def test_batch_records_the_planner_and_redoes_runs_of_another(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "batch"
    base = ["batch", "--scenarios", "s1_truck_overtake", "--modes", "reactive,automated", "--seeds", "1", "--jobs", "1", *SHORT]
    assert main([*base, "--planner", "longitudinal", "--set", "planner.least_risk.decel_mps2=8", "--out", str(out)]) == 0
    assert runs(out) == [("automated", "longitudinal", 8.0), ("reactive", None, None)]
    capsys.readouterr()
    assert main([*base, "--set", "planner.least_risk.decel_mps2=7", "--out", str(out)]) == 0
    printed = capsys.readouterr().out
    assert "automated seed 0" in printed and "reactive seed 0" not in printed  # only the run of the other parameters again
    assert runs(out) == [("automated", "joint", 7.0), ("reactive", None, None)]  # no --planner: the default, joint


def test_sweep_file_compares_planner_settings_by_group_by(tmp_path: Path) -> None:
    f = tmp_path / "planners.toml"
    f.write_text(
        'name = "planners"\nscenarios = ["s1_truck_overtake"]\nmodes = ["automated"]\nseeds = 1\n'
        '[planner]\nname = "longitudinal"\nhysteresis = 4.0\n[set]\nduration_s = 2.0\n'
        '[axes]\n"planner.least_risk.decel_mps2" = [7.0, 8.0]\n'
    )
    assert main(["sweep", str(f), "--jobs", "1", "--out", str(tmp_path / "out")]) == 0
    groups = duckdb.execute(
        f"SELECT planner, planner_params, count(*) FROM read_parquet('{tmp_path}/out/runs.parquet') GROUP BY ALL ORDER BY planner_params"
    ).fetchall()
    assert len(groups) == 2 and {g[0] for g in groups} == {"longitudinal"}
    decoded = [json.loads(g[1]) for g in groups]
    assert sorted(d["least_risk.decel_mps2"] for d in decoded) == [7.0, 8.0] and {d["hysteresis"] for d in decoded} == {4.0}


def test_study_file_chooses_the_planner_of_its_drives(tmp_path: Path) -> None:
    f = tmp_path / "st.toml"
    f.write_text(
        f'name = "st"\nquestionnaire_dir = "{REPO / "studies" / "questionnaires"}"\n[factors]\nmode = ["automated"]\n'
        '[drives]\nscenarios = ["s1_truck_overtake"]\nset = ["duration_s=2"]\n'
        '[planner]\nname = "longitudinal"\nleast_risk.decel_mps2 = 8.0\n'
    )
    assert main(["study", "simulate", str(f), "--participants", "1", "--jobs", "1", "--out", str(tmp_path / "out")]) == 0
    summaries = sorted((tmp_path / "out").rglob("summary.parquet"))
    assert summaries
    for s in summaries:
        name, params = recorded(s)
        assert name == "longitudinal" and params is not None and params["least_risk.decel_mps2"] == 8.0
