"""A finished run in memory (:class:`RunResult`) and its four result files.

``summary.parquet`` (one row), ``ego.parquet``, ``vehicles.parquet`` and ``events.parquet``; the
resolved scenario, versions and the road geometry go into every file's metadata. Files appear only
complete (written as ``*.parquet.tmp``, then renamed).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from coop_sim.contracts.columns import COLUMN_KINDS
from coop_sim.results import parquet_io
from coop_sim.results.recording import RunRecorder
from coop_sim.scenario.model import Scenario


@dataclass(slots=True, kw_only=True)
class RunResult:
    scenario: Scenario
    mode: str
    recorder: RunRecorder
    summary: dict[str, Any]
    versions: dict[str, str]
    end_reason: str
    wall_time_s: float
    extra_metadata: dict[str, Any] = field(default_factory=dict)


def write_result(result: RunResult, out_dir: Path) -> dict[str, Path]:
    """Write the four result files of a run (all or nothing)."""
    sc = result.scenario
    summary_row = {
        "scenario": sc.name,
        "variant": sc.variant,
        "mode": result.mode,
        "seed": sc.seed,
        "status": "ok",
        "end_reason": result.end_reason,
        **result.summary,
    }
    meta = {
        "coop_sim.scenario": sc.resolved,
        "coop_sim.scenario_file": sc.source,
        "coop_sim.scenario_sha256": sc.file_sha256,
        "coop_sim.variant_values": sc.variant_values,
        "coop_sim.mode": result.mode,
        "coop_sim.versions": {**result.versions, "pyarrow": parquet_io.pyarrow_version()},
        **result.extra_metadata,
    }
    kinds = COLUMN_KINDS
    rec = result.recorder
    tables = {
        "summary": parquet_io.table({k: [v] for k, v in summary_row.items()}, kinds, meta),
        "ego": parquet_io.table(rec.ego, kinds, meta),
        "vehicles": parquet_io.table(rec.vehicles, kinds, meta),
        "events": parquet_io.table(rec.events, kinds, meta),
    }
    return parquet_io.write_tables(out_dir, tables)


def write_failed(out_dir: Path, scenario_name: str, mode: str, seed: int, error: str) -> None:
    """A run that failed: its summary row with status "failed" and the error, nothing else."""
    row = {"scenario": scenario_name, "variant": seed, "mode": mode, "seed": seed, "status": "failed", "error": error}
    parquet_io.write_tables(out_dir, {"summary": parquet_io.table({k: [v] for k, v in row.items()}, COLUMN_KINDS, {"coop_sim.mode": mode})})
