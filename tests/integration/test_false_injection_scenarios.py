"""s2's costly-left-lane variants (s2b_busy_left, s2c_closing_left, s2d_slow_left) in real SUMO runs,
and the false-injection reader on a small real sweep of them.

Each scenario's nominal run, automated and cut to 12 s: the vehicles the variant adds are in the
recording, start in the ego's left lane, are driven by SUMO (they move), and the run is valid (it
ran its 12 s, nothing collided or teleported, nothing braked hard at insertion). The reader then
reads a one-seed sweep named as the evaluation's, 12 s long, with a press on the truck at 1 s.
"""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

from coop_sim.cosim.runs import run_mode
from coop_sim.evaluation import false_injection_cost
from coop_sim.evaluation.dataset import Dataset
from coop_sim.scenario import loader

REPO = Path(__file__).resolve().parents[2]
#: The vehicles each variant adds to s2 (all in the ego's left lane, lane 2).
ADDED = {
    "s2b_busy_left": ("left_beside", "left_ahead", "left_behind"),
    "s2c_closing_left": ("closing",),
    "s2d_slow_left": ("slow",),
}
#: "Nothing brakes hard at insertion": issue 31's bound for a run's first second (m/s^2).
INSERTION_BRAKING_MPS2 = 2.0


@pytest.mark.parametrize("name", sorted(ADDED))
def test_the_added_vehicles_drive_in_the_left_lane_of_a_valid_run(name: str) -> None:
    sc = loader.load(name, overrides=["duration_s=12"])
    result = run_mode(sc, "automated")
    summary, veh = result.summary, result.recorder.vehicles
    assert summary["sim_time_s"] == pytest.approx(12.0), summary
    assert summary["collisions"] == 0 and summary["teleports"] == 0 and summary["emergency_stops"] == 0, summary
    rows = list(zip(veh["t_s"], veh["vehicle_id"], veh["lane"], veh["s_m"], veh["accel_mps2"], strict=True))
    for vid in ADDED[name]:
        mine = [r for r in rows if r[1] == vid]
        assert mine, f"{vid} is not in the recording"
        assert mine[0][2] == 2, f"{vid} starts in lane {mine[0][2]}, not the ego's left lane"
        assert mine[-1][3] - mine[0][3] > 100.0, f"{vid} did not drive"
    first_second = [-a for t, _, _, _, a in rows if t <= 1.0]
    assert max(first_second) <= INSERTION_BRAKING_MPS2, "a vehicle braked hard at insertion"


def test_the_reader_tabulates_a_small_real_sweep(tmp_path: Path) -> None:
    sweep = tmp_path / "small.toml"
    sweep.write_text(
        f'name = "{false_injection_cost.SWEEP}"\nscenarios = {sorted(ADDED)!r}\nmodes = ["automated"]\n'
        'baseline_modes = ["automated"]\nseeds = 1\n[set]\nduration_s = 12.0\n'
        '[axes]\ninjections = [[{ vehicle = "truck", at_s = 1.0 }]]\n'.replace("'", '"')
    )
    out = tmp_path / "out"
    cli = [sys.executable, "-m", "coop_sim.apps.cli"]
    done = subprocess.run(
        [*cli, "sweep", str(sweep), "--jobs", "2", "--out", str(out)], capture_output=True, text=True, cwd=REPO, timeout=600
    )
    assert done.returncode == 0, done.stdout + done.stderr
    text = false_injection_cost.markdown(Dataset.open(out))
    lines = [ln for ln in text.splitlines() if ln.startswith("| s2")]
    assert [ln.split("|")[1].strip() for ln in lines] == sorted(ADDED)
    for ln in lines:
        cells = [c.strip() for c in ln.split("|")[1:-1]]
        assert cells[1:4] == ["truck (wrong) at 1 s", "truck 1", "1"], cells
        assert cells[6] != "-" and cells[12] != "-", "time lost and peak braking read off the real runs"
    assert "the truck pressed (1 pair over the press times)" in text
