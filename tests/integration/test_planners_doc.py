"""The planners' comparison from real runs: a sweep over ``planner.name`` into one dataset, read
by the planners reader (what ``make eval-planners`` does over the 21-seed families)."""

from __future__ import annotations

from pathlib import Path

import pytest

from coop_sim.apps.cli import main
from coop_sim.evaluation import planners
from coop_sim.evaluation.dataset import Dataset


@pytest.fixture(scope="module")
def dataset(tmp_path_factory) -> Dataset:
    root = tmp_path_factory.mktemp("planners")
    sweep = root / "planners.toml"
    sweep.write_text(
        'name = "planners"\nscenarios = ["s1_truck_overtake"]\nmodes = ["automated"]\nseeds = 1\ndesign = "grid"\n'
        '[axes]\n"planner.name" = ["longitudinal", "joint"]\n'
    )
    assert main(["sweep", str(sweep), "--out", str(root / "out"), "--jobs", "1"]) == 0
    return Dataset.open(root / "out")


def test_each_planner_s_runs_are_told_apart_and_their_lane_changes_measured(dataset: Dataset) -> None:
    rows = planners.rows_of(dataset)
    assert sorted(r["planner"] for r in rows) == ["joint", "longitudinal"]
    by = {r["planner"]: r for r in rows}
    for r in rows:
        assert r["lane_changes"], f"{r['planner']}: s1's ego changes lanes before the cut-in"
        for lc in r["lane_changes"]:
            assert lc["lead_s"] == pytest.approx(3.0, abs=0.11), "the indicator 3 s before the lateral move"
    quintic = by["longitudinal"]["lane_changes"][0]
    assert quintic["duration_s"] == pytest.approx(4.0, abs=0.11), "the fixed 4 s quintic"
    # the quintic's peak lateral acceleration over 4 s for 3.5 m: 10 / sqrt(3) * 3.5 / 16 = 1.26 m/s^2
    assert quintic["accel_mps2"] == pytest.approx(1.26, abs=0.05)
    shaped = by["joint"]["lane_changes"][0]
    assert shaped["accel_mps2"] <= 2.0 + 0.05, "the joint planner's lateral acceleration limit, as driven"
    assert shaped["duration_s"] != pytest.approx(4.0, abs=0.05), "its duration is the optimisation's, not the quintic's"


def test_the_doc_block_names_both_planners(dataset: Dataset) -> None:
    text = planners.markdown(dataset)
    assert "| s1_truck_overtake | joint |" in text and "| s1_truck_overtake | longitudinal |" in text
    assert "automated, joint" in text and "automated, longitudinal" in text


def test_a_dataset_without_the_sweep_says_how_to_make_it(tmp_path: Path, dataset: Dataset) -> None:
    empty = Dataset(root=tmp_path, rows=(), failed=0)
    assert "make eval-planners" in planners.markdown(empty)
