"""Point folders: ``DIR/points/<name>/``, each a payload result folder, written atomically by the client.

A point folder holds ``payload_attempts.csv``, ``trajectory.csv`` (the
trajectory at the MADL, when there is one), ``point.json`` (the point: key,
parameters, case, outcome) and ``summary.json`` (the payload study's
summary, the provenance and the config as solved; ``madl show`` and
``madl animate`` read it). It is written into a hidden temporary folder and
renamed into place, so a point folder is complete or absent. Per-point
trajectory figures are not drawn (``madl show DIR/points/<name>`` draws them).

A point folder whose row is missing from the store (the client was killed
between the rename and the row's commit) is *adopted* on the next run from its
``point.json``, so no finished point is solved twice.
"""

from __future__ import annotations

import json
import shutil
import tempfile
from pathlib import Path

from madl.config.load import parse_config
from madl.io.folders import write_attempts
from madl.io.jsonio import jsonable, write_json
from madl.io.trajectory import save_trajectory
from madl.sweeps.jobs import PointOutcome, PointTask
from madl.sweeps.store import SweepStore

__all__ = ["POINTS_DIR", "write_point_folder", "adopt_orphans", "row_fields"]

POINTS_DIR = "points"


def row_fields(task: PointTask, outcome: PointOutcome, folder: str | None) -> dict:
    """The store row's fields of a finished point (also written to its point.json)."""
    s = outcome.summary
    return jsonable({"key": task.key, "grid_index": task.index, "params": task.params,
                     "link_model": task.case.link_model.value, "criterion": task.case.criterion.value,
                     "success": outcome.success, "status": outcome.status,
                     "madl_kg": s.get("payload_max_kg"),
                     "binding_actuator": s.get("binding_actuator"), "binding_time_s": s.get("binding_time_s"),
                     "solves": s.get("solves"), "time_s": outcome.time_s, "message": outcome.message,
                     "folder": folder, "worker": outcome.worker})


def write_point_folder(root: Path, task: PointTask, outcome: PointOutcome, attempt: int = 1) -> tuple[str, dict]:
    """Write the point's folder under ``root/points`` atomically; its name (relative to root) and its row fields."""
    points = Path(root) / POINTS_DIR
    points.mkdir(parents=True, exist_ok=True)
    name = f"p{task.index:04d}-{task.case.label}-{task.key[:8]}" + ("" if attempt <= 1 else f"-r{attempt}")
    rel = f"{POINTS_DIR}/{name}"
    fields = row_fields(task, outcome, rel)
    tmp = Path(tempfile.mkdtemp(prefix=f".{name}.", dir=points))
    try:
        files = [write_attempts(tmp / "payload_attempts.csv", outcome.attempts), "point.json"]
        write_json(tmp / "point.json", fields)
        summary = {**outcome.summary, "sweep_point": fields}
        if outcome.trajectory is not None:
            summary["files"] = ["summary.json", "trajectory.csv", *files]
            save_trajectory(outcome.trajectory, tmp, extra={"payload_study": summary}, config=parse_config(task.config))
        else:
            summary["files"] = ["summary.json", *files]
            write_json(tmp / "summary.json", {"payload_study": summary, "config_as_solved": task.config})
        final = points / name
        if final.exists():  # a folder of an earlier solve that never reached the store
            shutil.rmtree(final)
        tmp.rename(final)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    return rel, fields


def adopt_orphans(root: Path, store: SweepStore) -> int:
    """Record complete point folders the store lacks; remove half-written hidden ones. The number adopted."""
    points = Path(root) / POINTS_DIR
    if not points.is_dir():
        return 0
    n = 0
    for entry in sorted(points.iterdir()):
        if entry.name.startswith("."):
            shutil.rmtree(entry, ignore_errors=True)
            continue
        record = entry / "point.json"
        if not record.is_file() or not (entry / "summary.json").is_file():
            continue
        try:
            fields = json.loads(record.read_text(encoding="utf-8"))
        except (OSError, json.JSONDecodeError):
            continue
        row = store.get(fields.get("key", ""))
        if row is None or (row.folder != fields.get("folder") and not row.done and fields.get("success")):
            store.record(**fields)
            n += 1
    return n
