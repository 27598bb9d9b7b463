"""Issue 15 at the command line: --out checked first, strict JSON of failed solves, simulations that blow up,
the smaller crashes, and ``python -m madl``."""

from __future__ import annotations

import importlib
import json
import subprocess
import sys
import time

import numpy as np
import pytest
import yaml
from typer.testing import CliRunner

from madl.cli.app import app
from madl.io.outdir import MARKER, RECORD
from tests.fuzz.corpus import example_dict, toml_text
from tests.fuzz.harness import strict_json

runner = CliRunner()


def _forbid(monkeypatch, target: str):
    """Make ``target`` (module:function) fail if called: the command must stop before it."""
    module, name = target.split(":")

    def called(*args, **kwargs):
        raise AssertionError(f"{target} ran although --out was bad")

    monkeypatch.setattr(importlib.import_module(module), name, called)  # a module, even where a package's
    # attribute of the same name shadows it (madl.ocp.solve is also a function)


@pytest.mark.parametrize("command, heavy", [
    (["solve", "example:paper-case1", "--link-model", "rigid"], "madl.ocp.solve:solve"),
    (["payload", "example:paper-case1", "--link-model", "rigid"], "madl.payload.study:find_madl"),
    (["simulate", "example:paper-case1", "--link-model", "rigid", "--prescribed", "task"], "madl.sim.run:run_simulation"),
    (["run", "paper-case1", "--link-models", "rigid"], "madl.studies:compare_link_models"),
])
def test_a_bad_out_stops_every_writing_command_before_the_work(tmp_path, monkeypatch, command, heavy):
    _forbid(monkeypatch, heavy)
    (tmp_path / "afile").write_text("", encoding="utf-8")
    for target, message in ((tmp_path / "afile", "is a file; give a folder"),
                            (tmp_path / "afile" / "sub", "a part of the path is a file, not a folder"),
                            ("/dev/null", "is not a folder"), (tmp_path / ("x" * 300), "too long")):
        res = runner.invoke(app, [*command, "--out", str(target)])
        assert res.exit_code == 1, res.output
        assert message in res.stderr and "Traceback" not in res.output
    res = runner.invoke(app, [*command, "--out", ""])
    assert res.exit_code == 2 and "an empty path" in res.output


def test_a_foreign_folder_needs_force_and_a_madl_folder_is_reused_clean(tmp_path):
    mine = tmp_path / "mine"
    mine.mkdir()
    (mine / "notes.txt").write_text("x", encoding="utf-8")
    args = ["solve", "example:three-link-arm", "--link-model", "rigid"]
    res = runner.invoke(app, [*args, "--out", str(mine)])
    assert res.exit_code == 1 and "--force" in res.stderr
    out = tmp_path / "out"
    assert runner.invoke(app, [*args, "--out", str(out)]).exit_code == 0
    assert (out / "path.png").is_file() and not (out / MARKER).exists() and (out / RECORD).is_file()
    assert runner.invoke(app, [*args, "--out", str(out), "--figure-format", "svg"]).exit_code == 0
    assert not (out / "path.png").exists() and (out / "path.svg").is_file()  # no stale figure of the first run
    assert runner.invoke(app, [*args, "--out", str(mine), "--force"]).exit_code == 0
    assert (mine / "notes.txt").is_file() and (mine / "summary.json").is_file()


def test_show_refuses_an_incomplete_folder(tmp_path):
    out = tmp_path / "out"
    assert runner.invoke(app, ["solve", "example:three-link-arm", "--link-model", "rigid", "--out", str(out)]).exit_code == 0
    assert runner.invoke(app, ["show", str(out), "--no-figures"]).exit_code == 0
    (out / MARKER).write_text("madl solve was interrupted by SIGINT at 12:00\n", encoding="utf-8")
    res = runner.invoke(app, ["show", str(out), "--no-figures"])
    assert res.exit_code == 1
    assert "incomplete (madl solve was interrupted by SIGINT at 12:00)" in res.stderr


def test_a_failed_solve_prints_and_writes_strict_json(tmp_path):
    data = example_dict("paper-case1")
    data["task"]["tf"] = 1e-9
    path = tmp_path / "tf.toml"
    path.write_text(toml_text(data), encoding="utf-8")
    for method in ("indirect", "direct"):  # a coarse mesh: the failure comes in ~3 s, not after 76 s of IPOPT
        out = tmp_path / method
        res = runner.invoke(app, ["solve", str(path), "--link-model", "rigid", "--method", method, "--json",
                                  "--intervals", "4", "--out", str(out)])
        assert res.exit_code == 1
        summary = strict_json(res.stdout)
        assert summary["success"] is False and summary["status"] != "success"
        assert strict_json((out / "summary.json").read_text(encoding="utf-8"))["summary"]["status"] == summary["status"]
    assert summary["omega_max_path_rad_s"] is None  # the direct solve's non-finite value, as null


def test_non_finite_numbers_are_written_as_null():
    from madl.io.jsonio import dumps

    text = dumps({"cost": float("nan"), "terms": {"effort": np.inf}, "x": np.array([1.0, -np.inf]), "n": np.int64(2)})
    assert strict_json(text) == {"cost": None, "terms": {"effort": None}, "x": [1.0, None], "n": 2}


def test_show_on_a_truncated_or_gutted_summary_is_one_line(tmp_path):
    out = tmp_path / "out"
    assert runner.invoke(app, ["solve", "example:three-link-arm", "--link-model", "rigid", "--out", str(out)]).exit_code == 0
    path = out / "summary.json"
    text = path.read_text(encoding="utf-8")
    record = json.loads(text)
    del record["trajectory"]["x_names"]
    for broken in (text[: len(text) // 2], json.dumps(record), "[]", "\xff"):
        path.write_text(broken, encoding="utf-8")
        res = runner.invoke(app, ["show", str(out), "--no-figures"])
        assert res.exit_code == 1 and res.exception is None or isinstance(res.exception, SystemExit), broken[:20]
        assert len(res.stderr.strip().splitlines()) == 1 and str(path) in res.stderr


def test_examples_copy_to_a_folder_or_a_fifo_is_one_line(tmp_path):
    import os

    (tmp_path / "somedir").mkdir()
    os.mkfifo(tmp_path / "fifo.toml")
    for target in ("somedir", "somedir/", "fifo.toml", "nodir/"):
        res = runner.invoke(app, ["examples", "three-link-arm", "--copy", f"{tmp_path}/{target}", "--force"])
        assert res.exit_code == 1 and res.exception is None or isinstance(res.exception, SystemExit), target
        assert len(res.stderr.strip().splitlines()) == 1


def test_a_latin1_torque_header_is_one_line(tmp_path):
    table = tmp_path / "u.csv"
    table.write_bytes("t [s],tau_\xe9 [N*m],tau_2,tau_3\n0,0,0,0\n1,0,0,0\n".encode("latin-1"))
    res = runner.invoke(app, ["simulate", "example:three-link-arm", "--link-model", "rigid", "--torques", str(table),
                              "--out", str(tmp_path / "sim")])
    assert res.exit_code == 1
    assert res.stderr.strip() == (f"error: torque table {str(table)!r}: is not UTF-8 text (byte 0xe9 at line 1, "
                                  "column 11); save it as UTF-8")


def test_links_and_obstacles_beyond_floating_point_are_config_errors(tmp_path):
    data = example_dict("paper-case1")
    data["arm"]["links"][0]["length"] = 1e-300
    path = tmp_path / "short.toml"
    path.write_text(toml_text(data), encoding="utf-8")
    res = runner.invoke(app, ["info", str(path), "--link-model", "rigid"])
    assert res.exit_code == 1 and "arm.links[0]: length = 1e-300 m with mass = 3 kg is beyond floating point" in res.stderr
    data = example_dict("paper-case1")
    data["arm"]["links"][1]["length"] = 1e300
    path.write_text(toml_text(data), encoding="utf-8")
    res = runner.invoke(app, ["info", str(path), "--link-model", "rigid"])
    assert res.exit_code == 1 and "arm.links[0]: the load it carries at its tip" in res.stderr
    for modulus, area_moment, EI in ((1e200, 1e200, "inf"), (1e-200, 1e-200, "0")):  # each finite, E·I not
        data = example_dict("paper-case1")
        link = data["arm"]["links"][0]
        del link["EI"]
        link.update(E=modulus, I=area_moment)
        path.write_text(toml_text(data), encoding="utf-8")
        res = runner.invoke(app, ["info", str(path), "--link-model", "linear"])
        assert res.exit_code == 1 and f"arm.links[0]: EI = E·I = {EI} N·m² is beyond floating point" in res.stderr
    data = example_dict("paper-case3")
    data["obstacles"][0]["centre"] = [1e300, 1e300]
    path.write_text(toml_text(data), encoding="utf-8")
    res = runner.invoke(app, ["solve", str(path), "--link-model", "rigid"])
    assert res.exit_code == 1 and "obstacles[0].centre[0] = 1e+300 m: must be <= 1e+06" in res.stderr


def _torque_table(path, names, value, tf=2.0):
    t = np.linspace(0.0, tf, 11).tolist()
    rows = [",".join(["t [s]"] + [f"{n} [N*m]" for n in names])]
    rows += [",".join([repr(v)] + [repr(value * (-1) ** k) for k in range(len(names))]) for v in t]
    path.write_text("\n".join(rows) + "\n", encoding="utf-8")
    return path


def test_torques_in_the_wrong_unit_end_promptly_as_diverged(tmp_path):
    table = _torque_table(tmp_path / "big.csv", ["tau_1", "tau_2", "tau_3"], 1e6)
    start = time.perf_counter()
    res = runner.invoke(app, ["simulate", "example:three-link-arm", "--link-model", "rigid", "--torques", str(table),
                              "--out", str(tmp_path / "sim"), "--json"])
    assert time.perf_counter() - start < 20.0
    assert res.exit_code == 1
    assert strict_json(res.stdout)["status"] == "diverged"
    assert "diverged at t = " in res.stderr and "rad/s, past the bound of 10000 rad/s" in res.stderr


def test_a_linear_link_spun_past_its_first_frequency_ends_as_diverged(tmp_path):
    t = np.linspace(0.0, 3.0, 61).tolist()
    rows = ["t,theta_1,theta_2,theta_3"] + [f"{v!r},{15.0 * v * v!r},0.0,0.0" for v in t]  # 90 rad/s at 3 s
    table = tmp_path / "spin.csv"
    table.write_text("\n".join(rows) + "\n", encoding="utf-8")
    res = runner.invoke(app, ["simulate", "example:three-link-arm", "--link-model", "linear", "--prescribed",
                              str(table), "--out", str(tmp_path / "sim"), "--json"])
    assert res.exit_code == 1
    summary = strict_json(res.stdout)
    assert summary["status"] == "diverged" and max(summary["max_abs_tip_deflection_m"]) < 1.0
    assert "tip deflection reached" in res.stderr and "more than the link's length" in res.stderr


def test_python_m_madl_is_the_command_line():
    res = subprocess.run([sys.executable, "-m", "madl", "info", "example:three-link-arm", "--link-model", "rigid",
                          "--json"], capture_output=True, text=True, timeout=120)
    assert res.returncode == 0, res.stderr
    assert json.loads(res.stdout)["nq"] == 3
    res = subprocess.run([sys.executable, "-m", "madl", "info", "no-such-robot"], capture_output=True, text=True,
                         timeout=120)
    assert res.returncode == 1 and res.stderr.startswith("error: config 'no-such-robot': no such file")


def _cost_terms_add_up(config: str, method: str) -> None:
    res = runner.invoke(app, ["solve", config, "--link-model", "rigid", "--method", method, "--json"])
    assert res.exit_code == 0, res.stderr
    summary = strict_json(res.stdout)
    # rtol 1e-12: the terms and the cost are the same quadrature of the same points (round-off only), where the
    # trapezoid sum of the terms over the returned points differed by 5e-6 relative (issue 15, item 11)
    np.testing.assert_allclose(sum(summary["cost_terms"].values()), summary["cost"], rtol=1e-12, atol=0.0)


@pytest.mark.parametrize("method", ["indirect", "direct"])
def test_the_cost_terms_add_up_to_the_cost(method):
    _cost_terms_add_up("example:paper-case1", method)  # the case: pure minimum effort


@pytest.mark.slow
@pytest.mark.parametrize("method", ["indirect", "direct"])
def test_the_cost_terms_add_up_to_the_cost_with_state_weights(tmp_path, method):
    data = example_dict("three-link-arm")
    data["task"]["cost"] = {"preset": "min_effort", "Wp": 0.1, "Wv": 0.2}  # effort, position and rate terms
    path = tmp_path / "weighted.toml"
    path.write_text(toml_text(data), encoding="utf-8")
    _cost_terms_add_up(str(path), method)


# --- items 6, 7, 8 and 10 through the command line (the loader's own tests: tests/unit/test_config_files.py) ---

def _info_lines(tmp_path, name: str, text: str, seconds: float = 10.0) -> list[str]:
    path = tmp_path / name
    path.write_text(text, encoding="utf-8")
    start = time.perf_counter()
    res = runner.invoke(app, ["info", str(path), "--link-model", "rigid"])
    assert time.perf_counter() - start < seconds
    assert res.exit_code == 1 and (res.exception is None or isinstance(res.exception, SystemExit)), res.output
    assert "Traceback" not in res.output
    return [line.removeprefix("error: ") for line in res.stderr.splitlines()]


def test_markup_and_brackets_in_a_config_are_printed_literally(tmp_path):
    data = example_dict("paper-case1")
    data["arm"]["mode_basis"] = "[/x]"
    data["arm"]["a[b"] = "[bold]x[/]"
    lines = _info_lines(tmp_path, "markup.toml", toml_text(data))
    assert any(line.startswith('arm.mode_basis = "[/x]": must be one of') for line in lines), lines
    assert 'arm."a[b": unknown key; allowed here: links, mode_basis, basis_payload' in lines


def test_huge_bad_input_prints_twenty_problems_and_a_count(tmp_path):
    data = example_dict("paper-case1")
    data["actuators"]["stall_torque"] = ["x"] * 10_000
    data["task"]["tf"] = "y" * 500_000  # a config is at most 1 MiB; the loader's test tries 10 MB
    lines = _info_lines(tmp_path, "huge.toml", toml_text(data))
    assert len(lines) == 21 and lines[-1] == "… and 9981 more problems (fix these first)", lines[-1]
    assert max(map(len, lines)) < 300


def test_an_alias_bomb_is_refused_in_a_second(tmp_path):
    bomb = ['a0: &a0 ["x", "x", "x", "x", "x", "x", "x", "x", "x"]']
    bomb += [f"a{k}: &a{k} [" + ", ".join([f"*a{k - 1}"] * 9) + "]" for k in range(1, 10)]
    text = "\n".join(bomb) + "\n" + yaml.safe_dump(example_dict("paper-case1"), sort_keys=False).replace(
        "  tf: 1.9", "  tf: *a9", 1)
    assert "tf: *a9" in text and len(text) < 5000
    lines = _info_lines(tmp_path, "bomb.yaml", text, seconds=5.0)
    assert len(lines) == 1 and "more than 100000 values, counting each use of a YAML alias" in lines[0]


@pytest.mark.parametrize("name, text, line", [
    ("robot.yaml", "tf: 1:30", 'task.tf = "1:30" s: must be a number (a string here: write the number without '
                               'quotes)'),
    ("robot.yaml", "tf: 0x10", 'task.tf = "0x10" s: must be a number (a string here: write the number without '
                               'quotes)'),
    ("robot.yaml", 'tf: "0.1"', 'task.tf = "0.1" s: must be a number (a string here: write the number without '
                                'quotes)'),
    ("robot.yaml", "tf: true", "task.tf = true s: must be a number (true/false here)"),
    ("robot.yaml", "tf: 1.9\n  tf: 2.5", "duplicate key 'tf' (line "),
    ("robot.json", '"tf": 1.9, "tf": 2.5', 'duplicate key "tf" in one object (a value may be given once)'),
])
def test_numbers_must_be_numbers_and_keys_given_once(tmp_path, name, text, line):
    data = example_dict("paper-case1")
    if name.endswith(".json"):
        config = json.dumps(data).replace('"tf": 1.9', text, 1)
    else:
        config = yaml.safe_dump(data, sort_keys=False).replace("  tf: 1.9", "  " + text, 1)
    assert text in config
    lines = _info_lines(tmp_path, name, config)
    assert len(lines) == 1 and line in lines[0], lines


def test_modes_true_is_not_one_mode(tmp_path):
    data = example_dict("paper-case1")
    data["arm"]["links"][0]["modes"] = True
    assert _info_lines(tmp_path, "modes.toml", toml_text(data)) == [
        "arm.links[0].modes = true: must be a whole number (true/false here)"]


def test_an_unreadable_config_is_one_line(tmp_path, monkeypatch):
    import os

    path = tmp_path / "robot.toml"
    path.write_text(toml_text(example_dict("three-link-arm")), encoding="utf-8")
    real_open = os.open

    def refuse(file, *args, **kwargs):  # the tests run as root, who reads anything: simulate a mode-000 file
        if os.fspath(file) == str(path):
            raise PermissionError(13, "Permission denied", str(path))
        return real_open(file, *args, **kwargs)

    monkeypatch.setattr(os, "open", refuse)
    res = runner.invoke(app, ["info", str(path)])
    assert res.exit_code == 1 and res.stderr == f"error: config {str(path)!r}: not readable (permission denied)\n"


def test_a_read_only_out_folder_is_refused_before_the_solve(tmp_path, monkeypatch):
    import os

    _forbid(monkeypatch, "madl.ocp.solve:solve")
    folder = tmp_path / "ro"
    folder.mkdir()
    real_access = os.access
    monkeypatch.setattr(os, "access", lambda p, mode, **kw: False if os.fspath(p) == str(folder) else
                        real_access(p, mode, **kw))  # root may write anywhere: simulate a read-only folder
    res = runner.invoke(app, ["solve", "example:paper-case1", "--link-model", "rigid", "--out", str(folder / "new")])
    assert res.exit_code == 1 and "is not writable" in res.stderr and not (folder / "new").exists()


def test_a_table_with_an_over_long_column_name_is_one_short_line(tmp_path):
    table = tmp_path / "u.csv"
    table.write_text("t [s]," + "x" * 3000 + ",tau_l,tau_1,tau_2\n0,0,0,0,0\n1,0,0,0,0\n", encoding="utf-8")
    res = runner.invoke(app, ["simulate", "example:paper-case1", "--link-model", "rigid", "--torques", str(table),
                              "--out", str(tmp_path / "sim")])
    assert res.exit_code == 1 and len(res.stderr.splitlines()) == 1 and len(res.stderr) < 300, res.stderr[:400]
    assert "unknown xxxxxxxx" in res.stderr and "… (3000 characters)" in res.stderr
