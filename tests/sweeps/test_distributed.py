"""Sweeps on Dask: a 2-worker LocalCluster gives exactly the serial numbers; a SIGKILLed client loses nothing.

Rigid links and short tf only, so that each point is a second or two.
"""

from __future__ import annotations

import os
import signal
import sqlite3
import subprocess
import sys
import time
from pathlib import Path

import madl
from madl.io.timeseries import read_table
from madl.sweeps.store import SweepStore

VARY = {"task.tf": [1.9, 2.0, 2.1]}


def _numbers(result):
    return [(r.params, r.state, r.status, r.madl_kg, r.binding_actuator, r.binding_time_s) for r in result.rows]


def test_two_workers_give_exactly_the_serial_numbers(tmp_path):
    serial = madl.sweep("paper-case1", VARY, out=tmp_path / "serial", serial=True, figures=False)
    dist = madl.sweep("paper-case1", VARY, out=tmp_path / "dask", workers=2, figures=True)
    assert "local cluster, 2 worker(s)" in dist.engine
    assert all(r.success for r in serial.rows) and len(serial.rows) == 3
    # the same code on another process: bit-for-bit the same payloads, binding actuators and times
    assert _numbers(dist) == _numbers(serial)
    for a, b in zip(serial.rows, dist.rows):
        ta, tb = (read_table(r.folder / "payload_attempts.csv", missing=True) for r in (a, b))
        for column in ("payload", "max_torque_ratio", "cost", "binding_time", "solves"):  # not the wall times
            assert ta[column].tobytes() == tb[column].tobytes(), column
        assert (b.folder / "trajectory.csv").is_file() and (b.folder / "summary.json").is_file()
    assert dist.figures == ("madl.png",) and (tmp_path / "dask" / "sweep.csv").is_file()
    # madl show DIR on a sweep folder: the table from the store, nothing solved
    from typer.testing import CliRunner

    from madl.cli.app import app

    shown = CliRunner().invoke(app, ["show", str(tmp_path / "dask"), "--no-figures"])
    assert shown.exit_code == 0, shown.output
    assert "3 done, 0 failed, 0 pending of 3 points" in shown.stdout and "tau_r" in shown.stdout
    # a rerun solves nothing (and starts no cluster)
    again = madl.sweep("paper-case1", VARY, out=tmp_path / "dask", workers=2, figures=False)
    assert again.solved == 0 and again.skipped == 3 and again.engine.startswith("none")
    assert _numbers(again) == _numbers(serial)


def _rows(db: Path) -> int:
    if not db.is_file():
        return 0
    try:
        with sqlite3.connect(f"file:{db}?mode=ro", uri=True, timeout=5) as con:
            return con.execute("SELECT COUNT(*) FROM points").fetchone()[0]
    except sqlite3.OperationalError:
        return 0


def _children(pid: int) -> list:
    import psutil

    try:
        return psutil.Process(pid).children(recursive=True)
    except psutil.NoSuchProcess:
        return []


def test_sigkill_mid_sweep_then_rerun_solves_each_point_once(tmp_path):
    import psutil

    out = tmp_path / "sweep"
    values = "1.9,1.95,2.0,2.05,2.1,2.15"
    cmd = [sys.executable, "-m", "madl", "sweep", "paper-case1", "--vary", f"task.tf={values}", "--link-models",
           "rigid", "--workers", "1", "--no-figures", "--out", str(out)]
    proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, start_new_session=True)
    children = []
    try:
        deadline = time.monotonic() + 120
        while _rows(out / "sweep.sqlite") < 2 and time.monotonic() < deadline and proc.poll() is None:
            children = _children(proc.pid) or children
            time.sleep(0.05)
        assert proc.poll() is None, "the sweep finished before it could be killed"
        children = _children(proc.pid) or children
        os.kill(proc.pid, signal.SIGKILL)
        proc.wait(timeout=10)
    finally:
        # the cluster's worker processes were the client's children: end them too (by pid, ours only)
        for child in children:
            try:
                child.kill()
            except psutil.NoSuchProcess:
                pass
    killed_rows = _rows(out / "sweep.sqlite")
    assert 2 <= killed_rows < 6
    res = subprocess.run(cmd, capture_output=True, text=True, timeout=300)
    assert res.returncode == 0, res.stderr
    with SweepStore(out) as store:
        points = store.points()
        assert len(points) == 6 and all(p.done for p in points)
        # one solve per point: those finished before the kill were not solved again
        assert store.n_solves() == 6 and all(store.n_solves(p.key) == 1 for p in points)
    assert not [p for p in (out / "points").iterdir() if p.name.startswith(".")]
    assert len(list((out / "points").iterdir())) == 6
    assert "solved now" in res.stdout and f"already stored {killed_rows}" in res.stdout
