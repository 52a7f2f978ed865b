"""The planner registry: planners by name, their parameters by dotted name, and every way a run
chooses one (scenario, sweep and study files, the command line) refused with one clear line when
the name or a parameter is wrong."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from coop_sim.apps.batch import batch_specs
from coop_sim.apps.cli import main
from coop_sim.apps.runner import planner_overrides
from coop_sim.apps.sweep import load_sweep, sweep_specs
from coop_sim.contracts.errors import PlannerError, ScenarioError
from coop_sim.planning.inputs import PlannerConfig
from coop_sim.planning.joint import JointConfig, JointPlanner
from coop_sim.planning.planner import Planner
from coop_sim.planning.registry import DEFAULT_PLANNER, PlannerEntry, choose, entry, planner_from_table, planner_names
from coop_sim.scenario import loader
from coop_sim.study import loader as study_loader
from coop_sim.study.design import schedule

REPO = Path(__file__).resolve().parents[2]


def config_of(sc):
    """The parameters a scenario's ``[planner]`` gives its planner."""
    return choose(sc.planner.name, dict(sc.planner.values)).config


def test_todays_planner_stays_by_name_and_the_joint_one_is_the_default() -> None:
    assert "longitudinal" in planner_names()
    found = entry("longitudinal")
    assert found.make is Planner and found.config is PlannerConfig and found.summary
    assert choose("longitudinal").config == PlannerConfig()
    assert DEFAULT_PLANNER == "joint" and entry("joint").make is JointPlanner
    assert choose().config == JointConfig() and choose().name == "joint"


def test_parameters_are_the_fields_nested_ones_by_dotted_name() -> None:
    params = entry("longitudinal").parameters()
    assert params["horizon_knots"] == 16 and params["least_risk.decel_mps2"] == 9.0
    assert "least_risk" not in params  # a group, not a value
    chosen = choose("longitudinal", {"least_risk": {"decel_mps2": 8}, "hysteresis": 4})
    assert chosen.config.least_risk.decel_mps2 == 8.0 and isinstance(chosen.config.least_risk.decel_mps2, float)
    assert chosen.config.hysteresis == 4.0
    assert chosen.config.least_risk.jerk_mps3 == PlannerConfig().least_risk.jerk_mps3  # the rest of the group kept
    assert choose("longitudinal", {"least_risk.decel_mps2": 8.0, "hysteresis": 4.0}) == chosen  # dotted or nested: the same


def test_the_recorded_parameters_are_canonical_json_of_every_parameter() -> None:
    a = choose("longitudinal", {"hysteresis": 4.0, "least_risk.decel_mps2": 8.0}).params_json()
    b = choose("longitudinal", {"least_risk": {"decel_mps2": 8.0}, "hysteresis": 4}).params_json()
    assert a == b  # equal parameters, equal text: a GROUP BY key
    decoded = json.loads(a)
    assert decoded["least_risk.decel_mps2"] == 8.0 and decoded["horizon_knots"] == 16
    assert list(decoded) == sorted(decoded) and " " not in a
    assert a != choose().params_json()


@pytest.mark.parametrize(
    ("name", "values", "says"),
    [
        ("zigzag", {}, ["'zigzag' is not known", "longitudinal"]),
        ("longitudinal", {"least_risk.decl_mps2": 8.0}, ["planner.least_risk.decl_mps2", "did you mean 'least_risk.decel_mps2'"]),
        ("longitudinal", {"hysteresis": True}, ["planner.hysteresis", "expected a finite number"]),
        ("longitudinal", {"horizon_knots": 8.5}, ["planner.horizon_knots", "expected a whole number"]),
        ("longitudinal", {"no_passing_on_the_right": 1}, ["planner.no_passing_on_the_right", "true or false"]),
        ("longitudinal", {"knot_dt_s": float("nan")}, ["planner.knot_dt_s", "finite"]),
        ("longitudinal", {"horizon_knots": 2}, ["horizon_knots must be >= 4"]),
        ("longitudinal", {"least_risk": 3.0}, ["planner.least_risk", "no such parameter"]),
    ],
)
def test_a_bad_planner_or_parameter_names_the_field_and_the_choices(name: str, values: dict, says: list[str]) -> None:
    with pytest.raises(PlannerError) as err:
        choose(name, values)
    assert all(s in str(err.value) for s in says), str(err.value)


def test_a_planner_that_fixes_a_parameter_refuses_it_and_lists_the_rest() -> None:
    # the way a second planner that is the same class with a switch on is registered
    variant = PlannerEntry("keep_right_off", "s", Planner, PlannerConfig, (("no_passing_on_the_right", False),))
    assert variant.defaults().no_passing_on_the_right is False
    assert "no_passing_on_the_right" not in variant.parameters()
    with pytest.raises(PlannerError, match="fixes it at False"):
        variant.configure({"no_passing_on_the_right": True})


def test_planner_table_name_must_be_a_string() -> None:
    with pytest.raises(PlannerError, match=r"planner\.name: expected a string"):
        planner_from_table({"name": 3})
    assert planner_from_table({}).name == DEFAULT_PLANNER


def test_scenario_file_chooses_the_planner_and_set_overrides_it(tmp_path: Path) -> None:
    text = (REPO / "scenarios" / "s1_truck_overtake.toml").read_text()
    f = tmp_path / "s.toml"
    f.write_text(text + '\n[planner]\nname = "longitudinal"\nhysteresis = 4.0\n[planner.least_risk]\ndecel_mps2 = 8.5\n')
    sc = loader.load(f)
    assert sc.planner.name == "longitudinal" and config_of(sc).hysteresis == 4.0 and config_of(sc).least_risk.decel_mps2 == 8.5
    assert config_of(loader.load(f, overrides=["planner.least_risk.decel_mps2=7"])).least_risk.decel_mps2 == 7.0
    sc = loader.load("s1_truck_overtake")  # no table: the default with its defaults
    assert (sc.planner.name, sc.planner.params_json) == (choose().name, choose().params_json())


def test_a_bad_planner_in_a_scenario_file_names_the_file(tmp_path: Path) -> None:
    f = tmp_path / "s.toml"
    f.write_text((REPO / "scenarios" / "s1_truck_overtake.toml").read_text() + '\n[planner]\nname = "longitudinal"\nhorizon = 9\n')
    with pytest.raises(ScenarioError, match=r"s\.toml: planner\.horizon: planner 'longitudinal' has no such parameter"):
        loader.load(f)


def test_a_sweep_file_chooses_the_planner_for_every_run(tmp_path: Path) -> None:
    f = tmp_path / "sw.toml"
    f.write_text(
        'name = "p"\nscenarios = ["s1_truck_overtake"]\nmodes = ["automated"]\n'
        '[planner]\nname = "longitudinal"\nleast_risk.decel_mps2 = 8.0\n[axes]\n"planner.hysteresis" = [2.0, 20.0]\n'
    )
    specs = sweep_specs(load_sweep(f), tmp_path / "out")
    assert len(specs) == 2
    chosen = [config_of(loader.load(s.scenario, seed=s.seed, overrides=list(s.overrides))) for s in specs]
    assert [c.hysteresis for c in chosen] == [2.0, 20.0] and {c.least_risk.decel_mps2 for c in chosen} == {8.0}


def test_a_sweep_file_with_a_bad_planner_is_refused(tmp_path: Path) -> None:
    f = tmp_path / "sw.toml"
    f.write_text(
        'name = "p"\nscenarios = ["s1_truck_overtake"]\nmodes = ["automated"]\n[planner]\nname = "nope"\n[axes]\n"ego.speed_mps" = [25.0]\n'
    )
    with pytest.raises(ScenarioError, match="planner 'nope' is not known"):
        sweep_specs(load_sweep(f), tmp_path / "out")
    f.write_text(
        'name = "p"\nscenarios = ["s1_truck_overtake"]\nmodes = ["reactive"]\n[planner]\nname = "longitudinal"\n[axes]\n"ego.speed_mps" = [25.0]\n'
    )
    with pytest.raises(ScenarioError, match="a reactive run has no planner"):
        load_sweep(f)


def _study(folder: Path, planner: str) -> Path:
    f = folder / "st.toml"
    f.write_text(
        f'name = "st"\nquestionnaire_dir = "{REPO / "studies" / "questionnaires"}"\n[factors]\nmode = ["automated"]\n'
        '[drives]\nscenarios = ["s1_truck_overtake"]\nset = ["duration_s=2"]\n'
        '[practice]\nscenario = "s1_truck_overtake"\nmode = "automated"\n' + planner
    )
    return f


def test_a_study_file_chooses_the_planner_of_every_drive_the_practice_too(tmp_path: Path) -> None:
    study = study_loader.load(_study(tmp_path, '[planner]\nname = "longitudinal"\nleast_risk.decel_mps2 = 8.0\n'))
    drives = schedule(study, 1)
    assert drives[0].practice and len(drives) == 2
    for d in drives:
        assert config_of(loader.load(d.scenario, overrides=list(d.overrides))).least_risk.decel_mps2 == 8.0


def test_a_study_file_with_a_bad_planner_parameter_is_refused(tmp_path: Path) -> None:
    with pytest.raises(ScenarioError, match=r"st\.toml: planner: .*planner\.least_risk\.decl_mps2"):
        study_loader.load(_study(tmp_path, "[planner]\nleast_risk.decl_mps2 = 8.0\n"))


@pytest.mark.parametrize(
    ("argv", "says"),
    [
        (["run", "s1_truck_overtake", "--mode", "automated", "--planner", "zigzag"], "planner 'zigzag' is not known; use one of"),
        (["run", "s1_truck_overtake", "--mode", "automated", "--set", "planner.hysterisis=3"], "did you mean 'hysteresis'"),
        (["run", "s1_truck_overtake", "--mode", "reactive", "--planner", "longitudinal"], "a reactive run has no planner"),
    ],
)
def test_the_command_line_refuses_a_bad_planner_in_one_line(argv: list[str], says: str, tmp_path: Path, capsys) -> None:
    code = main([*argv, "--out", str(tmp_path / "out")])
    err = capsys.readouterr().err
    assert code == 2 and says in err and len(err.strip().splitlines()) == 1, err
    assert "Traceback" not in err


def test_a_batch_with_a_bad_planner_fails_before_any_run(tmp_path: Path) -> None:
    with pytest.raises(ScenarioError, match="planner 'zigzag' is not known"):
        batch_specs(["s1_truck_overtake"], ["automated"], 1, 1, tmp_path, overrides=planner_overrides("zigzag", []))
    with pytest.raises(ScenarioError, match="a reactive run has no planner"):
        batch_specs(["s1_truck_overtake"], ["reactive"], 1, 1, tmp_path, overrides=planner_overrides("longitudinal", []))
    specs = batch_specs(["s1_truck_overtake"], ["reactive", "automated"], 1, 1, tmp_path, overrides=planner_overrides("longitudinal", []))
    assert [s.overrides for s in specs] == [('planner.name="longitudinal"',)] * 2


def test_list_planners_names_each_with_a_line_and_its_parameters(capsys) -> None:
    assert main(["list", "planners"]) == 0
    out = capsys.readouterr().out
    assert any(line.split()[:1] == ["joint"] and "(the default)" in line for line in out.splitlines())
    assert any(line.split()[:1] == ["longitudinal"] for line in out.splitlines())
    assert "lateral_weights.target" in out
    assert "least_risk.decel_mps2" in out and "= 9.0" in out
