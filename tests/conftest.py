import math
from pathlib import Path

import pyarrow.parquet as pq
import pytest
from hypothesis import settings

from coop_sim.results.run_files import RunResult, write_result
from coop_sim.cosim.runs import run_mode
from coop_sim.scenario import loader as scenario

# the same examples on every machine: a property that fails, fails everywhere, not by chance on CI
settings.register_profile("repeatable", derandomize=True)
settings.load_profile("repeatable")


def read(run_dir: Path, name: str) -> dict:
    return pq.read_table(run_dir / f"{name}.parquet").to_pydict()


def events_of(run_dir: Path) -> list[dict]:
    return pq.read_table(run_dir / "events.parquet").to_pylist()


def first_event(events: list[dict], kind: str, vehicle_id: str) -> dict:
    found = [e for e in events if e["kind"] == kind and e["vehicle_id"] == vehicle_id]
    assert found, f"no {kind} event for {vehicle_id}: {events}"
    return found[0]


def series_at(cols: dict, vehicle_id: str, t_s: float) -> dict:
    """The row of ``vehicle_id`` at time ``t_s`` in vehicles.parquet columns."""
    for i, (t, v) in enumerate(zip(cols["t_s"], cols["vehicle_id"], strict=True)):
        if v == vehicle_id and math.isclose(t, t_s, abs_tol=1e-6):
            return {k: cols[k][i] for k in cols}
    raise AssertionError(f"{vehicle_id} not recorded at t = {t_s}")


@pytest.fixture
def run_to(tmp_path):
    def _run(name: str, mode: str = "reactive", seed: int | None = None, overrides=(), **kwargs) -> tuple[RunResult, Path]:
        sc = scenario.load(name, seed=seed, overrides=list(overrides))
        result = run_mode(sc, mode, **kwargs)
        out = tmp_path / f"{name}-{mode}-{seed}-{len(list(tmp_path.iterdir()))}"
        write_result(result, out)
        return result, out

    return _run


class Process:
    """A service started as its own process for a test; stopped (SIGINT, then kill) on exit."""

    def __init__(self, *args: str, log: Path) -> None:
        import subprocess
        import sys

        self.log_path = log
        self._log = open(log, "wb")  # noqa: SIM115 - closed in stop()
        exe = str(Path(sys.executable).parent / args[0]) if args[0] == "coop-sim" else sys.executable
        cmd = [exe, *args[1:]] if args[0] == "coop-sim" else [exe, *args]
        self.proc = subprocess.Popen(cmd, stdout=self._log, stderr=subprocess.STDOUT)

    def output(self) -> str:
        if not self._log.closed:
            self._log.flush()
        return self.log_path.read_text(errors="replace")

    def stop(self) -> int:
        import signal
        import subprocess

        if self.proc.poll() is None:
            self.proc.send_signal(signal.SIGINT)
            try:
                self.proc.wait(timeout=10)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.wait()
        self._log.close()
        return self.proc.returncode

    def __enter__(self) -> "Process":
        return self

    def __exit__(self, *exc: object) -> None:
        self.stop()
