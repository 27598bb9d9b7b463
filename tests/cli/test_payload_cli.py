"""`madl payload`: JSON fields, the folder it writes, usage errors."""

from __future__ import annotations

import json

import numpy as np
import pytest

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
    table = read_timeseries(out / "payload_attempts.csv", missing=True)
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


def _bang_bang_max_payload(stall: float, slope: float, theta: float, tf: float, rod_inertia: float) -> float:
    """The heaviest tip mass one rigid link (no gravity) can move rest to rest by theta in tf.

    At the maximum the only feasible torque is bang-bang on the envelope U± = ±K1 − K2·ω: accelerate on
    I·ω̇ = K1 − K2·ω until t1, brake on I·ω̇ = −K1 − K2·ω to rest at tf. Both arcs integrate in closed form;
    I = rod_inertia + m (L = 1 m) and t1 solve the two conditions (end at rest at tf, angle theta).
    """
    from scipy.optimize import fsolve

    k1, k2 = stall, slope

    def conditions(z):
        inertia, t1 = z
        a = k2 / inertia
        w1 = k1 / k2 * (1 - np.exp(-a * t1))
        theta1 = k1 / k2 * (t1 - (1 - np.exp(-a * t1)) / a)
        tau2 = np.log((k2 * w1 + k1) / k1) / a
        theta2 = inertia * w1 / k2 - k1 / k2 * tau2
        return [t1 + tau2 - tf, theta1 + theta2 - theta]

    inertia, _ = fsolve(conditions, [4.0, 0.5 * tf], xtol=1e-13)
    return float(inertia - rod_inertia)


def test_feasible_continuation_reaches_the_bang_bang_maximum(tmp_path):
    res = runner.invoke(app, ["payload", _config(tmp_path), "--criterion", "feasible", "--feasible-search",
                              "continuation", "--no-compile", "--json"])
    assert res.exit_code == 0, res.output
    data = json.loads(res.stdout)
    assert data["search"] == "continuation" and data["status"] == "bound" and data["success"]
    m_star = _bang_bang_max_payload(20.0, 1.0, 1.0, 1.0, rod_inertia=3.0 / 3)  # 3 kg rod, L = 1 m
    assert 3.9 < m_star < 4.0  # 4 kg without the back-EMF term (u = ±20: theta = 20·tf²/(4·I))
    fold = data["branch_ends"][-1]
    assert fold["payload_kg"] == pytest.approx(m_star, rel=1e-3)
    assert m_star - 0.1 <= data["payload_max_kg"] <= m_star
    assert data["max_torque_ratio"] == pytest.approx(1.0, abs=1e-6)


def test_feasible_search_usage_errors(tmp_path):
    cfg = _config(tmp_path)
    res = runner.invoke(app, ["payload", cfg, "--feasible-search", "continuation"])
    assert res.exit_code == 1 and "--criterion feasible" in res.output
    res = runner.invoke(app, ["payload", cfg, "--criterion", "feasible", "--feasible-search", "continuation",
                              "--starts", "2"])
    assert res.exit_code == 1 and "one start" in res.output


def test_seed_is_refused_where_no_indirect_solve_uses_it(tmp_path):
    cfg = _config(tmp_path)
    res = runner.invoke(app, ["payload", cfg, "--criterion", "feasible", "--seed", "direct"])
    assert res.exit_code == 1 and "seed = direct: seeds the indirect solves" in res.output
    res = runner.invoke(app, ["payload", cfg, "--method", "direct", "--seed", "straight-line"])
    assert res.exit_code == 1 and "this search has none" in res.output
    res = runner.invoke(app, ["payload", cfg, "--criterion", "feasible", "--starts", "2", "--seed", "direct"])
    assert res.exit_code == 1 and "--starts 2 solves the feasible NLP" in res.output


def test_past_failures_is_refused_where_no_touch_bisection_runs(tmp_path):
    cfg = _config(tmp_path)
    res = runner.invoke(app, ["payload", cfg, "--criterion", "feasible", "--starts", "2", "--past-failures", "1"])
    assert res.exit_code == 1 and "--past-failures 1: a choice of the touch search" in res.output
    res = runner.invoke(app, ["payload", cfg, "--criterion", "feasible", "--starts", "2", "--damping-homotopy", "1e-4"])
    assert res.exit_code == 1 and "--damping-homotopy 0.0001: a choice of the touch search" in res.output
    res = runner.invoke(app, ["payload", cfg, "--search", "two-stage", "--past-failures", "1"])
    assert res.exit_code == 1 and "a choice of the touch bisection" in res.output
    res = runner.invoke(app, ["payload", cfg, "--past-failures", "-1"])
    assert res.exit_code == 1 and "past_failures = -1: must be a whole number in 0..10" in res.output
    assert "Traceback" not in res.output


def test_damping_homotopy_is_refused_where_it_cannot_apply(tmp_path):
    cfg = _config(tmp_path)  # a rigid link
    res = runner.invoke(app, ["payload", cfg, "--damping-homotopy", "1.2e-4"])
    assert res.exit_code == 1 and "the links have no flexural modes" in res.output
    res = runner.invoke(app, ["payload", cfg, "--criterion", "feasible", "--damping-homotopy", "1.2e-4"])
    assert res.exit_code == 1 and "a route of the touch search with the indirect method" in res.output
    res = runner.invoke(app, ["payload", cfg, "--damping-homotopy", "nan"])
    assert res.exit_code == 1 and "must be > 0 s" in res.output


def test_switch_at_fold_is_refused_where_it_cannot_start(tmp_path):
    cfg = _config(tmp_path)
    res = runner.invoke(app, ["payload", cfg, "--criterion", "feasible", "--starts", "2", "--switch-at-fold", "lighter"])
    assert res.exit_code == 1 and "--switch-at-fold lighter: a choice of the touch search" in res.output
    res = runner.invoke(app, ["payload", cfg, "--method", "direct", "--switch-at-fold", "heavier"])
    assert res.exit_code == 1 and "switch_at_fold = heavier: a start of the touch search with the indirect" in res.output
    res = runner.invoke(app, ["payload", cfg, "--switch-at-fold", "lighter", "--scan"])
    assert res.exit_code == 1 and "with scan = 8" in res.output
    res = runner.invoke(app, ["payload", cfg, "--criterion", "feasible", "--starts", "2", "--arclength-steps", "400"])
    assert res.exit_code == 1 and "--arclength-steps 400: a choice of the touch search" in res.output
    res = runner.invoke(app, ["payload", cfg, "--criterion", "feasible", "--arclength-budget", "900"])
    assert res.exit_code == 1 and "arclength_budget_s = 900.0: a limit of the touch search's continuation" in res.output
    res = runner.invoke(app, ["payload", cfg, "--arclength-steps", "0"])
    assert res.exit_code == 1 and "arclength_steps = 0: must be a whole number of steps >= 1" in res.output
    res = runner.invoke(app, ["payload", cfg, "--switch-at-fold", "sideways"])
    assert res.exit_code == 2 and "lighter" in res.output
    assert "Traceback" not in res.output
