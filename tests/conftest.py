"""Test tiers: ``tests/unit`` (pure logic, no libsumo, zenoh or browser; ``make test-fast``),
``tests/integration`` (real SUMO, Clarabel, Zenoh on loopback) and ``tests/system`` (processes,
the installed wheel, a headless Chromium). ``make test`` runs all three.

Nothing heavy is imported here: fixtures that simulate import the loop when they are used.
"""

from __future__ import annotations

import os
import signal
import tempfile
from pathlib import Path
from typing import Any

import pytest
from hypothesis import HealthCheck, settings

# the tests' own Zenoh credentials (the folder of the roles' files, made when first used, a LAN
# config's included), never the user's: every process a test starts inherits the variable
os.environ.setdefault("COOP_SIM_ZENOH_CREDENTIALS", str(Path(tempfile.mkdtemp(prefix="coop-sim-test-")) / "zenoh"))

# Ctrl-C as in a terminal for every process a test starts: a shell without job control (a script,
# `make test &`) starts a background job with SIGINT ignored, every child inherits that, and Python
# then leaves SIGINT ignored: a test's SIGINT (Ctrl-C) would never reach the batch, the console or a
# service it interrupts. Handled signals are reset to the default in a child, ignored ones are not
if signal.getsignal(signal.SIGINT) is signal.SIG_IGN:
    signal.signal(signal.SIGINT, signal.default_int_handler)

# the same examples on every machine: a property that fails, fails everywhere, not by chance on CI;
# no wall-clock deadline or slowness check (a loaded machine is not a failed property: speed is
# measured by the benchmarks)
settings.register_profile("repeatable", derandomize=True, deadline=None, suppress_health_check=[HealthCheck.too_slow])
settings.load_profile("repeatable")


@pytest.fixture(scope="session", autouse=True)
def zenoh_credentials() -> None:
    """The tests' credentials made before any test: a LAN config never makes them itself."""
    from coop_sim.transport import credentials

    credentials.make()


@pytest.fixture
def run_to(tmp_path):
    """Run a scenario in a mode (real SUMO) and write its files; returns (result, run dir)."""

    def _run(name: str, mode: str = "reactive", seed: int | None = None, overrides=(), **kwargs: Any) -> tuple[Any, Path]:
        from coop_sim.cosim.runs import run_mode
        from coop_sim.results.run_files import write_result
        from coop_sim.scenario import loader

        sc = loader.load(name, seed=seed, overrides=list(overrides))
        result = run_mode(sc, mode, **kwargs)
        out = tmp_path / f"{name}-{mode}-{seed}-{len(list(tmp_path.iterdir()))}"
        write_result(result, out)
        return result, out

    return _run


class NominalRuns:
    """The paper scenarios' nominal runs, simulated once per test session and shared (read only)."""

    def __init__(self, root: Path) -> None:
        self.root = root
        self._done: dict[tuple[str, str, str | None], tuple[Any, Path]] = {}

    def get(self, name: str, mode: str, planner: str | None = None) -> tuple[Any, Path]:
        """(RunResult, run directory with its four files) of ``name`` in ``mode``, seed 0
        (``planner``: with that planner instead of the scenario's)."""
        if (name, mode, planner) not in self._done:
            from coop_sim.cosim.runs import run_mode
            from coop_sim.results.run_files import write_result
            from coop_sim.scenario import loader

            overrides = [f'planner.name="{planner}"'] if planner else []
            result = run_mode(loader.load(name, seed=0, overrides=overrides), mode)
            out = self.root / f"{name}-{mode}-{planner or 'default'}"
            write_result(result, out)
            self._done[(name, mode, planner)] = (result, out)
        return self._done[(name, mode, planner)]


@pytest.fixture(scope="session")
def nominal_runs(tmp_path_factory) -> NominalRuns:
    return NominalRuns(tmp_path_factory.mktemp("nominal"))
