"""The sweep's store: one SQLite database (``sweep.sqlite``), one row per point, written only by the client.

Rows are keyed by the point's key (:func:`madl.sweeps.jobs.point_key`). A row
is written in one transaction after the point's folder is complete (renamed
into place), so at any moment — SIGKILL included — the store holds exactly the
points whose folders are complete, and SQLite's write-ahead log with
``synchronous = FULL`` keeps the file whole. Every solve that reaches the
client is also logged in ``solves`` (one row per solve, retries included), so
a test, or a user, can count how often a point was solved.

``sweep.csv`` is an export (:func:`export_csv`), rewritten atomically; the
store is the record.
"""

from __future__ import annotations

import csv
import datetime
import io
import json
import math
import os
import sqlite3
import tempfile
from dataclasses import dataclass
from pathlib import Path

from madl.errors import InputError

__all__ = ["SweepStore", "StoredPoint", "STORE_NAME", "export_csv"]

STORE_NAME = "sweep.sqlite"
_SCHEMA = """
CREATE TABLE IF NOT EXISTS points (
    key TEXT PRIMARY KEY,
    grid_index INTEGER NOT NULL,
    params TEXT NOT NULL,
    link_model TEXT NOT NULL,
    criterion TEXT NOT NULL,
    state TEXT NOT NULL CHECK (state IN ('done', 'failed')),
    status TEXT NOT NULL,
    madl_kg REAL,
    binding_actuator TEXT,
    binding_time_s REAL,
    solves INTEGER,
    time_s REAL,
    message TEXT,
    folder TEXT,
    worker TEXT,
    finished_utc TEXT NOT NULL,
    n_solved INTEGER NOT NULL
);
CREATE TABLE IF NOT EXISTS solves (
    id INTEGER PRIMARY KEY AUTOINCREMENT,
    key TEXT NOT NULL,
    state TEXT NOT NULL,
    status TEXT NOT NULL,
    worker TEXT,
    time_s REAL,
    finished_utc TEXT NOT NULL
);
CREATE TABLE IF NOT EXISTS meta (name TEXT PRIMARY KEY, value TEXT NOT NULL);
"""
_COLUMNS = ("key", "grid_index", "params", "link_model", "criterion", "state", "status", "madl_kg", "binding_actuator",
            "binding_time_s", "solves", "time_s", "message", "folder", "worker", "finished_utc", "n_solved")


@dataclass(frozen=True)
class StoredPoint:
    """One row of the store (``params`` decoded: path -> value)."""

    key: str
    grid_index: int
    params: dict
    link_model: str
    criterion: str
    state: str
    status: str
    madl_kg: float | None
    binding_actuator: str | None
    binding_time_s: float | None
    solves: int | None
    time_s: float | None
    message: str
    folder: str | None
    worker: str | None
    finished_utc: str
    n_solved: int

    @property
    def done(self) -> bool:
        return self.state == "done"


def _now() -> str:
    return datetime.datetime.now(datetime.timezone.utc).isoformat(timespec="seconds")


def _finite(value):
    return None if value is None or not math.isfinite(float(value)) else float(value)


class SweepStore:
    """The SQLite store of one sweep folder (opened, created if new, by the client only)."""

    def __init__(self, folder: str | Path):
        self.folder = Path(folder)
        self.path = self.folder / STORE_NAME
        try:
            self._db = sqlite3.connect(self.path, timeout=30.0)
            self._db.execute("PRAGMA journal_mode = WAL")
            self._db.execute("PRAGMA synchronous = FULL")
            with self._db:
                self._db.executescript(_SCHEMA)
        except sqlite3.DatabaseError as exc:
            raise InputError(f"{self.path}: not a madl sweep store ({exc})") from None

    def close(self) -> None:
        self._db.close()

    def __enter__(self) -> "SweepStore":
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def set_meta(self, name: str, value) -> None:
        with self._db:
            self._db.execute("INSERT OR REPLACE INTO meta (name, value) VALUES (?, ?)", (name, json.dumps(value)))

    def meta(self, name: str, default=None):
        row = self._db.execute("SELECT value FROM meta WHERE name = ?", (name,)).fetchone()
        return default if row is None else json.loads(row[0])

    def record(self, *, key: str, grid_index: int, params: dict, link_model: str, criterion: str, success: bool,
               status: str, madl_kg, binding_actuator, binding_time_s, solves, time_s, message: str, folder,
               worker: str) -> StoredPoint:
        """Write (or replace, on a retry) the point's row and log the solve, in one transaction."""
        state = "done" if success else "failed"
        now = _now()
        with self._db:
            old = self._db.execute("SELECT n_solved FROM points WHERE key = ?", (key,)).fetchone()
            n = 1 + (old[0] if old else 0)
            values = (key, int(grid_index), json.dumps(params), link_model, criterion, state, status, _finite(madl_kg),
                      binding_actuator, _finite(binding_time_s), solves, _finite(time_s), message,
                      None if folder is None else str(folder), worker, now, n)
            self._db.execute(f"INSERT OR REPLACE INTO points ({', '.join(_COLUMNS)}) VALUES "
                             f"({', '.join('?' * len(_COLUMNS))})", values)
            self._db.execute("INSERT INTO solves (key, state, status, worker, time_s, finished_utc) VALUES "
                             "(?, ?, ?, ?, ?, ?)", (key, state, status, worker, _finite(time_s), now))
        return self.get(key)

    def _row(self, row) -> StoredPoint:
        data = dict(zip(_COLUMNS, row))
        data["params"] = json.loads(data["params"])
        return StoredPoint(**data)

    def get(self, key: str) -> StoredPoint | None:
        row = self._db.execute(f"SELECT {', '.join(_COLUMNS)} FROM points WHERE key = ?", (key,)).fetchone()
        return None if row is None else self._row(row)

    def points(self) -> list[StoredPoint]:
        rows = self._db.execute(f"SELECT {', '.join(_COLUMNS)} FROM points ORDER BY grid_index, link_model, criterion")
        return [self._row(r) for r in rows]

    def n_solves(self, key: str | None = None) -> int:
        if key is None:
            return int(self._db.execute("SELECT COUNT(*) FROM solves").fetchone()[0])
        return int(self._db.execute("SELECT COUNT(*) FROM solves WHERE key = ?", (key,)).fetchone()[0])


def export_csv(path: str | Path, rows: list[StoredPoint], param_paths: list[str]) -> Path:
    """``sweep.csv``: one line per point (SI units in the header), written atomically."""
    path = Path(path)
    buf = io.StringIO()
    w = csv.writer(buf)
    w.writerow(["index", *param_paths, "link_model", "criterion", "state", "status", "madl [kg]", "binding_actuator",
                "binding_time [s]", "solves", "time [s]", "folder", "key", "message"])

    def num(v):
        return "" if v is None else repr(float(v))

    for r in rows:
        w.writerow([r.grid_index, *[r.params.get(p, "") for p in param_paths], r.link_model, r.criterion, r.state,
                    r.status, num(r.madl_kg), r.binding_actuator or "", num(r.binding_time_s),
                    "" if r.solves is None else r.solves, num(r.time_s), r.folder or "", r.key, r.message])
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    try:
        with os.fdopen(fd, "w", encoding="utf-8", newline="") as fh:
            fh.write(buf.getvalue())
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
    return path
