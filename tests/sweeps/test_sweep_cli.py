"""madl sweep refuses bad input in one line, with a non-zero exit, before any solve or any file written."""

from __future__ import annotations

import time

import pytest
from typer.testing import CliRunner

from madl.cli.app import app

runner = CliRunner()


def _errors(res) -> list[str]:
    return [line for line in res.stderr.splitlines() if line.strip()]


@pytest.mark.parametrize("vary, match", [
    ("arm.linkz[*].EI=100,200", "arm.linkz is not in the config"),
    ("arm.links[7].EI=100", "arm.links has 2 entries (index 7)"),
    ("arm.links[*].EI=100,-200", "arm.links[0].EI = -200 N·m²: must be > 0"),
    ("task.tf=1.5:3:seven", "n = 'seven' must be a whole number"),
    ("task.tf", "must be PATH=VALUES"),
    ("base.wheel_radius=abc", "base.wheel_radius"),
])
def test_bad_vary_is_one_line_exit_2(tmp_path, vary, match):
    out = tmp_path / "sweep"
    res = runner.invoke(app, ["sweep", "paper-case1", "--vary", vary, "--link-models", "rigid", "--out", str(out)])
    assert res.exit_code == 2, res.output
    lines = _errors(res)
    assert len(lines) == 1 and match in lines[0], lines
    assert not out.exists()


@pytest.mark.parametrize("args, match", [
    (["--starts", "0", "--criterion", "feasible"], "--starts 0: must be a whole number in 1..64"),
    (["--starts", "3"], "only the feasible criterion has several starts"),
    (["--criterion", "fastest"], "--criterion 'fastest'"),
])
def test_bad_options_one_line_exit_2(tmp_path, args, match):
    out = tmp_path / "sweep"
    res = runner.invoke(app, ["sweep", "paper-case1", "--vary", "task.tf=1.9,2", "--link-models", "rigid",
                              "--out", str(out), *args])
    assert res.exit_code == 2, res.output
    lines = _errors(res)
    assert len(lines) == 1 and match in lines[0], lines
    assert not out.exists()


def test_payload_starts_0_is_one_line(tmp_path):
    res = runner.invoke(app, ["payload", "paper-case1", "--link-model", "rigid", "--criterion", "feasible",
                              "--starts", "0"])
    assert res.exit_code == 2 and len(_errors(res)) == 1 and "--starts 0" in res.stderr


def test_unreachable_scheduler_fails_within_seconds(tmp_path):
    out = tmp_path / "sweep"
    t0 = time.perf_counter()
    res = runner.invoke(app, ["sweep", "paper-case1", "--vary", "task.tf=1.9,2", "--link-models", "rigid",
                              "--out", str(out), "--scheduler", "tcp://127.0.0.1:9"])
    assert time.perf_counter() - t0 < 15.0
    assert res.exit_code == 1
    lines = _errors(res)
    assert len(lines) == 1 and "--scheduler tcp://127.0.0.1:9: no Dask scheduler answered" in lines[0], lines
    assert not out.exists()  # nothing solved, nothing written
