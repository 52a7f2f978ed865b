"""``coop-sim study simulate`` on a small study (real SUMO runs on the local pool): the study
dataset as DuckDB, Polars, pyarrow and pandas read it with hive partitioning only, every drive and
answer once, synthetic marked, resumable; ``coop-sim study report`` on it."""

from __future__ import annotations

import re
import subprocess
import sys
from pathlib import Path

import duckdb
import pandas as pd
import polars as pl
import pyarrow.dataset as ds
import pytest

REPO = Path(__file__).resolve().parents[2]
CLI = [sys.executable, "-m", "coop_sim.apps.cli"]
PARTICIPANTS = 4
TABLES = ("summary", "ego", "vehicles", "events", "responses", "drives", "participants")


def small_study(folder: Path, variants: str = "[0, 1]", drive_set: str = "[]") -> Path:
    """s2 in both modes with two variants, a practice drive, a drive item and a block questionnaire
    (``drive_set``: the drives' scenario overrides, e.g. a shorter drive)."""
    f = folder / "small.toml"
    f.write_text(
        f'name = "small"\ntitle = "a small study"\nquestionnaire_dir = "{REPO / "studies" / "questionnaires"}"\nseed = 5\n'
        '[factors]\nmode = ["automated", "cooperative"]\n'
        f'[drives]\nscenarios = ["s2_sports_car"]\nvariants = {variants}\nset = {drive_set}\n'
        '[practice]\nscenario = "s2_sports_car"\nmode = "cooperative"\n'
        '[questionnaires]\nafter_drive = ["comfort"]\nafter_block = ["van_der_laan"]\n'
    )
    return f


def simulate(study: Path, out: Path, *extra: str, participants: int = PARTICIPANTS) -> subprocess.CompletedProcess:
    cmd = [*CLI, "study", "simulate", str(study), "--participants", str(participants), "--out", str(out), *extra]
    return subprocess.run(cmd, capture_output=True, text=True, cwd=REPO, timeout=600)


@pytest.fixture(scope="module")
def study_out(tmp_path_factory) -> Path:
    folder = tmp_path_factory.mktemp("study")
    out = folder / "out"
    done = simulate(small_study(folder), out, "--jobs", "2")
    assert done.returncode == 0, done.stdout + done.stderr
    # the automated drives are shared; each participant's cooperative ones are its style's own
    assert "4 virtual participants, 20 drives, 10 distinct runs" in done.stdout, done.stdout
    return out


def test_every_drive_and_answer_is_there_once(study_out: Path) -> None:
    def q(sql: str) -> list[tuple]:  # T(table): the table read with hive partitioning
        return duckdb.execute(
            re.sub(r"T\((\w+)\)", rf"read_parquet('{study_out}/\1/**/*.parquet', hive_partitioning = true)", sql)
        ).fetchall()

    assert q("SELECT count(*), count(DISTINCT (participant, drive)) FROM T(drives)") == [(20, 20)]
    assert q("SELECT count(*) FROM T(drives) WHERE status = 'done'") == [(20,)]
    # per participant: 4 drives with the comfort item, 2 block ends with the 9 acceptance items
    assert q("SELECT participant, count(*) FROM T(responses) GROUP BY 1 ORDER BY 1") == [(f"V0{k}", 4 + 2 * 9) for k in range(1, 5)]
    assert q("SELECT count(*) FROM T(responses) GROUP BY participant, drive, questionnaire, item HAVING count(*) > 1") == []
    assert q("SELECT count(DISTINCT (participant, drive)) FROM T(summary)") == [(20,)]
    assert q("SELECT bool_and(synthetic) FROM T(responses)") == [(True,)] and q("SELECT bool_and(synthetic) FROM T(participants)") == [
        (True,)
    ]
    # Williams for two conditions: two order groups, two participants each
    assert q("SELECT order_group, count(*) FROM T(participants) GROUP BY 1 ORDER BY 1") == [(0, 2), (1, 2)]
    assert q("SELECT participant, style FROM T(participants) ORDER BY 1") == [
        ("V01", "early"), ("V02", "late"), ("V03", "never"), ("V04", "wrong_vehicle")
    ]  # fmt: skip
    first = q("SELECT mode, count(*) FROM T(drives) WHERE drive = 1 GROUP BY 1 ORDER BY 1")
    assert first == [("automated", 2), ("cooperative", 2)]
    # a drive's run tables carry its scenario, mode and seed; the practice drive is drive 0
    assert q("SELECT DISTINCT mode, seed FROM T(summary) WHERE drive = 0") == [("cooperative", 0)]


@pytest.mark.parametrize("table", TABLES)
def test_four_readers_open_each_table_with_hive_partitioning_only(study_out: Path, table: str) -> None:
    glob = f"{study_out}/{table}/**/*.parquet"
    n = duckdb.execute(f"SELECT count(*) FROM read_parquet('{glob}', hive_partitioning = true)").fetchone()
    assert n is not None and n[0] > 0
    frame = pl.scan_parquet(glob, hive_partitioning=True).collect()
    assert frame.height == n[0] and frame.schema["participant"] == pl.String
    tab = ds.dataset(study_out / table, format="parquet", partitioning="hive").to_table()
    assert tab.num_rows == n[0] and set(tab.column("participant").to_pylist()) == {f"V0{k}" for k in range(1, 5)}
    assert len(pd.read_parquet(study_out / table)) == n[0]


def test_the_table_trees_hold_their_table_files_only(study_out: Path) -> None:
    for table in TABLES:
        files = [p.relative_to(study_out / table).as_posix() for p in (study_out / table).rglob("*") if p.is_file()]
        deep = table not in ("drives", "participants")
        pattern = re.compile(rf"participant=V\d\d/{'drive=[0-9]+/' if deep else ''}{table}\.parquet")
        assert files and all(pattern.fullmatch(f) for f in files), [f for f in files if not pattern.fullmatch(f)]
    assert {p.name for p in study_out.iterdir()} == {*TABLES, "batch", "protocol", "session"}


def test_cooperative_drives_keep_their_drivers_session_and_replay_with_its_gaze(study_out: Path) -> None:
    from coop_sim.hmi.replay import load_batch_run

    coop = duckdb.execute(
        f"SELECT participant, drive FROM read_parquet('{study_out}/drives/**/*.parquet', hive_partitioning = true) "
        "WHERE mode = 'cooperative' ORDER BY 1, 2"
    ).fetchall()
    kept = sorted(
        (p.parent.parent.name.split("=")[1], int(p.parent.name.split("=")[1])) for p in (study_out / "session").rglob("*")
        if p.is_file()
    )  # fmt: skip
    assert kept == coop and all(p.name == "session.gaze.jsonl" for p in (study_out / "session").rglob("*") if p.is_file())
    participant, drive = coop[-1]
    replay = load_batch_run(study_out, f"participant={participant}/drive={drive}")
    assert replay["gaze"], "the replay of a study drive shows the driver's gaze"


def test_simulate_again_resumes_without_running_anything(study_out: Path, tmp_path: Path) -> None:
    before = {p: p.read_bytes() for p in study_out.rglob("responses.parquet")}
    again = simulate(small_study(tmp_path), study_out)
    assert again.returncode == 0, again.stdout + again.stderr
    assert "0 runs to do, 10 already done" in again.stdout
    assert {p: p.read_bytes() for p in study_out.rglob("responses.parquet")} == before
    other = small_study(tmp_path, variants="[0]")
    refused = simulate(other, study_out)
    assert refused.returncode == 2 and "holds another study's dataset" in refused.stderr


def test_the_report_shows_the_comparisons_with_n_the_hypothesis_and_the_power_table(study_out: Path) -> None:
    done = subprocess.run([*CLI, "study", "report", str(study_out)], capture_output=True, text=True, cwd=REPO, timeout=300)
    assert done.returncode == 0, done.stdout + done.stderr
    page = (study_out / "report" / "index.html").read_text()
    assert page.count("SYNTHETIC DATA") == 2, "the synthetic banner at the top and the bottom"
    for heading in ("Objective measures, within subjects", "Subjective measures", "The paper's hypothesis", "Power", "Provenance"):
        assert heading in page
    # the contrast with its n, its paired t with 3 degrees of freedom, and the n of pairs last
    assert re.search(
        r"peak braking</td><td>cooperative - automated</td>.*?\(n = 4\)</td><td>t\(3\) = -?[0-9.]+</td>.*?<td>4</td></tr>", page
    )
    # lead times exist in cooperative drives only: never a contrast against drives without interventions
    assert (
        "intervention lead time (cut-in start minus injection): not compared for cooperative - automated (values only in cooperative)"
        in page
    )
    assert "Acceptance of the system: satisfying" in page and "<svg" in page
    assert "s2_sports_car" in page and "sports_car injected" in page, "each participant's presses: when and on whom"
    styles = re.findall(r"<tr><td>(V0\d)</td><td>\d</td><td>[^<]*</td><td>([a-z_]+) \(synthetic\)</td>", page)
    assert styles == [("V01", "early"), ("V02", "late"), ("V03", "never"), ("V04", "wrong_vehicle")], "the style, marked synthetic"
    sha = __import__("hashlib").sha256((study_out / "protocol" / "study.toml").read_bytes()).hexdigest()
    assert sha in page
