"""The command line: JSON outputs, files written, one-line errors with exit code 1."""

from __future__ import annotations

import json

import numpy as np
import tomllib
from typer.testing import CliRunner

from madl.cli.app import app
from madl.config.load import example_path
from madl.io.timeseries import read_timeseries

runner = CliRunner()


def _small_config(tmp_path, **changes) -> str:
    text = example_path("paper-case1").read_text(encoding="utf-8").replace("modes = 2", "modes = 1")
    for old, new in changes.items():
        text = text.replace(old, new)
    path = tmp_path / "robot.toml"
    path.write_text(text, encoding="utf-8")
    tomllib.loads(text)
    return str(path)


def test_examples_lists_the_paper_cases():
    res = runner.invoke(app, ["examples"])
    assert res.exit_code == 0
    for name in ("paper-case1", "paper-case2", "paper-case3"):
        assert name in res.stdout


def test_examples_prints_and_copies_one_to_edit(tmp_path):
    res = runner.invoke(app, ["examples", "three-link-arm"])
    assert res.exit_code == 0
    assert res.stdout == example_path("three-link-arm").read_text(encoding="utf-8")
    target = tmp_path / "my-arm.toml"
    res = runner.invoke(app, ["examples", "three-link-arm", "--copy", str(target)])
    assert res.exit_code == 0, res.output
    assert tomllib.loads(target.read_text(encoding="utf-8"))["name"] == "three-link-arm"
    again = runner.invoke(app, ["examples", "three-link-arm", "--copy", str(target)])
    assert again.exit_code == 1 and "--force" in again.stderr
    assert runner.invoke(app, ["examples", "three-link-arm", "--copy", str(target), "--force"]).exit_code == 0
    unknown = runner.invoke(app, ["examples", "four-link-arm"])
    assert unknown.exit_code == 1 and "three-link-arm" in unknown.stderr


def test_every_command_says_what_it_does_with_an_example():
    top = runner.invoke(app, ["--help"])
    assert top.exit_code == 0 and "Example:" in top.stdout
    names = [c.name or c.callback.__name__ for c in app.registered_commands]
    assert {"solve", "payload", "compare", "run", "show", "animate", "examples"} <= set(names)
    for name in names:
        res = runner.invoke(app, [name, "--help"])
        assert res.exit_code == 0, name
        assert "Example" in res.stdout, f"madl {name} --help has no example"


def test_info_json_sizes_and_names():
    res = runner.invoke(app, ["info", "paper-case1", "--json"])
    assert res.exit_code == 0, res.output
    data = json.loads(res.stdout)
    # q = [X_F, Y_F, phi, theta_r, theta_l, theta_1, theta_2, 4 modes]; v drops X_F, Y_F, phi
    assert (data["nq"], data["nv"], data["nx"], data["nu"]) == (11, 8, 19, 4)
    assert data["u_names"] == ["tau_r", "tau_l", "tau_1", "tau_2"]
    assert data["q_names"][:7] == ["X_F", "Y_F", "phi", "theta_r", "theta_l", "theta_1", "theta_2"]
    rigid = json.loads(runner.invoke(app, ["info", "paper-case1", "--json", "--link-model", "rigid"]).stdout)
    assert (rigid["nq"], rigid["nv"]) == (7, 4)


def test_modes_json_is_ascending_per_link():
    res = runner.invoke(app, ["modes", "paper-case1", "--json"])
    assert res.exit_code == 0
    links = json.loads(res.stdout)["links"]
    assert len(links) == 2
    for link in links:
        f = link["frequencies_hz"]
        assert len(f) == 2 and all(b > a > 0 for a, b in zip(f, f[1:]))


def test_bad_value_is_one_line_exit_1(tmp_path):
    path = _small_config(tmp_path, **{"EI = 800.0\nmodes = 1\n\n[payload]": "EI = -5\nmodes = 1\n\n[payload]"})
    res = runner.invoke(app, ["info", path])
    assert res.exit_code == 1
    assert "arm.links[1].EI = -5 N·m²: must be > 0" in res.output
    assert "Traceback" not in res.output


def test_unknown_example_and_bad_link_model():
    res = runner.invoke(app, ["info", "no-such-robot"])
    assert res.exit_code == 1 and "no such file or bundled example" in res.output
    res = runner.invoke(app, ["info", "paper-case1", "--link-model", "soft"])
    assert res.exit_code == 2


def test_simulate_prescribed_task_writes_files(tmp_path):
    out = tmp_path / "sim"
    res = runner.invoke(app, ["simulate", "paper-case1", "--prescribed", "task", "--link-model", "rigid",
                              "--out", str(out), "--json"])
    assert res.exit_code == 0, res.output
    summary = json.loads(res.stdout)
    assert summary["success"] is True
    for name in ("simulation.csv", "simulation.png", "summary.json", "prescribed_motion.csv"):
        assert (out / name).is_file()
    cols = read_timeseries(out / "simulation.csv")
    # the reference motion ends on the task's goal (base pose of case 1)
    np.testing.assert_allclose([cols["X_F"][-1], cols["Y_F"][-1], cols["phi"][-1]],
                               [1.6, -0.2, np.radians(15.0)], rtol=0, atol=1e-6)
    assert json.loads((out / "summary.json").read_text())["kind"] == "prescribed"


def test_simulate_torques_csv_and_column_errors(tmp_path):
    path = _small_config(tmp_path)
    table = tmp_path / "u.csv"
    t = np.linspace(0, 0.3, 7)
    rows = ["t [s],tau_r [N*m],tau_l [N*m],tau_1 [N*m],tau_2 [N*m]"]
    rows += [f"{v},{1.0},{-1.0},{2.0 * v},{0.5}" for v in t]
    table.write_text("\n".join(rows) + "\n", encoding="utf-8")
    out = tmp_path / "fwd"
    res = runner.invoke(app, ["simulate", path, "--torques", str(table), "--out", str(out), "--json"])
    assert res.exit_code == 0, res.output
    summary = json.loads(res.stdout)
    assert summary["kind"] == "torques" and summary["t_final_s"] == 0.3
    assert summary["max_constraint_residual_m_s"] < 1e-8
    cols = read_timeseries(out / "simulation.csv")
    np.testing.assert_allclose(cols["tau_1"], 2.0 * cols["t"], rtol=0, atol=1e-12)
    bad = tmp_path / "bad.csv"
    bad.write_text("t,tau_r,tau_left,tau_1,tau_2\n0,0,0,0,0\n1,0,0,0,0\n", encoding="utf-8")
    res = runner.invoke(app, ["simulate", path, "--torques", str(bad), "--out", str(out)])
    assert res.exit_code == 1
    assert "missing tau_l; unknown tau_left" in res.output


def test_simulate_needs_exactly_one_input(tmp_path):
    res = runner.invoke(app, ["simulate", "paper-case1", "--out", str(tmp_path)])
    assert res.exit_code == 2
