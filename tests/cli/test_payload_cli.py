"""`madl payload`: JSON fields, the folder it writes, usage errors."""

from __future__ import annotations

import json

from typer.testing import CliRunner

from madl.cli.app import app
from madl.io.timeseries import read_timeseries
from tests.ocp.problems import link_dict

runner = CliRunner()
REQUIRED = ("payload_max_kg", "criterion", "search", "binding_actuator", "binding_time_s", "solves", "time_s", "success")


def _config(tmp_path) -> str:
    path = tmp_path / "link.json"
    path.write_text(json.dumps(link_dict(theta=1.0, tf=1.0, stall=20.0, slope=1.0)), encoding="utf-8")
    return str(path)


def test_touch_bisection_json_and_folder(tmp_path):
    out = tmp_path / "madl"
    res = runner.invoke(app, ["payload", _config(tmp_path), "--accuracy", "0.01", "--no-compile", "--scan",
                              "--scan-max", "4", "--json", "--out", str(out)])
    assert res.exit_code == 0, res.output
    data = json.loads(res.stdout)
    for key in REQUIRED:
        assert key in data
    assert data["criterion"] == "touch" and data["search"] == "bisection" and data["success"]
    assert abs(data["payload_max_kg"] - (20 / 6 - 1)) <= 0.01  # closed form, tests/payload/test_search.py
    table = read_timeseries(out / "payload_attempts.csv")
    assert table["payload"].size == data["payloads_tried"] <= data["solves"]
    for name in ("summary.json", "trajectory.csv", "payload_scan.png", "torques.png"):
        assert (out / name).is_file()
    assert json.loads((out / "summary.json").read_text())["payload_study"]["payload_max_kg"] == data["payload_max_kg"]


def test_feasible_is_above_touch(tmp_path):
    cfg = _config(tmp_path)
    touch = json.loads(runner.invoke(app, ["payload", cfg, "--no-compile", "--json"]).stdout)
    feas = runner.invoke(app, ["payload", cfg, "--criterion", "feasible", "--no-compile", "--json"])
    assert feas.exit_code == 0, feas.output
    assert json.loads(feas.stdout)["payload_max_kg"] >= touch["payload_max_kg"]


def test_bad_criterion_is_a_usage_error(tmp_path):
    res = runner.invoke(app, ["payload", _config(tmp_path), "--criterion", "heaviest"])
    assert res.exit_code == 2
