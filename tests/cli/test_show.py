"""Result folders carry their provenance and config: `madl show` reproduces them, and re-running reproduces the numbers."""

from __future__ import annotations

import json

import numpy as np
from typer.testing import CliRunner

from madl.cli.app import app
from madl.model.model import build_model
from madl.ocp.indirect import IndirectOptions, solve_indirect
from madl.ocp.problem import build_spec
from madl.io.trajectory import load_trajectory, saved_config
from tests.ocp.problems import link_dict

runner = CliRunner()


def test_show_reprints_the_saved_summary_and_regenerates_figures_and_the_config_reproduces_the_numbers(tmp_path):
    cfg = tmp_path / "link.json"
    cfg.write_text(json.dumps(link_dict(theta=1.0, tf=1.0, payload=0.5)))
    sol = tmp_path / "sol"
    res = runner.invoke(app, ["solve", str(cfg), "--no-bounds", "--no-compile", "--out", str(sol), "--json"])
    assert res.exit_code == 0, res.output
    printed = json.loads(res.stdout)
    record = json.loads((sol / "summary.json").read_text())
    prov = record["provenance"]
    assert prov["madl_version"] and prov["casadi"] and prov["machine"] and prov["written_utc"]
    assert record["config_as_solved"]["task"]["tf"] == 1.0
    (sol / "path.png").unlink()
    res = runner.invoke(app, ["show", str(sol), "--json"])
    assert res.exit_code == 0, res.output
    shown = json.loads(res.stdout)
    assert shown["summary"] == json.loads(json.dumps(record["summary"]))  # exactly what was saved
    assert shown["summary"]["cost"] == printed["cost"]  # and what the solve printed
    assert (sol / "path.png").is_file()
    # the saved config, solved again, gives the same numbers
    again = solve_indirect(build_spec(build_model(saved_config(sol)), impose_bounds=False), IndirectOptions(compile=False))
    back = load_trajectory(sol)
    assert again.cost == back.cost
    np.testing.assert_array_equal(again.x, back.x)


def test_animate_uses_the_saved_config_and_show_names_a_folder_without_one(tmp_path):
    cfg = tmp_path / "link.json"
    cfg.write_text(json.dumps(link_dict(theta=1.0, tf=1.0)))
    sol = tmp_path / "sol"
    assert runner.invoke(app, ["solve", str(cfg), "--no-bounds", "--no-compile", "--out", str(sol)]).exit_code == 0
    res = runner.invoke(app, ["animate", str(sol), "--frames", "3"])
    assert res.exit_code == 0, res.output
    assert (sol / "animation.gif").is_file()
    record = json.loads((sol / "summary.json").read_text())
    del record["config_as_solved"]
    (sol / "summary.json").write_text(json.dumps(record))
    res = runner.invoke(app, ["show", str(sol)])
    assert res.exit_code == 1 and "pass --config" in " ".join(res.stderr.split())
