"""A trajectory folder: ``trajectory.csv`` (the time series) and ``summary.json`` (everything else).

Both files are generated from the fields of :class:`~madl.ocp.result.Trajectory`:
a field whose metadata has ``csv`` is a time series, written as one column per
name (``prefix + name``); every other field goes into ``summary.json`` under
``"trajectory"``. A new field of the result is therefore saved and loaded
without touching this module. Floats are written with ``repr`` so that a
loaded trajectory equals the saved one; non-finite numbers become JSON
``null`` and are read back as NaN.

``summary.json`` also holds the display summary (``"summary"``, what
``--json`` printed), the provenance (:func:`provenance`) and, when given, the
config as solved, so that a folder can be shown, animated or re-run alone. It
is written last and atomically, after the CSV: a folder with a
``summary.json`` is complete.
"""

from __future__ import annotations

import dataclasses
import json
import os
from pathlib import Path

import numpy as np

from madl.config.schema import LinkModel
from madl.errors import InputError
from madl.io.files import read_text_file, shorten
from madl.io.outdir import MARKER, is_incomplete, marker_text
from madl.io.jsonio import write_json
from madl.io.timeseries import read_table, write_timeseries
from madl.ocp.method import Method
from madl.ocp.result import Replay, SolveStatus, Trajectory

__all__ = ["save_trajectory", "load_trajectory", "saved_config", "provenance", "read_summary", "SUMMARY_MAX_BYTES"]

SUMMARY_MAX_BYTES = 64 << 20  # the summaries madl writes are a few to a few hundred KiB

_UNITS = {"x": None, "u": "N·m", "lower": "N·m", "upper": "N·m", "lam": "", "torque_ratio": "", "t": "s"}
_ENUMS = {"method": Method, "link_model": LinkModel, "status": SolveStatus}


def _series_fields() -> list[dataclasses.Field]:
    return [f for f in dataclasses.fields(Trajectory) if "csv" in f.metadata]


def _columns(traj: Trajectory) -> list[tuple[str, str, np.ndarray]]:
    cols = []
    for f in _series_fields():
        value = getattr(traj, f.name)
        if value is None:
            continue
        if f.name == "t":
            cols.append(("t", "s", value))
            continue
        names = getattr(traj, f.metadata["names"])
        units = traj.x_units if f.name == "x" else [_UNITS[f.name]] * len(names)
        cols += [(f.metadata["csv"] + n, unit, value[k]) for k, (n, unit) in enumerate(zip(names, units))]
    return cols


def provenance() -> dict:
    """Where a result comes from: versions, the madl source's git commit (when it is a checkout), machine, time."""
    import datetime
    import platform
    import subprocess

    import casadi
    import scipy

    import madl

    commit = None
    try:
        src = Path(madl.__file__).resolve().parent
        run = subprocess.run(["git", "-C", str(src), "rev-parse", "HEAD"], capture_output=True, text=True, timeout=5)
        if run.returncode == 0:
            commit = run.stdout.strip()
    except (OSError, subprocess.SubprocessError):
        commit = None
    return {
        "madl_version": madl.__version__,
        "git_commit": commit,
        "python": platform.python_version(),
        "casadi": casadi.__version__,
        "numpy": np.__version__,
        "scipy": scipy.__version__,
        "machine": f"{platform.node()} ({platform.machine()}, {platform.system()} {platform.release()})",
        "written_utc": datetime.datetime.now(datetime.timezone.utc).isoformat(timespec="seconds"),
    }


def save_trajectory(traj: Trajectory, folder: str | Path, extra: dict | None = None, config=None) -> Path:
    """Write ``trajectory.csv``, then ``summary.json`` (atomically, last) into ``folder``.

    CSV columns: t [s]; the states by name (SI, rad); ``u_<actuator>`` [N·m];
    ``lam_<state>`` costates; ``lower_/upper_<actuator>`` envelopes [N·m];
    ``ratio_<actuator>`` torque ratios. ``config`` (a RobotConfig) is stored
    as ``config_as_solved``, with the payload set to the one solved for.
    """
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    write_timeseries(folder / "trajectory.csv", _columns(traj))
    fields = {f.name: getattr(traj, f.name) for f in dataclasses.fields(Trajectory)
              if "csv" not in f.metadata and "transient" not in f.metadata}
    rep = fields.pop("replay")
    record = {
        "summary": traj.summary(),
        "trajectory": fields,
        "replay": None if rep is None else {f.name: getattr(rep, f.name) for f in dataclasses.fields(Replay) if f.repr},
        "provenance": provenance(),
    }
    if config is not None:
        from madl.config.load import config_as_solved

        record["config_as_solved"] = config_as_solved(config, traj.payload_kg, float(traj.payload[1]))
    if extra:
        record.update(extra)
    write_json(folder / "summary.json", record)
    return folder


def read_summary(folder: str | Path) -> dict:
    """The parsed ``summary.json`` of a result folder.

    Raises :class:`InputError` naming the file when it is missing or broken,
    and when the folder is marked ``INCOMPLETE`` (a command was interrupted,
    stopped by an error, or is still writing it).
    """
    folder = Path(folder)
    if not folder.is_dir():
        raise InputError(f"{folder}: {'no such folder' if not folder.exists() else 'not a folder'} (give a result "
                         "folder written with --out)")
    if is_incomplete(folder):
        raise InputError(f"{folder}: incomplete ({marker_text(folder)}); its files are partial: run the command "
                         f"again (see {folder / MARKER})")
    path = folder / "summary.json"
    if not os.path.lexists(path):
        raise InputError(f"{path}: not found (a result folder has summary.json; one without it is incomplete)")
    text = read_text_file(path, "summary", SUMMARY_MAX_BYTES, InputError)
    try:
        record = json.loads(text)
    except (json.JSONDecodeError, RecursionError) as exc:
        raise InputError(f"{path}: not valid JSON ({shorten(str(exc), 120)}); the folder may have been written by an "
                         "interrupted run") from None
    if not isinstance(record, dict):
        raise InputError(f"{path}: must hold a JSON object")
    return record


def saved_config(folder: str | Path):
    """The RobotConfig a trajectory folder was solved with (``config_as_solved``), or None if it has none."""
    from madl.config.load import parse_config

    data = read_summary(folder).get("config_as_solved")
    return None if data is None else parse_config(data)


def _none_to_nan(value):
    if value is None:
        return float("nan")
    if isinstance(value, list):
        return [_none_to_nan(v) for v in value]
    return value


def _field_value(f: dataclasses.Field, value):
    if f.name in _ENUMS:
        return _ENUMS[f.name](value)
    if f.name == "cost_terms":
        return {k: _none_to_nan(v) for k, v in value.items()}
    hint = str(f.type)
    if "np.ndarray" in hint and value is not None:
        return np.asarray(_none_to_nan(value), dtype=float)
    if hint.startswith("float") and value is None and "None" not in hint:
        return float("nan")
    return value


def load_trajectory(folder: str | Path) -> Trajectory:
    """Read a folder written by :func:`save_trajectory` back into an equal Trajectory.

    Raises :class:`InputError` naming the file and the entry when summary.json
    or trajectory.csv lacks something or holds a value of the wrong kind
    (a truncated or hand-edited folder).
    """
    folder = Path(folder)
    record = read_summary(folder)
    try:
        return _trajectory_from(folder, record)
    except (KeyError, TypeError, ValueError, AttributeError, IndexError) as exc:
        if isinstance(exc, InputError):
            raise
        what = f"no entry {exc.args[0]!r}" if isinstance(exc, KeyError) else shorten(str(exc), 160)
        raise InputError(f"{folder / 'summary.json'}: does not describe a trajectory madl can read ({what}); it may "
                         "have been truncated, edited or written by another version of madl") from None


def _trajectory_from(folder: Path, record: dict) -> Trajectory:
    if "trajectory" not in record:
        raise InputError(f"{folder / 'summary.json'}: holds no trajectory (not a trajectory folder, or written by "
                         "an older madl)")
    data = read_table(folder / "trajectory.csv", "trajectory")
    stored = record["trajectory"]
    kwargs = {}
    for f in dataclasses.fields(Trajectory):
        if "transient" in f.metadata:
            continue
        if "csv" in f.metadata:
            if f.name == "t":
                kwargs["t"] = data["t"]
                continue
            names = stored[f.metadata["names"]]
            keys = [f.metadata["csv"] + n for n in names]
            kwargs[f.name] = np.vstack([data[k] for k in keys]) if all(k in data for k in keys) else None
        elif f.name == "replay":
            rep = record.get("replay")
            kwargs["replay"] = None if rep is None else Replay(**{
                g.name: _field_value(g, rep[g.name]) for g in dataclasses.fields(Replay) if g.repr})
        else:
            kwargs[f.name] = _field_value(f, stored[f.name])
    return Trajectory(**kwargs)

