"""The SQLite store and the point folders: one row per point, solves counted, orphans adopted, CSV export."""

from __future__ import annotations

import csv

from madl.sweeps.store import SweepStore, export_csv


def _fields(key, **kw):
    base = dict(key=key, grid_index=0, params={"task.tf": 1.9}, link_model="rigid", criterion="touch", success=True,
                status="bound", madl_kg=7.5, binding_actuator="tau_r", binding_time_s=0.8, solves=7, time_s=1.0,
                message="ok", folder=f"points/{key}", worker="w")
    base.update(kw)
    return base


def test_rows_replace_and_solves_log(tmp_path):
    with SweepStore(tmp_path) as store:
        store.record(**_fields("a", success=False, status="failed_solve", madl_kg=float("inf")))
        row = store.record(**_fields("a"))
        assert row.done and row.n_solved == 2 and row.madl_kg == 7.5
        store.record(**_fields("b", grid_index=1, params={"task.tf": 2.0}))
        assert len(store.points()) == 2 and store.n_solves() == 3 and store.n_solves("a") == 2
    with SweepStore(tmp_path) as store:  # reopened: the same rows
        export_csv(tmp_path / "sweep.csv", store.points(), ["task.tf"])
    with open(tmp_path / "sweep.csv", newline="") as fh:
        rows = list(csv.DictReader(fh))
    assert [r["task.tf"] for r in rows] == ["1.9", "2.0"] and rows[0]["madl [kg]"] == "7.5"


def test_orphan_point_folder_is_adopted(tmp_path):
    from madl.io.jsonio import write_json
    from madl.sweeps.points import adopt_orphans

    folder = tmp_path / "points" / "p0000-touch-rigid-abc"
    folder.mkdir(parents=True)
    write_json(folder / "point.json", _fields("abc", folder="points/p0000-touch-rigid-abc"))
    write_json(folder / "summary.json", {})
    half = tmp_path / "points" / ".p0001-touch-rigid-def.tmp"
    half.mkdir()
    with SweepStore(tmp_path) as store:
        assert adopt_orphans(tmp_path, store) == 1
        assert store.get("abc").done and store.n_solves("abc") == 1
        assert adopt_orphans(tmp_path, store) == 0
    assert not half.exists()
