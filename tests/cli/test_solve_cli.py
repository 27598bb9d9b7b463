"""`madl solve`: JSON fields, files written, exit code 1 on failure."""

from __future__ import annotations

import json

import pytest
from typer.testing import CliRunner

from madl.cli.app import app
from madl.io.trajectory import load_trajectory
from tests.ocp.problems import link_dict

runner = CliRunner()
REQUIRED = ("status", "success", "method", "link_model", "payload_kg", "cost", "terminal_residual",
            "max_torque_ratio", "binding_actuator", "solve_time_s")


def _config(tmp_path, **kw) -> str:
    path = tmp_path / "link.json"
    path.write_text(json.dumps(link_dict(**kw)), encoding="utf-8")
    return str(path)


@pytest.mark.parametrize("method", ["indirect", "direct"])
def test_solve_json_has_the_promised_fields_and_writes_the_folder(tmp_path, method):
    cfg = _config(tmp_path, theta=1.0, tf=1.0)
    out = tmp_path / "run"
    res = runner.invoke(app, ["solve", cfg, "--method", method, "--no-compile", "--json", "--out", str(out)])
    assert res.exit_code == 0, res.output
    data = json.loads(res.stdout)
    for key in REQUIRED:
        assert key in data
    assert data["success"] is True and data["method"] == method and data["link_model"] == "rigid"
    assert abs(data["cost"] - 6.0) < 1e-6  # the closed-form optimum of tests/ocp/test_closed_form.py
    for name in ("summary.json", "trajectory.csv", "path.png", "angles.png", "torques.png"):
        assert (out / name).is_file()
    back = load_trajectory(out)
    assert back.summary()["cost"] == data["cost"]


def test_unreachable_goal_exits_1_with_the_reason(tmp_path):
    cfg = _config(tmp_path, theta=1.0, tf=1.0, stall=0.5, slope=0.0)
    res = runner.invoke(app, ["solve", cfg, "--method", "direct", "--no-compile", "--json"])
    assert res.exit_code == 1
    data = json.loads(res.stdout)
    assert data["success"] is False
    assert "IPOPT" in res.stderr


def test_bad_method_is_a_usage_error(tmp_path):
    res = runner.invoke(app, ["solve", _config(tmp_path), "--method", "shooting"])
    assert res.exit_code == 2


def test_seed_errors_name_the_option_and_why(tmp_path):
    cfg = _config(tmp_path, theta=1.0, tf=1.0)  # a rigid link
    res = runner.invoke(app, ["solve", cfg, "--seed", "foreshortening-homotopy", "--no-compile"])
    assert res.exit_code == 1 and "seed = foreshortening-homotopy" in res.output and "links are rigid" in res.output
    res = runner.invoke(app, ["solve", cfg, "--method", "direct", "--seed", "straight-line", "--no-compile"])
    assert res.exit_code == 1 and "--seed straight-line: seeds the indirect solver" in res.output
    res = runner.invoke(app, ["solve", cfg, "--seed", "random"])
    assert res.exit_code == 2


def test_the_straight_line_seed_reaches_the_closed_form_optimum(tmp_path):
    cfg = _config(tmp_path, theta=1.0, tf=1.0)
    res = runner.invoke(app, ["solve", cfg, "--seed", "straight-line", "--no-compile", "--json"])
    assert res.exit_code == 0, res.output
    data = json.loads(res.stdout)
    assert abs(data["cost"] - 6.0) < 1e-6 and "straight line" in data["message"]
