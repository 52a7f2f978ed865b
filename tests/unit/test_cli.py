"""The command line as a user meets it: ``--version``, a help line and the default of every option
of every subcommand, ``coop-sim list``, and where ``make-gaze`` writes."""

from __future__ import annotations

import argparse
import tomllib
from pathlib import Path

import pytest

from coop_sim import __version__
from coop_sim.apps import cli, commands, listing
from coop_sim.paths import scenarios_dir, user_config_dir, user_data_dir, zenoh_configs

REPO = Path(__file__).resolve().parents[2]


def subparsers(parser: argparse.ArgumentParser, prefix: str = "coop-sim") -> dict[str, argparse.ArgumentParser]:
    out = {prefix: parser}
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            for name, sub in action.choices.items():
                out |= subparsers(sub, f"{prefix} {name}")
    return out


def test_every_option_of_every_subcommand_has_a_help_line_and_names_its_default() -> None:
    parsers = subparsers(cli.build_parser())
    assert {"coop-sim run", "coop-sim batch", "coop-sim list", "coop-sim make-gaze", "coop-sim serve"} <= set(parsers)
    missing = [
        f"{prog} {a.option_strings or a.dest}"
        for prog, p in parsers.items()
        for a in p._actions
        if not isinstance(a, argparse._SubParsersAction) and not (a.help or "").strip()
    ]
    assert not missing, f"options without a help line: {missing}"
    batch = parsers["coop-sim batch"].format_help()
    assert "(default: 2)" in " ".join(batch.split()), "a default is shown"  # --jobs
    assert "(default: None)" not in " ".join(p.format_help() for p in parsers.values()), "no default where there is none"


def test_version(capsys) -> None:
    with pytest.raises(SystemExit) as done:
        cli.build_parser().parse_args(["--version"])
    assert done.value.code == 0 and capsys.readouterr().out.strip() == f"coop-sim {__version__}"


def test_list_scenarios_names_every_scenario_file_with_its_description(capsys) -> None:
    assert cli.main(["list", "scenarios"]) == 0
    out = capsys.readouterr().out
    for path in sorted(scenarios_dir().glob("*.toml")):
        description = tomllib.loads(path.read_text())["description"]
        assert any(line.split(None, 1) == [path.stem, description] for line in out.splitlines()), (path.stem, out)


def test_list_displays_sweeps_and_studies(capsys, tmp_path) -> None:
    assert cli.main(["list", "displays"]) == 0
    assert {"paper3", "monitor"} <= {line.split()[0] for line in capsys.readouterr().out.splitlines()[1:]}
    _, sweeps = listing.entries("sweeps", REPO)
    assert {name for name, _ in sweeps} == {p.stem for p in (REPO / "sweeps").glob("*.toml")} and all(d for _, d in sweeps)
    header, studies = listing.entries("studies", REPO)
    assert {name for name, _ in studies} == {p.stem for p in (REPO / "studies").glob("*.toml")}, header
    header, none = listing.entries("sweeps", tmp_path)
    assert none == [] and "no sweeps/ folder" in header


def test_list_configs_names_every_shipped_zenoh_config_with_its_endpoints(capsys) -> None:
    """The names ``--zenoh-config`` takes from a wheel, each with what its file listens on or
    connects to (the LAN service on every interface, its bridge and HMI at the simulator PC)."""
    assert cli.main(["list", "configs"]) == 0
    out = capsys.readouterr().out
    rows = {line.split(None, 1)[0]: line.split(None, 1)[1] for line in out.splitlines()[1:]}
    assert set(rows) == set(zenoh_configs()) and {"bridge", "cosim", "hmi", "lan/bridge", "lan/cosim", "lan/hmi"} <= set(rows), out
    assert rows["lan/cosim"] == "listens on tls/0.0.0.0:7447" and rows["cosim"] == "listens on tls/127.0.0.1:7447", out
    assert rows["lan/bridge"] == rows["lan/hmi"] == "connects to tls/SIMULATOR-PC:7447", out
    assert "--zenoh-config NAME" in out.splitlines()[0], out


def test_user_folders_follow_xdg(monkeypatch, tmp_path) -> None:
    monkeypatch.setenv("HOME", str(tmp_path))
    monkeypatch.delenv("XDG_DATA_HOME", raising=False)
    monkeypatch.delenv("XDG_CONFIG_HOME", raising=False)
    assert user_data_dir() == tmp_path / ".local/share/coop-sim" and user_config_dir() == tmp_path / ".config/coop-sim"
    assert commands.gaze_sessions_dir() == tmp_path / ".local/share/coop-sim/gaze"
    monkeypatch.setenv("XDG_DATA_HOME", str(tmp_path / "data"))
    monkeypatch.setenv("XDG_CONFIG_HOME", "relative/ignored")  # the spec: a relative path is ignored
    assert user_data_dir() == tmp_path / "data/coop-sim" and user_config_dir() == tmp_path / ".config/coop-sim"


DEEP = "a = " + "[" * 50_000 + "]" * 50_000 + "\n"
NOT_UTF8 = b'name = "x"\n\xff\xfe = 1\n'

#: Bad command lines, each refused before anything opens: (arguments, what the one line must say).
#: ``{deep}`` and ``{latin1}``: a TOML file nested 50,000 deep, one that is not UTF-8.
BAD_LINES = [
    (["serve", "--speed", "1e-300"], "serve --speed 1e-300: a multiple of real time from 0.01 to 1000"),
    (["serve", "--speed", "1e300"], "serve --speed 1e+300"),
    (["serve", "--wait", "1e300"], "serve --wait 1e+300: seconds from 0 (start at once) to 3600"),
    (["serve", "--seed", "1000000000000000000000000000000"], "to 2147483647 (SUMO's seed is a 32-bit integer)"),
    (["serve", "--seed", "2147483648"], "'2147483648': give 0 (the nominal scenario) to 2147483647"),
    (["serve", "--layers", "off", "--driver-layers", "on"], "--layers off with --driver-layers on: a drive without the GUI's layers has none"),
    (["run", "s1_truck_overtake", "--out", "x", "--seed", "-1"], "--seed: '-1': give 0 (the nominal scenario)"),
    (["export-sumocfg", "s1_truck_overtake", "--out", "x", "--seed", "1e3"], "--seed: '1e3'"),
    (["batch", "--out", "x", "--seeds", "2147483649"], "--seeds: '2147483649': give 1 to 2147483648"),
    (["serve", "--zenoh-port", "-1"], "'-1' is not a TCP port: give 1..65535, or 0 for a free one"),
    (["serve", "--zenoh-port", "70000"], "'70000' is not a TCP port"),
    (["run", "s1_truck_overtake", "--out", "x", "--zenoh-port", "65536"], "'65536' is not a TCP port"),
    (["hmi", "--port", "-1"], "--port: '-1' is not a TCP port"),
    (["hmi", "--zenoh-port", "0"], "--zenoh-port: '0' is not a TCP port: give 1..65535"),
    (["bridge", "replay", "f", "--session", "s", "--port", "0"], "--port: '0' is not a TCP port: give 1..65535"),
    (["bridge", "replay", "f", "--session", "s", "--idle-timeout", "nan"], "--idle-timeout: 'nan': give seconds > 0 and at most 86400"),
    (["bridge", "replay", "f", "--session", "s", "--start-timeout", "-1"], "--start-timeout: '-1'"),
    (["bridge", "lsl", "--session", "s", "--resolve-timeout", "inf"], "--resolve-timeout: 'inf': give seconds > 0 and at most 3600"),
    (["sweep", "{deep}", "--out", "x"], "{deep}: not a readable TOML sweep file (arrays or tables nested too deep to read"),
    (["sweep", "{latin1}", "--out", "x"], "{latin1}: not a readable TOML sweep file (not UTF-8 text"),
    (["study", "check", "{deep}"], "{deep}: not valid TOML (arrays or tables nested too deep to read"),
    (["study", "check", "{latin1}"], "{latin1}: not valid TOML (not UTF-8 text"),
    (["bridge", "lsl", "--session", "s", "--mapping", "{deep}"], "{deep}: not a TOML mapping file (arrays or tables nested too deep"),
    (["bridge", "lsl", "--session", "s", "--mapping", "{latin1}"], "{latin1}: not a TOML mapping file (not UTF-8 text"),
    (["hmi", "--display", "{deep}", "--replay", "x"], "{deep}: not a TOML display file (arrays or tables nested too deep"),
]  # fmt: skip


@pytest.mark.parametrize(("argv", "must"), BAD_LINES, ids=[" ".join(a) for a, _ in BAD_LINES])
def test_a_bad_command_line_is_one_line_naming_the_argument_or_file(argv: list[str], must: str, tmp_path, capsys) -> None:
    deep, latin1 = tmp_path / "deep.toml", tmp_path / "latin1.toml"
    deep.write_text(DEEP)
    latin1.write_bytes(NOT_UTF8)
    argv = [a.format(deep=deep, latin1=latin1) for a in argv]
    try:
        code = cli.main(argv)
    except SystemExit as exc:  # the parser's refusal
        code = exc.code
    err = capsys.readouterr().err
    lines = [ln for ln in err.splitlines() if ln.strip() and "INFO|" not in ln]
    assert code == 2 and len(lines) == 1 and "Traceback" not in err, err
    assert must.format(deep=deep, latin1=latin1) in lines[0], lines[0]


def test_a_scenario_seed_beyond_sumo_s_is_refused_by_the_loader() -> None:
    from coop_sim.contracts.errors import ScenarioError
    from coop_sim.scenario import loader

    with pytest.raises(
        ScenarioError, match=r"seed 2147483648 is beyond SUMO's seeds \(a 32-bit integer\); use 0 \(nominal\) to 2147483647"
    ):
        loader.load("s1_truck_overtake", seed=2**31)
    assert loader.load("s1_truck_overtake", seed=2**31 - 1).seed == 2**31 - 1
