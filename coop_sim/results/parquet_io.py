"""Parquet writing and reading: the only module of coop-sim that imports pyarrow.

Units go into each field's metadata (derived from the column name's suffix), the run's resolved
scenario and versions into the file metadata. Every file is written as ``NAME.parquet.tmp`` and
renamed, so readers (and ``*.parquet`` globs) never see a half-written file.
"""

from __future__ import annotations

import json
import os
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import pyarrow as pa
import pyarrow.parquet as pq

from coop_sim.contracts.columns import unit_of

_TYPES = {"str": pa.string(), "int": pa.int64(), "bool": pa.bool_(), "list": pa.list_(pa.float64())}


def table(columns: Mapping[str, Sequence[Any]], kinds: Mapping[str, str], metadata: Mapping[str, Any]) -> pa.Table:
    fields = []
    arrays = []
    for name, values in columns.items():
        typ = _TYPES.get(kinds.get(name, ""), pa.float64())
        unit = unit_of(name) if typ in (pa.float64(), _TYPES["list"]) else None
        fields.append(pa.field(name, typ, metadata={"unit": unit} if unit else None))
        arrays.append(pa.array(list(values), type=typ, from_pandas=False))
    meta = {k: v if isinstance(v, str) else json.dumps(v, sort_keys=True) for k, v in metadata.items()}
    return pa.Table.from_arrays(arrays, schema=pa.schema(fields, metadata=meta))


def write_tables(out_dir: Path, tables: Mapping[str, pa.Table]) -> dict[str, Path]:
    """Write ``{name: table}`` as ``out_dir/name.parquet``, all or nothing.

    All files are first written to ``*.parquet.tmp``; only when every one is complete are they
    renamed into place. On any error the temporary files are removed and nothing new is visible.
    """
    out_dir.mkdir(parents=True, exist_ok=True)
    tmp_paths: dict[str, Path] = {}
    try:
        for name, tab in tables.items():
            tmp = out_dir / f"{name}.parquet.tmp"
            tmp_paths[name] = tmp
            pq.write_table(tab, tmp, compression="zstd")
        final = {}
        for name, tmp in tmp_paths.items():
            final[name] = out_dir / f"{name}.parquet"
            os.replace(tmp, final[name])
        return final
    finally:
        for tmp in tmp_paths.values():
            tmp.unlink(missing_ok=True)


def read_table(path: Path) -> pa.Table:
    return pq.read_table(path)


def pyarrow_version() -> str:
    return str(pa.__version__)


def combine(paths: Sequence[Path], out_file: Path) -> int:
    """Concatenate tables (e.g. every run's summary.parquet) into ``out_file`` (atomically); rows."""
    tables = [pq.ParquetFile(p).read() for p in paths]  # not read_table: it would infer hive partitions
    if not tables:
        return 0
    tab = pa.concat_tables(tables, promote_options="permissive")
    write_tables(out_file.parent, {out_file.name.removesuffix(".parquet"): tab})
    return tab.num_rows


def first_value(path: Path, column: str) -> Any:
    """The first value of a column of a (small) Parquet file, e.g. a run summary's status."""
    return pq.ParquetFile(path).read(columns=[column]).column(0)[0].as_py()


def read_columns(path: Path, columns: Sequence[str] | None = None) -> dict[str, list[Any]]:
    """A file's columns as lists (a single file: no hive-partition inference)."""
    return pq.ParquetFile(path).read(columns=list(columns) if columns else None).to_pydict()


def read_metadata(path: Path) -> dict[str, Any]:
    """A file's key-value metadata, JSON values decoded (see :func:`table`)."""
    raw = pq.ParquetFile(path).schema_arrow.metadata or {}
    out: dict[str, Any] = {}
    for k, v in raw.items():
        key, text = k.decode(), v.decode()
        try:
            out[key] = json.loads(text)
        except ValueError:
            out[key] = text
    return out


def write_rows(out_file: Path, rows: Sequence[Mapping[str, Any]], kinds: Mapping[str, str], metadata: Mapping[str, Any]) -> None:
    """Rows of dicts with the same keys as one Parquet file (atomically)."""
    cols = {k: [r[k] for r in rows] for k in rows[0]} if rows else {}
    write_tables(out_file.parent, {out_file.name.removesuffix(".parquet"): table(cols, kinds, metadata)})
