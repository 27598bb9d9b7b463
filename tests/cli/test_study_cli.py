"""`madl compare` and `madl run`: the table's numbers, the folder, and errors."""

from __future__ import annotations

import json

import numpy as np
from typer.testing import CliRunner

from madl.cli.app import app
from madl.io.timeseries import read_timeseries
from madl.io.trajectory import load_trajectory
from tests.ocp.problems import link_dict

runner = CliRunner()


def test_compare_rigid_and_linear_links(tmp_path):
    # EI = 120 N·m²: the linear model's touch search ends on a bound (at EI = 60 the smooth extremal's
    # branch ends near 1.37 kg, below the bound: a case for tests/payload/test_branches.py)
    cfg = tmp_path / "link.json"
    cfg.write_text(json.dumps(link_dict(theta=1.0, tf=1.0, stall=20.0, slope=1.0, modes=1, EI=120.0)))
    out = tmp_path / "cmp"
    res = runner.invoke(app, ["compare", str(cfg), "--link-models", "rigid,linear", "--accuracy", "0.02",
                              "--no-compile", "--json", "--out", str(out)])
    assert res.exit_code == 0, res.output
    rows = {r["link_model"]: r for r in json.loads(res.stdout)["rows"]}
    assert abs(rows["rigid"]["touch_kg"] - (20 / 6 - 1)) <= 0.02  # closed form of tests/payload
    for r in rows.values():
        assert r["feasible_kg"] is None  # not asked for (tests/cli/test_payload_cli.py checks feasible >= touch)
        assert r["peak_torque_ratio"] <= 1.0 + 1e-6
    assert rows["linear"]["peak_tip_deflection_m"] > 0
    assert (out / "torques.png").is_file() and (out / "deflection.png").is_file()
    back = load_trajectory(out / "touch-linear")
    assert abs(back.payload_kg - rows["linear"]["touch_kg"]) < 1e-12
    # every payload tried, per model: the table agrees with the study's attempts and contains its maximum
    summary = json.loads((out / "summary.json").read_text())
    for model in ("rigid", "linear"):
        table = read_timeseries(out / f"payload_attempts-touch-{model}.csv", missing=True)
        study = json.loads((out / f"touch-{model}" / "summary.json").read_text())["payload_study"]
        assert table["payload"].tolist() == [a["payload_kg"] for a in study["attempts"]]
        allowed = table["payload"][table["allowed"] == 1.0]
        assert abs(allowed.max() - rows[model]["touch_kg"]) < 1e-12
        assert np.all(table["max_torque_ratio"][table["allowed"] == 1.0] <= 1.0 + 1e-6)
        assert np.any(table["allowed"] == 0.0)  # the search also records the payload it found too heavy
    assert sorted(summary["payload_tables"]) == ["payload_attempts-touch-linear.csv", "payload_attempts-touch-rigid.csv"]


def test_compare_feasible_by_continuation_reaches_the_bang_bang_maximum(tmp_path):
    from tests.cli.test_payload_cli import _bang_bang_max_payload

    cfg = tmp_path / "link.json"
    cfg.write_text(json.dumps(link_dict(theta=1.0, tf=1.0, stall=20.0, slope=1.0)))
    out = tmp_path / "cmp"
    res = runner.invoke(app, ["compare", str(cfg), "--link-models", "rigid", "--accuracy", "0.02", "--feasible",
                              "--feasible-search", "continuation", "--no-compile", "--json", "--out", str(out)])
    assert res.exit_code == 0, res.output
    row = json.loads(res.stdout)["rows"][0]
    m_star = _bang_bang_max_payload(20.0, 1.0, 1.0, 1.0, rod_inertia=3.0 / 3)  # closed form, 3.99166 kg
    assert row["feasible_search"] == "continuation" and row["feasible_status"] == "bound", row["feasible_message"]
    assert m_star - 0.02 <= row["feasible_kg"] <= m_star  # the fold within the search's accuracy e = 0.02
    assert row["touch_kg"] < row["feasible_kg"]
    assert (out / "feasible-rigid" / "summary.json").is_file()
    table = read_timeseries(out / "payload_attempts-feasible-rigid.csv", missing=True)
    assert abs(table["payload"][table["allowed"] == 1.0].max() - row["feasible_kg"]) < 1e-12


def test_feasible_search_of_compare_and_run_usage_errors(tmp_path):
    cfg = tmp_path / "link.json"
    cfg.write_text(json.dumps(link_dict(theta=1.0, tf=1.0, stall=20.0, slope=1.0)))
    res = runner.invoke(app, ["compare", str(cfg), "--feasible-search", "continuation"])
    assert res.exit_code == 1 and "add --feasible" in res.output
    res = runner.invoke(app, ["run", "paper-case2", "--feasible-search", "continuation"])
    assert res.exit_code == 1 and "paper-case2" in res.output and "--feasible-search" in res.output
    res = runner.invoke(app, ["run", "paper-case1", "--feasible", "none", "--feasible-search", "continuation"])
    assert res.exit_code == 1 and "--feasible none" in res.output
    res = runner.invoke(app, ["compare", str(cfg), "--feasible", "--feasible-search", "bisection"])
    assert res.exit_code == 2 and "bisection" in res.output


def test_figures_in_svg_and_pdf_on_request(tmp_path):
    cfg = tmp_path / "link.json"
    cfg.write_text(json.dumps(link_dict(theta=1.0, tf=1.0, stall=20.0, slope=1.0)))
    out = tmp_path / "fig"
    res = runner.invoke(app, ["solve", str(cfg), "--no-compile", "--json", "--out", str(out),
                              "--figure-format", "svg,pdf"])
    assert res.exit_code == 0, res.output
    names = json.loads(res.stdout)["figures"]
    assert names and all(n.endswith((".svg", ".pdf")) for n in names)
    assert not list(out.glob("*.png"))
    for name in names:
        head = (out / name).read_bytes()[:200]
        assert head.startswith(b"%PDF") if name.endswith(".pdf") else b"<svg" in head or b"<?xml" in head
    bad = runner.invoke(app, ["solve", str(cfg), "--figure-format", "png,eps"])
    assert bad.exit_code == 2 and "'png,eps'" in bad.output and "--figure-format" in bad.output


def test_run_paper_case1_rigid(tmp_path):
    out = tmp_path / "case1"
    res = runner.invoke(app, ["run", "paper-case1", "--link-models", "rigid", "--feasible", "none", "--no-compile",
                              "--json", "--out", str(out)])
    assert res.exit_code == 0, res.output
    data = json.loads(res.stdout)
    row = data["rows"][0]
    assert row["link_model"] == "rigid" and 5.0 < row["touch_kg"] < 12.0
    assert (out / "summary.json").is_file() and (out / "path.png").is_file()


def test_run_unknown_study_lists_the_available_ones():
    res = runner.invoke(app, ["run", "paper-case9"])
    assert res.exit_code == 2  # a usage error, before anything runs
    assert "paper-case1" in res.output and "paper-case9" in res.output


def test_run_paper_case2_linear_one_mode(tmp_path):
    """Case study 2 end to end: both costs solved, measured, written; min vibration vibrates less."""
    out = tmp_path / "case2"
    res = runner.invoke(app, ["run", "paper-case2", "--link-models", "linear", "--modes", "1", "--out", str(out), "--json"])
    assert res.exit_code == 0, res.output
    summary = json.loads(res.stdout)
    rows = {r["cost_preset"]: r for r in summary["rows"]}
    assert set(rows) == {"min_effort", "min_vibration"}
    assert all(r["success"] and r["replay_h"] <= 1e-4 for r in rows.values())
    eff, vib = rows["min_effort"], rows["min_vibration"]
    assert vib["mean_flexural_energy_J"] < 0.1 * eff["mean_flexural_energy_J"]
    assert max(vib["rms_tip_deflection_m"]) < max(eff["rms_tip_deflection_m"])
    assert vib["effort"] >= eff["effort"]  # min effort is the cheapest in effort
    for name in ("path-min_vibration.png", "deflection.png", "min_vibration-linear/trajectory.csv", "summary.json"):
        assert (out / name).exists(), name


def test_run_paper_case3_rigid_without_sweep(tmp_path):
    out = tmp_path / "case3"
    res = runner.invoke(app, ["run", "paper-case3", "--link-models", "rigid", "--no-sweep", "--out", str(out), "--json"])
    assert res.exit_code == 0, res.output
    row = json.loads(res.stdout)["rows"][0]
    assert row["madl_with_kg"] <= row["madl_without_kg"]  # the obstacle never raises the MADL
    # regression (tests/regression/reference.py): e = 0.1 kg, so each MADL is within e of the stored one
    from tests.regression.reference import CASE3_RIGID_KG

    assert abs(row["madl_without_kg"] - CASE3_RIGID_KG["without"]) <= 0.1
    assert abs(row["madl_with_kg"] - CASE3_RIGID_KG["with"]) <= 0.1
    assert row["min_clearance_m"] > 0
    back = load_trajectory(out / "touch-with-rigid")
    assert back.clearance["min_clearance_m"] == row["min_clearance_m"]
    assert (out / "path.png").is_file() and (out / "torques.png").is_file()


def test_solve_with_obstacles_reports_clearance_and_refuses_constraints_for_indirect(tmp_path):
    res = runner.invoke(app, ["solve", "paper-case3", "--link-model", "rigid", "--method", "direct", "--no-bounds",
                              "--avoid", "constraint", "--json"])
    assert res.exit_code == 0, res.output
    data = json.loads(res.stdout)
    assert data["min_clearance_m"] >= -1e-9 and set(data["clearance"]["parts"]) >= {"base", "link_1", "payload"}
    res = runner.invoke(app, ["solve", "paper-case3", "--link-model", "rigid", "--avoid", "constraint", "--no-bounds"])
    assert res.exit_code == 1 and "belong to the direct solver" in " ".join(res.stderr.split())
    res = runner.invoke(app, ["solve", "paper-case1", "--link-model", "rigid", "--avoid", "potential"])
    assert res.exit_code == 2 and "no [[obstacles]]" in res.output


def test_compare_table_says_which_feasible_search_and_when_it_is_a_lower_bound():
    from madl.cli.studies import _feasible_cell

    assert _feasible_cell({"feasible_kg": None}) == "—"  # not asked for
    assert _feasible_cell({"feasible_kg": 24.3, "feasible_status": "bound", "feasible_search": "nlp"}) == "24.3"
    assert (_feasible_cell({"feasible_kg": 5.229, "feasible_status": "failed_solve", "feasible_search": "continuation"})
            == "≥ 5.229 (continuation)")
    assert _feasible_cell({"feasible_kg": None, "feasible_status": "nlp_failed", "feasible_search": "nlp"}) == \
        "none (nlp_failed)"
