"""Time-series CSV files with named, unit-tagged columns.

Header cells read ``name [unit]`` (``t [s]``, ``tau_1 [N*m]``); one row per
time. :func:`read_timeseries` returns the columns keyed by bare name.
"""

from __future__ import annotations

import collections
import csv
import io
from pathlib import Path

import numpy as np

from madl.errors import InputError
from madl.io.files import read_text_file, shorten

__all__ = ["write_timeseries", "read_timeseries", "read_table", "column_names", "TABLE_MAX_BYTES"]

TABLE_MAX_BYTES = 64 << 20  # 64 MiB: a million rows of five columns
MAX_COLUMNS = 1000  # a table has t and one column per actuator or coordinate


def column_names(names: list[str], limit: int = 8) -> str:
    """Column names for a message: each cut to 40 characters, at most ``limit`` of them and a count."""
    shown = ", ".join(shorten(name, 40) for name in names[:limit])
    return shown + (f" and {len(names) - limit} more" if len(names) > limit else "")


def write_timeseries(path: str | Path, columns: list[tuple[str, str, np.ndarray]], missing: bool = False) -> Path:
    """Write columns (name, unit, values of shape (N,)) as CSV; returns the path.

    With ``missing``, a NaN is written as an empty cell: a value that does not exist (the torque ratio
    of a solve that failed), which :func:`read_table` reads back as NaN with ``missing=True``.
    """
    path = Path(path)
    lengths = {np.asarray(values).shape for _, _, values in columns}
    if len(lengths) != 1:
        raise InputError(f"{path}: columns have different shapes {sorted(lengths)}")
    with path.open("w", newline="", encoding="utf-8") as fh:
        writer = csv.writer(fh)
        writer.writerow([f"{name} [{unit}]" if unit else name for name, unit, _ in columns])
        data = np.column_stack([np.asarray(values, dtype=float) for _, _, values in columns])
        for row in data:
            writer.writerow(["" if missing and np.isnan(v) else repr(float(v)) for v in row])  # round-trips exactly
    return path


def read_table(path: str | Path, what: str = "table", missing: bool = False) -> dict[str, np.ndarray]:
    """Read a numeric CSV table: a header of names (``name [unit]``), then rows of numbers.

    Lines starting with ``#`` are comments. Every problem — missing file, not a
    regular UTF-8 file of at most 64 MiB, empty table, a row of the wrong
    length, a duplicated or empty column name, a non-numeric or non-finite
    entry — raises :class:`InputError` naming the file, the row and the column. With ``missing``, an
    empty cell is a value that does not exist and reads as NaN (tables written with ``missing=True``).

    Returns
    -------
    dict
        Column name (unit stripped) -> values, shape (N,), in file order.
    """
    path = Path(path)
    text = read_text_file(path, what, TABLE_MAX_BYTES, InputError)
    try:
        rows = [row for row in csv.reader(line for line in io.StringIO(text, newline="") if not line.startswith("#"))
                if row]
    except csv.Error as exc:
        raise InputError(f"{shorten(str(path))}: not a valid CSV table ({exc})") from None
    if len(rows) < 2:
        raise InputError(f"{path}: need a header line and at least one row of numbers")
    if len(rows[0]) > MAX_COLUMNS:
        raise InputError(f"{path}: {len(rows[0])} columns in the header; a table may have at most {MAX_COLUMNS}")
    header = [h.split("[")[0].strip() for h in rows[0]]
    if any(not h for h in header):
        raise InputError(f"{path}: empty column name in the header")
    dupes = sorted(h for h, n in collections.Counter(header).items() if n > 1)
    if dupes:
        raise InputError(f"{path}: duplicated column {shorten(', '.join(dupes))}")
    data = np.empty((len(rows) - 1, len(header)))
    for r, row in enumerate(rows[1:], start=2):
        if len(row) != len(header):
            raise InputError(f"{path}, line {r}: {len(row)} values, the header has {len(header)} columns")
        for c, cell in enumerate(row):
            if missing and not cell.strip():
                data[r - 2, c] = np.nan
                continue
            try:
                value = float(cell)
            except ValueError:
                raise InputError(f"{path}, line {r}, column {shorten(header[c], 40)}: {shorten(repr(cell), 60)} is not a "
                                 "number") from None
            if not np.isfinite(value):
                raise InputError(f"{path}, line {r}, column {shorten(header[c], 40)}: {shorten(repr(cell), 60)} is not "
                                 "finite")
            data[r - 2, c] = value
    return {name: data[:, k] for k, name in enumerate(header)}


def read_timeseries(path: str | Path, missing: bool = False) -> dict[str, np.ndarray]:
    """Columns of a file written by :func:`write_timeseries`, keyed by bare name (``missing``: as in
    :func:`read_table`; a payload search's ``payload_attempts.csv`` needs it)."""
    return read_table(path, "time series", missing)
