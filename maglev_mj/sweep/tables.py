"""The sweep table: one row per case -- case, key, the swept values, status, reused, then every
scalar of the case's summary (a nested table's as ``table.key``) -- as Parquet and CSV.

A train's case has the train's columns (its summary's, :func:`maglev_mj.train.report.train_summary`): the
couplers' ``coupler_max_tension_n``, ``coupler_max_compression_n`` and their ``*_of_rating``, and ``train.*``
(``train.cars``, ``train.trip_time_s``, ``train.train_energy_kwh``, ``train.worst.<key>`` and
``train.worst_car.<key>``, ...); the other columns are its lead car's. In a sweep with trains a single vehicle's
row has the ``train.*`` columns too, as a train of one (:func:`row`)."""

from __future__ import annotations

import json
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

from ..atomic import atomic_file
from ..params import Params
from .outcomes import CaseOutcome

__all__ = ["CSV_FILE", "TABLE_FILE", "row", "write_table"]

TABLE_FILE = "cases.parquet"
CSV_FILE = "cases.csv"


def _scalars(summary: Mapping, prefix: str = "") -> dict[str, Any]:
    """Every scalar (None, bool, int, float, str) of ``summary``, nested tables flattened to dotted keys."""
    out: dict[str, Any] = {}
    for k, v in summary.items():
        if isinstance(v, Mapping):
            out.update(_scalars(v, f"{prefix}{k}."))
        elif v is None or isinstance(v, (bool, int, float, str)):
            out[f"{prefix}{k}"] = v
    return out


def row(outcome: CaseOutcome, keys: Sequence[str], *, train_of_one: Params | None = None) -> dict:
    """The table row of ``outcome``: case, key, the swept ``keys``, status, reused, then its summary's scalars
    (whatever keys the summary has: a metric added to the summary is a column with no change here).

    ``train_of_one``: the parameters of a single vehicle's case in a sweep that has trains: its row gets the
    ``train.*`` columns a train's summary has (:func:`maglev_mj.train.report.train_table` of the vehicle as a
    train of one), so that a sweep over ``train.cars`` compares like with like; it has no coupler, so its
    ``coupler_*`` columns are empty. Its case's own summary is untouched."""
    out: dict[str, Any] = {"case": outcome.index, "key": outcome.key}
    for k in keys:
        out[k] = outcome.values.get(k)
    out["status"] = outcome.status
    out["reused"] = outcome.reused
    summary = {k: v for k, v in outcome.summary.items() if k != "params"}
    if train_of_one is not None and "train" not in summary and outcome.status != "failed":
        from ..train.report import train_table

        summary["train"] = train_table(train_of_one, [summary])
    for k, v in _scalars(summary).items():
        out.setdefault(k, v)
    return out


def _columns(rows: Sequence[Mapping]) -> list[str]:
    cols: dict[str, None] = {}
    for r in rows:
        for k in r:
            cols.setdefault(k, None)
    return list(cols)


def _arrow_table(rows: Sequence[Mapping], spec: Mapping):
    import pyarrow as pa

    arrays, names = [], []
    for col in _columns(rows):
        values = [r.get(col) for r in rows]
        try:
            arr = pa.array(values)
        except (pa.ArrowInvalid, pa.ArrowTypeError):  # mixed kinds: keep them as text
            arr = pa.array([None if v is None else str(v) for v in values], pa.string())
        names.append(col)
        arrays.append(arr)
    meta = {b"maglev_mj.sweep": json.dumps(spec, sort_keys=True).encode()}
    if not names:
        return pa.table({"case": pa.array([], pa.int64())}).replace_schema_metadata(meta)
    return pa.Table.from_arrays(arrays, names=names).replace_schema_metadata(meta)


def write_table(rows: Sequence[Mapping], out: Path, spec: Mapping) -> tuple[Path, Path]:
    """Write ``rows`` as ``out/cases.parquet`` (``spec`` in its metadata) and ``out/cases.csv``, atomically."""
    import pyarrow.csv as pcsv
    import pyarrow.parquet as pq

    table = _arrow_table(rows, spec)
    parquet_path, csv_path = out / TABLE_FILE, out / CSV_FILE
    for path, write in ((parquet_path, lambda p: pq.write_table(table, p, compression="zstd")),
                        (csv_path, lambda p: pcsv.write_csv(table, p))):
        with atomic_file(path) as tmp:
            write(str(tmp))
    return parquet_path, csv_path

