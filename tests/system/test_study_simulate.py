"""``coop-sim study simulate`` with 4 virtual participants (two in each order group) on the local
pool and on a two-node Ray cluster of this machine: the same study dataset (timing columns aside),
and a report with its power table on either. The drives are 12 s long (the sports car's cut-in is
over by then): the test compares the engines, not the drives, and must hold on a loaded machine."""

from __future__ import annotations

import re
import subprocess
from pathlib import Path

import pyarrow.parquet as pq
import pytest

from coop_sim.contracts.columns import TIMING_COLUMNS
from tests.integration.test_study_dataset import CLI, REPO, TABLES, simulate, small_study

pytest.importorskip("ray")
from tests.system import test_ray_batch

cluster = test_ray_batch.cluster  # the two-node Ray cluster fixture

#: Two participants in each order group of the two-condition Williams square.
PARTICIPANTS = 4
#: Measured on the wall clock: not results (the drives' own time stamps included).
TIMING = {*TIMING_COLUMNS, "started_at"}


def study_dataset(out: Path) -> dict[str, list[str]]:
    """Every file of every table of the study dataset, its rows sorted, timing columns left out."""
    found = {}
    for table in TABLES:
        for p in sorted((out / table).rglob("*.parquet")):
            tab = pq.ParquetFile(p).read()
            tab = tab.drop_columns([c for c in tab.column_names if c in TIMING])
            found[p.relative_to(out).as_posix()] = sorted(repr(tuple(r.values())) for r in tab.to_pylist())
    return found


def test_the_ray_engine_gives_the_local_pools_study_dataset(cluster, tmp_path: Path) -> None:
    study = small_study(tmp_path, variants="[0]", drive_set='["duration_s=12"]')
    local = simulate(study, tmp_path / "local", "--jobs", "2", participants=PARTICIPANTS)
    assert local.returncode == 0, local.stdout + local.stderr
    on_ray = simulate(study, tmp_path / "ray", "--engine", "ray", "--address", cluster.address, participants=PARTICIPANTS)
    assert on_ray.returncode == 0, on_ray.stdout + on_ray.stderr
    # one automated run for all; each participant's cooperative drives (the practice, and variant 0
    # shortened) their own runs, as each virtual participant's timing is its own
    assert f"{2 * PARTICIPANTS + 1} runs to do, 0 already done, Ray tasks on" in on_ray.stdout
    a, b = study_dataset(tmp_path / "local"), study_dataset(tmp_path / "ray")
    assert sorted(a) == sorted(b) and len(a) == PARTICIPANTS * (
        3 * 4 + 2 + 1 + 1
    )  # per participant: 3 drives x 4 run tables, 2 answered drives, drives, participants
    assert [k for k in a if a[k] != b[k]] == []
    rep = subprocess.run([*CLI, "study", "report", str(tmp_path / "ray")], capture_output=True, text=True, cwd=REPO, timeout=300)
    assert rep.returncode == 0, rep.stdout + rep.stderr
    page = (tmp_path / "ray" / "report" / "index.html").read_text()
    assert "participants needed" in page and "SYNTHETIC DATA" in page
    power = page[page.index("<h2>Power</h2>") : page.index("<h2>Provenance</h2>")]
    assert re.search(rf"<tr><td>peak braking[^<]*</td><td>{PARTICIPANTS}</td>", power), power
