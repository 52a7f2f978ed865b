"""Parquet writing and reading: the only module of coop-sim that imports pyarrow.

Floats are stored finite or null (NaN and infinities become null). Units go into each field's metadata (derived from the column name's suffix), the run's resolved
scenario and versions into the file metadata. Every file is first written under a hidden
temporary name (:func:`coop_sim.atomic.temporary_name`, ``.NAME.parquet.<pid>-<hex>.tmp``: skipped
by pyarrow datasets as hidden, and by ``*.parquet`` globs in DuckDB and Polars) and renamed only
when all files of the group are complete, in the order given: the caller puts the file that marks
the group done (a run's summary) last. On any error (a full disk too) the temporary files are removed.
"""

from __future__ import annotations

import importlib.abc
import json
import math
import os
import sys
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq

from coop_sim import atomic
from coop_sim.contracts.columns import unit_of

_TYPES = {"str": pa.string(), "int": pa.int64(), "bool": pa.bool_(), "list": pa.list_(pa.float64())}


def _finite_or_null(values: Sequence[Any], typ: pa.DataType) -> pa.Array:
    """A float (or list of float) column with every NaN and infinity stored as null: a value that
    does not exist is missing, so that ``avg``, ``count`` and ``min`` in DuckDB, Polars or pandas
    skip it (a NaN would make an average NaN and be counted)."""
    if typ == pa.float64():
        x = np.asarray(list(values), dtype=float)  # None -> NaN
        missing = ~np.isfinite(x)
        return pa.array(x, type=typ, mask=missing if missing.any() else None)
    rows = [None if row is None else [x if x is not None and math.isfinite(x) else None for x in row] for row in values]
    return pa.array(rows, type=typ, from_pandas=False)


def table(columns: Mapping[str, Sequence[Any]], kinds: Mapping[str, str], metadata: Mapping[str, Any]) -> pa.Table:
    """A table of typed columns (``kinds``: :data:`coop_sim.contracts.columns.COLUMN_KINDS`;
    float64 otherwise); floats are finite or null (:func:`_finite_or_null`)."""
    fields = []
    arrays = []
    for name, values in columns.items():
        typ = _TYPES.get(kinds.get(name, ""), pa.float64())
        floats = typ in (pa.float64(), _TYPES["list"])
        unit = unit_of(name) if floats else None
        fields.append(pa.field(name, typ, metadata={"unit": unit} if unit else None))
        arrays.append(_finite_or_null(values, typ) if floats else pa.array(list(values), type=typ, from_pandas=False))
    meta = {k: v if isinstance(v, str) else json.dumps(v, sort_keys=True) for k, v in metadata.items()}
    return pa.Table.from_arrays(arrays, schema=pa.schema(fields, metadata=meta))


class _HidePandas(importlib.abc.MetaPathFinder):
    def find_spec(self, fullname: str, path: Any = None, target: Any = None) -> None:
        if fullname == "pandas":
            raise ModuleNotFoundError("hidden from pyarrow's first look (coop_sim.results.parquet_io.skip_pandas)", name="pandas")
        return None


_pandas_checked = False


def skip_pandas() -> None:
    """Spare this process pyarrow's import of pandas when nothing here has imported it.

    pyarrow, the first time it converts any value, imports pandas if it is installed, only to
    recognise pandas objects; a batch's runs and its combined summary never have one, and the import
    would be paid by the batch command and by every worker process (``benchmarks/bench_startup.py``). pandas is hidden from that first
    look only: pyarrow then treats it as absent (a configuration it supports). What needs pandas
    (``Table.to_pandas``, ``Table.from_pandas``) still imports it, and from then on pyarrow knows
    it; until then a pandas object given to ``pa.array`` is read as a plain sequence (NaN not
    null, a categorical as its values). So only for processes coop-sim owns: the batch and sweep
    commands and their workers (never a library call, which may run where pandas is used)."""
    global _pandas_checked
    if _pandas_checked or "pandas" in sys.modules:
        return
    _pandas_checked = True
    hide = _HidePandas()
    sys.meta_path.insert(0, hide)
    try:
        pa.array([0])  # pyarrow's one look for pandas happens here
    finally:
        sys.meta_path.remove(hide)


def write_files(files: Sequence[tuple[Path, pa.Table]]) -> list[Path]:
    """Write ``(path, table)`` pairs, all or nothing, renamed into place in the order given.

    Every file is first written completely under a hidden temporary name; only then are they renamed, in
    order. On any error the temporary files are removed and no new file is visible. A process
    killed during the renames leaves a prefix of the files in place: put the file that marks the
    group complete last.
    """
    tmps: list[tuple[Path, Path]] = []
    try:
        for path, tab in files:
            path.parent.mkdir(parents=True, exist_ok=True)
            tmp = atomic.temporary_name(path)
            tmps.append((tmp, path))
            pq.write_table(tab, tmp, compression="zstd")
        for tmp, path in tmps:
            os.replace(tmp, path)
        return [path for _, path in tmps]
    finally:
        for tmp, _ in tmps:
            tmp.unlink(missing_ok=True)


def write_tables(out_dir: Path, tables: Mapping[str, pa.Table]) -> dict[str, Path]:
    """Write ``{name: table}`` as ``out_dir/name.parquet`` (:func:`write_files`, in the mapping's order)."""
    paths = write_files([(out_dir / f"{name}.parquet", tab) for name, tab in tables.items()])
    return dict(zip(tables, paths, strict=True))


def read_table(path: Path) -> pa.Table:
    """One file (no hive-partition inference from the directories above it)."""
    return pq.ParquetFile(path).read()


def pyarrow_version() -> str:
    return str(pa.__version__)


def read_dataset(root: Path, columns: Sequence[str] | None = None, filters: Mapping[str, Any] | None = None) -> dict[str, list[Any]]:
    """A hive-partitioned dataset (``root/key=value/.../*.parquet``) as columns, the partition keys
    included; ``filters`` keeps rows whose column equals the value."""
    import pyarrow.dataset as ds  # here, not at the top: it imports pandas, which a batch worker never needs

    dataset = ds.dataset(root, format="parquet", partitioning="hive")
    expr = None
    for k, v in (filters or {}).items():
        term = ds.field(k) == v
        expr = term if expr is None else expr & term
    return dataset.to_table(columns=list(columns) if columns else None, filter=expr).to_pydict()


def unify(paths: Sequence[Path]) -> int:
    """Give every file the same schema (the union of their columns, in first-seen order, missing
    columns null); rewrites only the files that differ, each atomically. Returns how many."""
    schemas = {p: pq.read_schema(p) for p in paths}
    fields: dict[str, pa.Field] = {}
    for schema in schemas.values():
        for f in schema:
            if f.name not in fields:
                fields[f.name] = f.remove_metadata() if f.type == pa.null() else f
            elif fields[f.name].type == pa.null() and f.type != pa.null():
                fields[f.name] = f
            elif f.type not in (fields[f.name].type, pa.null()):
                fields[f.name] = pa.field(f.name, pa.string())  # two types: text (rare, e.g. a choice variant)
    target = [fields[n] for n in fields]
    rewritten = 0
    for p, schema in schemas.items():
        if [(f.name, f.type) for f in schema] == [(f.name, f.type) for f in target]:
            continue
        tab = pq.ParquetFile(p).read()
        cols = []
        for f in target:
            if f.name in tab.column_names:
                col = tab.column(f.name)
                cols.append(col if col.type == f.type else col.cast(f.type))
            else:
                cols.append(pa.nulls(tab.num_rows, f.type))
        out = pa.Table.from_arrays(cols, schema=pa.schema(target, metadata=schema.metadata))
        write_files([(p, out)])
        rewritten += 1
    return rewritten


def combine(
    paths: Sequence[Path], out_file: Path, partitions: Sequence[Mapping[str, Any]], metadata: Mapping[str, Any], extra: Sequence[Any] = ()
) -> int:
    """One file of the rows of ``paths`` (e.g. every run's summary), each file's ``partitions``
    values prepended as columns, and of the ``extra`` tables (rows that have no file of their own,
    partition columns included), with its own file ``metadata`` (atomically); returns the rows."""
    tables = []
    for p, part in zip(paths, partitions, strict=True):
        tab = pq.ParquetFile(p).read()  # not read_table: it would infer hive partitions
        for i, (k, v) in enumerate(part.items()):
            if k not in tab.column_names:
                tab = tab.add_column(i, pa.field(k, pa.int64() if isinstance(v, int) else pa.string()), [[v] * tab.num_rows])
        tables.append(tab.replace_schema_metadata(None))
    tables += [t.replace_schema_metadata(None) for t in extra]
    if not tables:
        return 0
    tab = pa.concat_tables(tables, promote_options="permissive")
    meta = {k: v if isinstance(v, str) else json.dumps(v, sort_keys=True) for k, v in metadata.items()}
    write_files([(out_file, tab.replace_schema_metadata(meta))])
    return tab.num_rows


def first_value(path: Path, column: str) -> Any:
    """The first value of a column of a (small) Parquet file, e.g. a run summary's status (None if absent)."""
    pf = pq.ParquetFile(path)
    if column not in pf.schema_arrow.names:
        return None
    return pf.read(columns=[column]).column(0)[0].as_py()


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
    write_files([(out_file, table(cols, kinds, metadata))])


def with_columns(path: Path, columns: Mapping[str, Any]) -> pa.Table:
    """One file's table with constant ``columns`` put first (str, bool, int or float values): a
    batch run's rows as rows of another dataset (a study's drive), written with :func:`write_files`."""
    tab = pq.ParquetFile(path).read()
    for i, (name, value) in enumerate(columns.items()):
        typ = (
            pa.string()
            if isinstance(value, str)
            else pa.bool_()
            if isinstance(value, bool)
            else pa.int64()
            if isinstance(value, int)
            else pa.float64()
        )
        if name in tab.column_names:
            tab = tab.drop_columns([name])
        tab = tab.add_column(i, pa.field(name, typ), pa.array([value] * tab.num_rows, type=typ))
    return tab
