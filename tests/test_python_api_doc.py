"""docs/python-api.md runs as written: its code blocks, in order, as one script."""

from __future__ import annotations

import re
from pathlib import Path

import matplotlib

matplotlib.use("Agg")

DOC = Path(__file__).resolve().parents[1] / "docs" / "python-api.md"


def test_python_api_guide_runs():
    blocks = re.findall(r"```python\n(.*?)```", DOC.read_text(encoding="utf-8"), flags=re.S)
    assert len(blocks) >= 5
    namespace: dict = {}
    exec(compile("\n".join(blocks), str(DOC), "exec"), namespace)  # noqa: S102 - our own docs
    assert namespace["touch"].payload_max_kg > 5.0
    assert (namespace["folder"] / "torques.png").is_file()
