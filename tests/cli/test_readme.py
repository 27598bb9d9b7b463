"""The README's Python example runs as written."""

from __future__ import annotations

import re
from pathlib import Path

README = Path(__file__).resolve().parents[2] / "README.md"


def test_readme_python_example_runs():
    text = README.read_text(encoding="utf-8")
    blocks = re.findall(r"```python\n(.*?)```", text, flags=re.S)
    assert blocks, "README has no python example"
    namespace: dict = {}
    exec(compile(blocks[0], "README.md", "exec"), namespace)  # noqa: S102 - our own docs
    assert namespace["res"].success
    assert abs(namespace["res"].energy_balance).max() < 1e-5


def test_quick_start_is_two_commands_and_ci_runs_the_test_command():
    text = README.read_text(encoding="utf-8")
    quick = re.search(r"## Quick start\n\n```bash\n(.*?)```", text, flags=re.S).group(1).strip().splitlines()
    assert len(quick) == 2
    test_cmd = quick[1].split("&&")[-1].strip()
    ci = (README.parent / ".ci" / "run").read_text(encoding="utf-8")
    assert test_cmd in ci


def test_readme_optimal_control_example_runs():
    text = README.read_text(encoding="utf-8")
    blocks = re.findall(r"```python\n(.*?)```", text, flags=re.S)
    assert len(blocks) >= 2, "README has no optimal-control example"
    namespace: dict = {}
    exec(compile(blocks[1], "README.md", "exec"), namespace)  # noqa: S102 - our own docs
    traj, spec = namespace["traj"], namespace["spec"]
    assert traj.success, traj.message
    assert traj.replay.h <= spec.epsilon
