"""A finished run in memory (:class:`RunResult`) and its result files, alone or in a batch.

One run (``coop-sim run --out DIR``): ``DIR/summary.parquet`` (one row), ``DIR/ego.parquet``,
``DIR/vehicles.parquet``, ``DIR/events.parquet``.

A batch (``coop-sim batch --out OUT``, :class:`BatchLayout`): one hive-partitioned dataset per
table, ``OUT/<table>/scenario=S/mode=M/seed=N/<table>.parquet``, the partition values in the paths
only; SUMO's own outputs in ``OUT/sumo/scenario=S/mode=M/seed=N/``; the combined summary
``OUT/runs.parquet`` beside them.

The resolved scenario, versions and the road geometry go into every file's metadata; what differs
between runs and an analysis filters on (variant parameters, scenario file and hash, versions) is
also in summary columns. Files appear only complete, and the summary last: a run is done when its
summary exists, says "ok", and its other files exist (:meth:`BatchLayout.done`).
"""

from __future__ import annotations

import math
import shutil
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from coop_sim import atomic
from coop_sim.contracts.columns import (
    COLUMN_KINDS,
    COMBINED_SUMMARY,
    PARAM_PREFIX,
    PARTITION_COLUMNS,
    RUN_TABLES,
    SUMMARY_COLUMNS,
)
from coop_sim.human.session import SESSION_FILE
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


def param_column(path: str) -> str:
    """Summary column of a variant parameter path: ``actors.car.speed_mps`` -> ``param_actors_car_speed_mps``."""
    return PARAM_PREFIX + path.replace(".", "_")


def value_at(raw: Any, path: str) -> Any:
    """The value at a dotted path of a resolved scenario (lists indexed by number or ``id``); None if absent."""
    node = raw
    for part in path.split("."):
        if isinstance(node, list):
            if part.isdigit() and int(part) < len(node):
                node = node[int(part)]
            else:
                node = next((x for x in node if isinstance(x, dict) and x.get("id") == part), None)
        elif isinstance(node, dict):
            node = node.get(part)
        else:
            return None
    return node


def variant_parameters(scenario: Scenario) -> dict[str, Any]:
    """``param_*`` columns: the value each ``[variants]`` path has in this run (the nominal value
    for seed 0, an override's if ``--set`` changed it); numbers as floats."""
    spec = scenario.resolved.get("variants", {})
    out: dict[str, Any] = {}
    for joined in sorted(spec) if isinstance(spec, dict) else []:
        for path in joined.split("+"):
            value = value_at(scenario.resolved, path)
            if isinstance(value, bool) or not isinstance(value, int | float):
                out[param_column(path)] = None if value is None else str(value)
            else:
                out[param_column(path)] = float(value)
    return out


def _kinds(row: dict[str, Any]) -> dict[str, str]:
    kinds = dict(COLUMN_KINDS)
    for k, v in row.items():
        if k.startswith(PARAM_PREFIX) and isinstance(v, str):
            kinds[k] = "str"
        elif k.startswith("sweep"):  # the columns a sweep adds (its name, point and scenario)
            if isinstance(v, str):
                kinds[k] = "str"
            elif isinstance(v, int) and not isinstance(v, bool):
                kinds[k] = "int"
    return kinds


def summary_row(result: RunResult, *, with_partitions: bool = True) -> dict[str, Any]:
    """The run's summary row: :data:`SUMMARY_COLUMNS` (metrics the loop adds follow), then ``param_*``."""
    sc = result.scenario
    values: dict[str, Any] = {
        "scenario": sc.name,
        "variant": sc.variant,
        "mode": result.mode,
        "seed": sc.seed,
        "status": "ok",
        "end_reason": result.end_reason,
        "error": None,
        **result.summary,
        "scenario_file": sc.source,
        "scenario_sha256": sc.file_sha256,
        "coop_sim_version": result.versions.get("coop_sim"),
        "sumo_version": result.versions.get("sumo"),
        "git_revision": result.versions.get("git"),
    }
    row = {c: values.get(c) for c in SUMMARY_COLUMNS}
    row.update({k: v for k, v in values.items() if k not in row})
    row.update(variant_parameters(sc))
    if not with_partitions:
        for k in PARTITION_COLUMNS:
            del row[k]
    return row


def failed_row(scenario_name: str, mode: str, seed: int, error: str, params: dict[str, Any], *, with_partitions: bool) -> dict[str, Any]:
    """The summary row of a run that failed: the same columns as a finished run's, empty but for the error."""
    values = {"scenario": scenario_name, "variant": seed, "mode": mode, "seed": seed, "status": "failed", "error": error}
    row: dict[str, Any] = {}
    for c in SUMMARY_COLUMNS:
        if c in values:
            row[c] = values[c]
        else:
            row[c] = math.nan if COLUMN_KINDS.get(c) is None else None
    row.update(params)
    if not with_partitions:
        for k in PARTITION_COLUMNS:
            del row[k]
    return row


def _metadata(result: RunResult) -> dict[str, Any]:
    sc = result.scenario
    return {
        "coop_sim.scenario": sc.resolved,
        "coop_sim.scenario_file": sc.source,
        "coop_sim.scenario_sha256": sc.file_sha256,
        "coop_sim.variant_values": sc.variant_values,
        "coop_sim.mode": result.mode,
        "coop_sim.step_length_s": sc.step_length_s,
        "coop_sim.versions": {**result.versions, "pyarrow": parquet_io.pyarrow_version()},
        **result.extra_metadata,
    }


def _tables(result: RunResult, with_partitions: bool) -> dict[str, Any]:
    meta = _metadata(result)
    rec = result.recorder
    row = summary_row(result, with_partitions=with_partitions)
    return {
        "ego": parquet_io.table(rec.ego, COLUMN_KINDS, meta),
        "vehicles": parquet_io.table(rec.vehicles, COLUMN_KINDS, meta),
        "events": parquet_io.table(rec.events, COLUMN_KINDS, meta),
        "summary": parquet_io.table({k: [v] for k, v in row.items()}, _kinds(row), meta),  # last: marks the run done
    }


def write_result(result: RunResult, out_dir: Path) -> dict[str, Path]:
    """Write one run's four files into ``out_dir`` (all or nothing, the summary last)."""
    return parquet_io.write_tables(out_dir, _tables(result, with_partitions=True))


@dataclass(frozen=True, slots=True)
class RunKey:
    scenario: str
    mode: str
    seed: int

    def partition(self) -> str:
        return f"scenario={self.scenario}/mode={self.mode}/seed={self.seed}"

    def label(self) -> str:
        """``scenario/mode/seed``: how a run of a batch is named on the command line and in URLs."""
        return f"{self.scenario}/{self.mode}/{self.seed}"

    @classmethod
    def parse(cls, text: str) -> RunKey:
        parts = text.strip("/").split("/")
        if len(parts) != 3 or not parts[2].isdigit():
            raise ValueError(f"run {text!r}: expected SCENARIO/MODE/SEED, e.g. s2_sports_car/cooperative/0")
        return cls(parts[0], parts[1], int(parts[2]))


@dataclass(frozen=True, slots=True)
class BatchLayout:
    """Where a batch's files are: one hive dataset per table below ``root``."""

    root: Path

    def path(self, table: str, key: RunKey) -> Path:
        return self.root / table / key.partition() / f"{table}.parquet"

    def files(self, key: RunKey) -> dict[str, Path]:
        return {t: self.path(t, key) for t in RUN_TABLES}

    def sumo_dir(self, key: RunKey) -> Path:
        return self.root / "sumo" / key.partition()

    def session_path(self, key: RunKey) -> Path:
        """The driver's session a cooperative run used (``session/<partition>/session.gaze.jsonl``)."""
        return self.root / "session" / key.partition() / SESSION_FILE

    @property
    def combined(self) -> Path:
        return self.root / COMBINED_SUMMARY

    def is_batch(self) -> bool:
        return (self.root / "summary").is_dir()

    def run_keys(self) -> list[RunKey]:
        """Every run with a summary file, sorted."""
        out = []
        for p in (self.root / "summary").glob("scenario=*/mode=*/seed=*/summary.parquet"):
            sc, mode, seed = (part.split("=", 1)[1] for part in p.parent.relative_to(self.root / "summary").parts)
            if seed.isdigit():
                out.append(RunKey(sc, mode, int(seed)))
        return sorted(out, key=lambda k: (k.scenario, k.mode, k.seed))

    def done(self, key: RunKey, scenario_sha256: str | None = None) -> bool:
        """A run is done when its summary says "ok" (written last), its other files are there and,
        if given, it ran the scenario file with this hash (an edited file is run again)."""
        summary = self.path("summary", key)
        if not summary.exists() or not all(p.exists() for p in self.files(key).values()):
            return False
        try:
            if parquet_io.first_value(summary, "status") != "ok":
                return False
            return scenario_sha256 is None or parquet_io.first_value(summary, "scenario_sha256") == scenario_sha256
        except Exception:  # an unreadable summary: not done
            return False

    def clear(self, key: RunKey) -> None:
        """Remove what an earlier attempt of the run left (files, temporary files, SUMO outputs)."""
        for table in RUN_TABLES:
            d = self.path(table, key).parent
            if d.is_dir():
                shutil.rmtree(d)
        shutil.rmtree(self.sumo_dir(key), ignore_errors=True)
        shutil.rmtree(self.session_path(key).parent, ignore_errors=True)

    def write(self, result: RunResult, key: RunKey, sumo_outputs: dict[str, Path] | None = None) -> dict[str, Path]:
        """Write a run into the batch: its SUMO outputs moved into place first, the summary last."""
        move_sumo_outputs(sumo_outputs or {}, self.sumo_dir(key))
        tables = _tables(result, with_partitions=False)
        paths = parquet_io.write_files([(self.path(t, key), tab) for t, tab in tables.items()])
        return dict(zip(tables, paths, strict=True))

    def write_failed(self, key: RunKey, error: str, params: dict[str, Any] | None = None) -> str | None:
        """A run that failed: its summary row with status "failed" and the error, nothing else.
        Returns None once written, else why it could not be (a full disk: nothing of the run is
        left on it, and the caller keeps the failure in memory)."""
        self.clear(key)
        row = failed_row(key.scenario, key.mode, key.seed, error, params or {}, with_partitions=False)
        try:
            parquet_io.write_files([(self.path("summary", key), parquet_io.table({k: [v] for k, v in row.items()}, _kinds(row), {}))])
        except OSError as exc:
            self.clear(key)
            return f"{type(exc).__name__}: {exc}"
        return None

    def finish(self, metadata: dict[str, Any], unrecorded: dict[RunKey, str] | None = None) -> int:
        """One schema for every summary file, then the combined summary ``runs.parquet`` (its own
        metadata, the partition columns included); returns its rows. ``unrecorded``: runs whose
        failure could not be written (a full disk) and their errors, rows of the combined summary
        as long as they have no summary file (the next batch redoes them)."""
        keys = self.run_keys()
        paths = [self.path("summary", k) for k in keys]
        parquet_io.unify(paths)
        parts = [{"scenario": k.scenario, "mode": k.mode, "seed": k.seed} for k in keys]
        extra = []
        for k, error in sorted((unrecorded or {}).items(), key=lambda ke: (ke[0].scenario, ke[0].mode, ke[0].seed)):
            if k not in keys:
                row = failed_row(k.scenario, k.mode, k.seed, error, {}, with_partitions=True)
                extra.append(parquet_io.table({c: [v] for c, v in row.items()}, _kinds(row), {}))
        return parquet_io.combine(paths, self.combined, parts, {**metadata, "coop_sim.runs": len(keys) + len(extra)}, extra)


def write_failed(out_dir: Path, scenario_name: str, mode: str, seed: int, error: str) -> None:
    """A single run that failed (``coop-sim run``): its summary row with status "failed" and the error."""
    row = failed_row(scenario_name, mode, seed, error, {}, with_partitions=True)
    parquet_io.write_tables(out_dir, {"summary": parquet_io.table({k: [v] for k, v in row.items()}, _kinds(row), {"coop_sim.mode": mode})})


def move_sumo_outputs(files: Mapping[str, Path], dest: Path) -> None:
    """Move a run's SUMO output files (and the ego's lane changes beside them) from their temporary
    folder into ``dest``, each header naming its final path instead of the temporary folder's."""
    if not files:
        return
    dest.mkdir(parents=True, exist_ok=True)
    tmp_dir = next(iter(files.values())).parent
    for src in sorted(p for p in tmp_dir.iterdir() if p.is_file()):
        with src.open("rb") as fin, atomic.open_replacing(dest / src.name, "wb") as fout:
            head = fin.read(1 << 16)
            end = head.find(b"-->")
            if end >= 0:  # only the header comment (SUMO's configuration) names the folder
                head = head[:end].replace(str(tmp_dir).encode(), str(dest).encode()) + head[end:]
            fout.write(head)
            shutil.copyfileobj(fin, fout)
        src.unlink()
