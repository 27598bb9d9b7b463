"""`madl animate`: a GIF of a saved trajectory whose frames show the robot moving."""

from __future__ import annotations

import json

import numpy as np
from PIL import Image
from typer.testing import CliRunner

from madl.cli.app import app
from tests.ocp.problems import link_dict

runner = CliRunner()


def test_animate_a_saved_flexible_trajectory(tmp_path):
    cfg = tmp_path / "link.json"
    cfg.write_text(json.dumps(link_dict(link_model="nonlinear", modes=1, EI=200.0, theta=1.2, tf=0.8, payload=0.5)))
    sol = tmp_path / "sol"
    res = runner.invoke(app, ["solve", str(cfg), "--no-bounds", "--no-compile", "--out", str(sol)])
    assert res.exit_code == 0, res.output
    res = runner.invoke(app, ["animate", str(sol), "--config", str(cfg), "--frames", "6", "--deflection-scale", "5"])
    assert res.exit_code == 0, res.output
    gif = sol / "animation.gif"
    with Image.open(gif) as im:
        assert im.n_frames == 6
        assert im.size[0] > 200 and im.size[1] > 150
        im.seek(0)
        first = np.asarray(im.convert("L"), dtype=float)
        im.seek(5)
        last = np.asarray(im.convert("L"), dtype=float)
    assert np.mean(np.abs(first - last)) > 0.5  # the link moved between the first and the last frame


def test_animate_refuses_a_model_of_another_size_and_mp4_without_ffmpeg(tmp_path, monkeypatch):
    cfg = tmp_path / "link.json"
    cfg.write_text(json.dumps(link_dict(link_model="nonlinear", modes=1, EI=200.0, tf=0.8)))
    sol = tmp_path / "sol"
    assert runner.invoke(app, ["solve", str(cfg), "--no-bounds", "--no-compile", "--out", str(sol)]).exit_code == 0
    other = tmp_path / "two.json"
    other.write_text(json.dumps(link_dict(link_model="nonlinear", modes=2, EI=200.0, tf=0.8)))
    res = runner.invoke(app, ["animate", str(sol), "--config", str(other), "--frames", "3"])
    assert res.exit_code == 1 and "states, the model has" in " ".join(res.stderr.split())
    import shutil

    monkeypatch.setattr(shutil, "which", lambda name: None)
    res = runner.invoke(app, ["animate", str(sol), "--config", str(cfg), "--format", "mp4", "--frames", "3"])
    assert res.exit_code == 1 and "needs ffmpeg" in " ".join(res.stderr.split())
