"""A wheel of coop-sim, installed in a fresh venv, runs from another directory: scenarios,
networks, gaze sessions, the bridges (``coop-sim bridge``), Zenoh configs, the HMI page and the
study files with their questionnaires all ship
inside the package; the wheel holds nothing else, and what the commands make for the user goes to
the user's folders. The installed commands run without ``PYTHONPATH`` (a checkout on it would be
imported instead of the wheel)."""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
import sysconfig
import urllib.error
import urllib.request
from pathlib import Path

import pyarrow.parquet as pq
import pytest

from tests.helpers import REPO, Process, wait_until

#: The installed commands' environment: this one without a checkout on the import path.
ENV = {k: v for k, v in os.environ.items() if k != "PYTHONPATH"}


@pytest.fixture(scope="module")
def installed(tmp_path_factory) -> Path:
    """A fresh venv with the wheel (no editable install, no checkout on its path). Its dependencies
    come from the project's venv through a path file, so nothing is downloaded twice."""
    tmp = tmp_path_factory.mktemp("wheel")
    # setuptools' build folder and egg-info in the checkout keep what an earlier build copied or
    # listed (a module since removed, or a file of a folder since excluded, would ship again): start
    # from neither
    shutil.rmtree(REPO / "build", ignore_errors=True)
    shutil.rmtree(REPO / "coop_sim.egg-info", ignore_errors=True)
    build = subprocess.run(
        [sys.executable, "-m", "pip", "wheel", "--quiet", "--no-deps", "-w", str(tmp / "dist"), str(REPO)],
        capture_output=True, text=True, timeout=300,
    )  # fmt: skip
    assert build.returncode == 0, build.stderr[-3000:]
    (wheel,) = (tmp / "dist").glob("coop_sim-*.whl")
    venv = tmp / "venv"
    subprocess.run([sys.executable, "-m", "venv", "--without-pip", str(venv)], check=True, timeout=120)
    site = Path(
        subprocess.check_output(
            [venv / "bin" / "python", "-c", "import sysconfig; print(sysconfig.get_paths()['purelib'])"], text=True
        ).strip()
    )
    (site / "project_deps.pth").write_text(sysconfig.get_paths()["purelib"] + "\n")
    # --ignore-installed: the project's own coop-sim (seen through the path file) is not this wheel
    inst = subprocess.run(
        [sys.executable, "-m", "pip", "--python", str(venv / "bin" / "python"), "install", "--quiet", "--no-deps", "--ignore-installed", str(wheel)],
        capture_output=True, text=True, timeout=300,
    )  # fmt: skip
    assert inst.returncode == 0, inst.stderr[-3000:]
    return venv


def test_the_installed_package_is_not_the_checkout(installed, tmp_path) -> None:
    where = subprocess.check_output(
        [installed / "bin" / "python", "-c", "import coop_sim; print(coop_sim.__file__)"], text=True, cwd=tmp_path, env=ENV
    )
    assert str(installed) in where and str(REPO) not in where


def test_the_bridges_are_commands_of_the_wheel_and_gaze_holds_data_only(installed, tmp_path) -> None:
    import zipfile

    (wheel,) = (installed.parent / "dist").glob("coop_sim-*.whl")
    names = zipfile.ZipFile(wheel).namelist()
    assert "coop_sim/bridges/lsl.py" in names and "coop_sim/bridges/replay.py" in names
    assert not [n for n in names if n.startswith("coop_sim/_data/gaze/") and n.endswith(".py")], "gaze/ ships as data only"
    for bridge, option in (("lsl", "--mapping"), ("replay", "--lockstep")):
        done = subprocess.run(
            [installed / "bin" / "coop-sim", "bridge", bridge, "--help"], capture_output=True, text=True, cwd=tmp_path, timeout=60, env=ENV
        )
        assert done.returncode == 0 and option in done.stdout, done.stderr


def test_the_wheel_holds_only_the_packages_files(installed) -> None:
    """Every file of the wheel is a file of the repository (the data folders through their links in
    coop_sim/_data), or the page's three.js from npm; nothing of npm's but that, no Python but the
    package's modules."""
    import zipfile

    (wheel,) = (installed.parent / "dist").glob("coop_sim-*.whl")
    names = [n for n in zipfile.ZipFile(wheel).namelist() if not n.split("/")[0].endswith(".dist-info")]
    tracked = set(subprocess.check_output(["git", "ls-files"], cwd=REPO, text=True).splitlines())
    three = {f"coop_sim/_data/services/hmi/node_modules/three/build/three.{m}.js" for m in ("module", "core")}
    assert three <= set(names), "the page's three.js ships"
    built = {"coop_sim/_revision.txt"}  # the commit the wheel was built from (setup.py)
    assert built <= set(names), "the wheel names its revision"
    foreign = []
    for name in names:
        parts = name.split("/")
        source = "/".join(parts[2:]) if parts[:2] == ["coop_sim", "_data"] else name
        if name not in three | built and source not in tracked:
            foreign.append(name)
    assert not foreign, f"files in the wheel that are not the package's: {foreign}"
    assert not [n for n in names if n.startswith("coop_sim/_data/") and n.endswith(".py")], "the data folders ship data only"
    assert "coop_sim/_data/services/demo.py" not in names


def test_the_installed_package_names_the_commit_it_was_built_from(installed, tmp_path) -> None:
    """From another directory, where no git answers, the wheel's revision is the checkout's commit
    (what runs record as ``git_revision`` and the report and its figures name): not "unknown"."""
    head = subprocess.check_output(["git", "rev-parse", "--short", "HEAD"], cwd=REPO, text=True).strip()
    code = "from coop_sim.revision import built_revision, revision; print(built_revision(), revision())"
    out = subprocess.check_output([installed / "bin" / "python", "-c", code], text=True, cwd=tmp_path, env=ENV).split()
    assert out[0] == out[1] and out[0].removesuffix("+dirty") == head, out


@pytest.mark.timeout(300)
def test_the_installed_commands_a_new_user_meets(installed, tmp_path) -> None:
    """``--version``, ``list scenarios``, ``bridge lsl --help`` and ``make-gaze``, which writes into
    the user's data folder (HOME here), never into the installed package."""
    from coop_sim import __version__

    exe = str(installed / "bin" / "coop-sim")
    env = {**ENV, "HOME": str(tmp_path / "home")}
    env.pop("XDG_DATA_HOME", None)

    def run(*args: str, timeout: float = 60) -> str:
        done = subprocess.run([exe, *args], capture_output=True, text=True, cwd=tmp_path, timeout=timeout, env=env)
        assert done.returncode == 0, (args, done.stderr[-3000:])
        return done.stdout

    assert run("--version").strip() == f"coop-sim {__version__}"
    listed = run("list", "scenarios")
    assert str(installed) in listed.splitlines()[0], "the installed package's scenarios"
    assert {"s1_truck_overtake", "s2_sports_car", "s3_ramp_merge"} <= {line.split()[0] for line in listed.splitlines()[1:]}
    assert "--mapping" in run("bridge", "lsl", "--help")
    site = Path(run("list", "displays").splitlines()[0].split(" in ", 1)[1].rstrip(":")).parents[2]  # .../site-packages/coop_sim
    before = {p: p.stat().st_mtime_ns for p in site.rglob("*") if p.is_file()}
    out = run("make-gaze", "--scenarios", "s2_sports_car", timeout=240)
    made = tmp_path / "home" / ".local" / "share" / "coop-sim" / "gaze" / "s2_sports_car.gaze.jsonl"
    assert made.is_file() and str(made) in out, out
    assert json.loads(made.read_text().splitlines()[0]), "a session file"
    after = {p: p.stat().st_mtime_ns for p in site.rglob("*") if p.is_file() and "__pycache__" not in p.parts}
    assert after == {p: t for p, t in before.items() if "__pycache__" not in p.parts}, "nothing in the installed package changed"


@pytest.mark.timeout(600)
def test_the_installed_package_simulates_its_own_study_by_name(installed, tmp_path) -> None:
    """``coop-sim study simulate paper_pilot`` from a folder without ``studies/``: the shipped study
    file and questionnaires, one virtual participant's drives and answers, and its report."""
    exe = str(installed / "bin" / "coop-sim")

    def run(*args: str, timeout: float = 60) -> str:
        done = subprocess.run([exe, *args], capture_output=True, text=True, cwd=tmp_path, timeout=timeout, env=ENV)
        assert done.returncode == 0, (args, done.stdout[-2000:], done.stderr[-3000:])
        return done.stdout

    listed = run("list", "studies")
    assert str(installed) in listed.splitlines()[0] and "paper_pilot" in listed
    run("study", "simulate", "paper_pilot", "--participants", "1", "--out", "pilot", "--jobs", "2", timeout=540)
    drives = pq.read_table(tmp_path / "pilot" / "drives" / "participant=V01" / "drives.parquet").to_pylist()
    assert len(drives) == 7 and {d["status"] for d in drives} == {"done"}, drives
    assert (tmp_path / "pilot" / "protocol" / "questionnaires" / "van_der_laan.toml").is_file()
    assert list((tmp_path / "pilot" / "responses").rglob("responses.parquet"))
    run("study", "report", "pilot", timeout=120)
    assert "paper_pilot" in (tmp_path / "pilot" / "report" / "index.html").read_text()


@pytest.mark.timeout(120)
def test_the_installed_lsl_bridge_takes_a_tobii_stream_and_a_marker_press_to_a_selection(installed, tmp_path) -> None:
    pytest.importorskip("pylsl")
    from tests.system.test_lsl import check_points, drive

    got = drive(tmp_path, "tobii_pro", marker_press=True, exe=str(installed / "bin" / "coop-sim"))
    assert got["picked"] == ["sports_car"], got
    assert check_points(got) > 50


@pytest.mark.timeout(120)
@pytest.mark.parametrize("layout", sorted(__import__("tests.system.test_lsl_layouts", fromlist=["LAYOUTS"]).LAYOUTS))
def test_the_installed_lsl_bridge_takes_every_vendor_layout(installed, tmp_path, layout) -> None:
    """Each vendor layout's test outlet through the wheel's ``coop-sim bridge lsl`` and its shipped
    mapping: lost eyes invalid, a tracker clock 2 s off corrected (tests/system/test_lsl_layouts.py)."""
    from tests.system.test_lsl_layouts import check, run_layout

    run = run_layout(tmp_path, layout, exe=str(installed / "bin" / "coop-sim"))
    check(layout, run)
    assert ", 0 refused (" in run["output"], run["output"]


@pytest.mark.timeout(300)
@pytest.mark.parametrize("transport", ["inprocess", "zenoh"])
def test_a_cooperative_run_from_another_directory(installed, tmp_path, transport) -> None:
    from coop_sim.apps.headless import free_port

    cmd = [installed / "bin" / "coop-sim", "run", "s2_sports_car", "--mode", "cooperative", "--out", "X", "--transport", transport]
    run = subprocess.run(
        [*map(str, cmd), "--zenoh-port", str(free_port())], capture_output=True, text=True, cwd=tmp_path, timeout=240, env=ENV
    )
    assert run.returncode == 0, run.stderr[-3000:]
    events = pq.ParquetFile(tmp_path / "X" / "events.parquet").read().to_pylist()
    assert any(e["kind"] == "injection" and e["vehicle_id"] == "sports_car" for e in events), "the recorded session was found and used"


@pytest.mark.timeout(120)
def test_the_installed_hmi_serves_its_page(installed, tmp_path) -> None:
    from coop_sim.apps.headless import free_port

    port = free_port()
    (tmp_path / "run").mkdir()
    with Process(str(installed / "bin" / "coop-sim"), "hmi", "--port", str(port), "--session", "pkg", "--zenoh-port", str(free_port()),
                 log=tmp_path / "hmi.log") as hmi:  # fmt: skip
        hmi.wait_for_output("HMI: http://", 60)

        def get(path: str) -> tuple[int, bytes]:
            with urllib.request.urlopen(f"http://127.0.0.1:{port}{path}", timeout=10) as r:
                return r.status, r.read()

        status, page = wait_until(lambda: get("/"), 30, "the page")
        assert status == 200 and b'<script type="module"' in page
        for script in [line.split('src="')[1].split('"')[0] for line in page.decode().splitlines() if 'type="module" src=' in line]:
            assert get(script)[0] == 200, script
        for module in sorted((REPO / "services" / "hmi" / "js").glob("*.js")):  # every module the page imports
            assert get(f"/static/js/{module.name}")[0] == 200, module.name
        assert get("/vendor/three/three.module.js")[0] == 200 and get("/vendor/three/three.core.js")[0] == 200
        assert json.loads(get("/api/config")[1])["mode"] == "live"
        for private in (
            "/static/package.json",
            "/static/node_modules/three/package.json",
            "/static/eslint.config.js",
            "/static/../pyproject.toml",
        ):
            with pytest.raises(urllib.error.HTTPError) as err:
                get(private)
            assert err.value.code in (403, 404), private
