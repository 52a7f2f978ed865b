"""Fixtures of the integration tier: a small real batch, made once per test session and shared (read only)."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[2]
#: The small batch: two paper scenarios, the two modes the paired difference compares, three seeds
#: (the nominal scenario and two variants), SUMO's own outputs on.
SMALL_BATCH = ("--scenarios", "s2_sports_car,s3_ramp_merge", "--modes", "automated,cooperative", "--seeds", "3")


@pytest.fixture(scope="session")
def small_batch(tmp_path_factory) -> Path:
    """``coop-sim batch`` (real worker processes and SUMO) and ``coop-sim report`` on it; returns OUT."""
    out = tmp_path_factory.mktemp("batch") / "out"
    cli = [sys.executable, "-m", "coop_sim.apps.cli"]
    done = subprocess.run(
        [*cli, "batch", *SMALL_BATCH, "--jobs", "2", "--sumo-output", "ssm,lanechange", "--out", str(out)],
        capture_output=True, text=True, cwd=REPO, timeout=600,
    )  # fmt: skip
    assert done.returncode == 0, done.stdout + done.stderr
    rep = subprocess.run([*cli, "report", str(out)], capture_output=True, text=True, cwd=REPO, timeout=300)
    assert rep.returncode == 0, rep.stdout + rep.stderr
    return out
