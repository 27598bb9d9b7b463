"""docs/getting-started.md, executed: every ``bash`` block runs, in order, in one folder.

The files each step promises must exist and parse. The fast test makes the
guide's studies small: rigid links instead of the flexible ones (the copied
config's ``link_model`` and the ``--link-models`` lists), and 3 animation
frames. The slow test runs the guide verbatim (about 10 minutes):

    python -m pytest -q -m slow tests/cli/test_getting_started.py
"""

from __future__ import annotations

import json
import os
import re
import subprocess
import sys
from pathlib import Path

import pytest

from madl.config.load import load_config
from madl.io.timeseries import read_timeseries
from madl.io.trajectory import load_trajectory

GUIDE = Path(__file__).resolve().parents[2] / "docs" / "getting-started.md"


def _blocks() -> list[str]:
    return re.findall(r"```bash\n(.*?)```", GUIDE.read_text(encoding="utf-8"), flags=re.S)


def _fast(block: str) -> str:
    block = block.replace("--link-models rigid,nonlinear", "--link-models rigid")
    block = block.replace("touch-nonlinear", "touch-rigid").replace("--frames 30", "--frames 3")
    return block.replace("--copy my-arm.toml\n",
                         "--copy my-arm.toml\nsed -i 's/^link_model = \"nonlinear\"/link_model = \"rigid\"/' my-arm.toml\n")


def _run_guide(folder: Path, fast: bool) -> None:
    env = {**os.environ, "PATH": f"{Path(sys.executable).parent}{os.pathsep}{os.environ.get('PATH', '')}"}
    for block in _blocks():
        script = _fast(block) if fast else block
        done = subprocess.run(["bash", "-e", "-c", script], cwd=folder, env=env, capture_output=True, text=True)
        assert done.returncode == 0, f"{script}\n--- stdout\n{done.stdout[-3000:]}\n--- stderr\n{done.stderr[-3000:]}"


def _check_outputs(folder: Path, model: str) -> None:
    case1 = folder / "results" / "paper-case1"
    rows = {r["link_model"]: r for r in json.loads((case1 / "summary.json").read_text())["rows"]}
    assert rows[model]["success"] and rows[model]["touch_kg"] > 0
    table = read_timeseries(case1 / f"payload_attempts-touch-{model}.csv", missing=True)
    assert abs(table["payload"][table["allowed"] == 1.0].max() - rows[model]["touch_kg"]) < 1e-12
    for name in ("path.png", "angles.png", "torques.png") + (("path_panels.png", "deflection.png") if model != "rigid" else ()):
        assert (case1 / name).stat().st_size > 0, name
    traj = load_trajectory(case1 / f"touch-{model}")
    assert abs(traj.payload_kg - rows[model]["touch_kg"]) < 1e-12
    assert (case1 / f"touch-{model}" / "animation.gif").read_bytes()[:6] in (b"GIF89a", b"GIF87a")
    assert "provenance" in json.dumps(json.loads((case1 / f"touch-{model}" / "summary.json").read_text()))

    assert load_config(str(folder / "my-arm.toml")).obstacles  # the copied example, with the obstacle appended
    mine = load_trajectory(folder / "results" / "my-arm")
    assert mine.success and mine.link_model.value == model
    assert (folder / "results" / "my-arm" / "path.png").is_file()
    madl = json.loads((folder / "results" / "my-arm-madl" / "summary.json").read_text())["payload_study"]
    assert madl["success"] and madl["payload_max_kg"] > 1.0
    assert read_timeseries(folder / "results" / "my-arm-madl" / "payload_attempts.csv", missing=True)["payload"].size == madl["payloads_tried"]
    compare = json.loads((folder / "results" / "my-arm-compare" / "summary.json").read_text())
    assert all(r["success"] for r in compare["rows"])

    around = load_trajectory(folder / "results" / "my-arm-obstacle")
    assert around.success and around.clearance["min_clearance_m"] > 0
    hard = load_trajectory(folder / "results" / "my-arm-constraint")
    assert hard.success and hard.clearance["min_clearance_m"] >= 0.1 - 1e-4  # margin of the appended task
    assert hard.max_torque_ratio <= 1.0 + 1e-6  # the bounds were imposed too


def test_the_guide_runs_fast_with_rigid_links(tmp_path):
    _run_guide(tmp_path, fast=True)
    _check_outputs(tmp_path, "rigid")


@pytest.mark.slow
def test_the_guide_runs_verbatim(tmp_path):
    _run_guide(tmp_path, fast=False)
    _check_outputs(tmp_path, "nonlinear")
