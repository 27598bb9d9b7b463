"""Fuzzed bad input through the real command line: no traceback, documented exit codes, strict JSON, bounded.

The default run takes a fast subset (393 cases: the FAST counts below, the
special paths and the subprocess cases; under a minute on 2 cores); the full
corpus (the FULL counts, 3400 cases; well over ten minutes) is marked slow::

    python -m pytest -q -m slow tests/fuzz

Both are derandomised (the same cases every run). Most cases are validation
only (info, modes: the config is loaded and the model built); a few solve or
simulate the rigid model. Invariants: tests/fuzz/harness.py; what they
promise: docs/errors.md.
"""

from __future__ import annotations

import os
import tempfile
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from tests.fuzz.corpus import EXAMPLES, config_case, option_case, table_case, toml_text, example_dict
from tests.fuzz.harness import check, invoke, invoke_subprocess

FAST = {"configs": 250, "solved": 5, "simulated": 8, "tables": 20, "options": 80}
FULL = {"configs": 2000, "solved": 300, "simulated": 100, "tables": 400, "options": 600}


def _settings(n: int):
    return settings(max_examples=n, derandomize=True, deadline=None, database=None, print_blob=False,
                    suppress_health_check=list(HealthCheck))


DESCRIBE = [["info"], ["info", "--json"], ["modes", "--json"], ["info", "--link-model", "rigid", "--json"]]
SOLVE = ["solve", "--link-model", "rigid", "--json", "--intervals", "20"]
SIMULATE = ["simulate", "--link-model", "rigid", "--prescribed", "task", "--json"]


def _config_case(case, command: list[str]) -> None:
    suffix, raw, _ = case
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / f"robot{suffix}"
        path.write_bytes(raw)
        args = [command[0], str(path), *command[1:]]
        folders = ()
        if command[0] in ("simulate", "solve"):
            folders = (Path(tmp) / "out",)
            args += ["--out", str(folders[0])]
        check(invoke(args), {0, 1}, folders)


@given(config_case(), st.sampled_from(DESCRIBE))
@_settings(FAST["configs"])
def test_mutated_configs_described(case, command):
    _config_case(case, command)


@given(config_case(numeric=True, examples=("three-link-arm",)))
@_settings(FAST["solved"])
def test_mutated_configs_solved(case):
    """Rigid solves of the small three-link arm with mutated numbers (the full corpus: every example)."""
    _config_case(case, SOLVE)


@given(config_case(numeric=True))
@_settings(FAST["simulated"])
def test_mutated_configs_simulated(case):
    _config_case(case, SIMULATE)


@pytest.mark.slow
@given(config_case(), st.sampled_from(DESCRIBE))
@_settings(FULL["configs"])
def test_mutated_configs_described_full(case, command):
    _config_case(case, command)


@pytest.mark.slow
@given(config_case(numeric=True))
@_settings(FULL["solved"])
def test_mutated_configs_solved_full(case):
    _config_case(case, SOLVE)


@pytest.mark.slow
@given(config_case(numeric=True))
@_settings(FULL["simulated"])
def test_mutated_configs_simulated_full(case):
    _config_case(case, SIMULATE)


def _table_case(case) -> None:
    name, option, raw = case
    with tempfile.TemporaryDirectory() as tmp:
        table = Path(tmp) / "table.csv"
        table.write_bytes(raw)
        out = Path(tmp) / "sim"
        check(invoke(["simulate", name, "--link-model", "rigid", option, str(table), "--out", str(out),
                      "--json"]), {0, 1}, (out,))


@given(table_case())
@_settings(FAST["tables"])
def test_mutated_torque_tables(case):
    _table_case(case)


@pytest.mark.slow
@given(table_case())
@_settings(FULL["tables"])
def test_mutated_torque_tables_full(case):
    _table_case(case)


def _option_case(data) -> None:
    with tempfile.TemporaryDirectory() as tmp:
        (Path(tmp) / "afile").write_text("not a folder\n", encoding="utf-8")
        args, allowed = data.draw(option_case(Path(tmp)))
        check(invoke(args), allowed, (Path(tmp) / "out",))


@given(st.data())
@_settings(FAST["options"])
def test_odd_options(data):
    _option_case(data)


@pytest.mark.slow
@given(st.data())
@_settings(FULL["options"])
def test_odd_options_full(data):
    _option_case(data)


def _special_paths(tmp: Path) -> dict[str, str]:
    """Config arguments that are not readable text files, each by what it is."""
    (tmp / "paper-case1").mkdir()
    (tmp / "x.toml").mkdir()
    fifo = tmp / "fifo.toml"
    os.mkfifo(fifo)
    (tmp / "zero.toml").symlink_to("/dev/zero")
    (tmp / "null.toml").symlink_to("/dev/null")
    (tmp / "loop.toml").symlink_to(tmp / "loop.toml")
    (tmp / "dangling.toml").symlink_to(tmp / "nowhere.toml")
    (tmp / "empty.toml").write_bytes(b"")
    (tmp / "big.toml").write_bytes(b"# " + b"x" * (2 << 20) + b"\n")
    (tmp / "[").mkdir()  # "[/x].toml": the file x].toml in the folder [ (a path that reads as Rich markup)
    (tmp / "[/x].toml").write_text(toml_text(example_dict("three-link-arm")), encoding="utf-8")
    (tmp / "robot.txt").write_text("name = 'x'\n", encoding="utf-8")
    return {
        "shadowing folder": "paper-case1", "folder named x.toml": "x.toml", "current folder": ".", "empty": "",
        "FIFO": "fifo.toml", "link to /dev/zero": "zero.toml", "link to /dev/null": "null.toml",
        "symlink loop": "loop.toml", "dangling link": "dangling.toml", "empty file": "empty.toml",
        "2 MiB file": "big.toml", "markup in the name": "[/x].toml", "unknown suffix": "robot.txt",
        "300-character name": "a" * 300 + ".toml", "NUL-free missing file": "missing.toml",
        "unknown example": "four-link-arm", "example prefix": "example:paper-case1",
        "unknown example prefix": "example:[/x]", "device": "/dev/zero", "path through a file": "empty.toml/x.toml",
    }


def test_config_paths_that_are_not_text_files(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    for what, arg in _special_paths(tmp_path).items():
        out = check(invoke(["info", arg, "--link-model", "rigid"]), {0, 1})
        if what in ("example prefix", "markup in the name"):
            assert out.exit_code == 0, what
            continue
        assert out.exit_code == 1, what
        lines = [line for line in out.stderr.splitlines() if line.strip()]
        assert len(lines) <= 2, (what, lines)  # one line naming the path and the problem
    assert "example:paper-case1" in invoke(["info", "paper-case1"]).stderr  # how to reach the hidden example


SUBPROCESS_CASES = [
    ["info", "example:paper-case1", "--link-model", "rigid"],
    ["info", "fifo.toml"],
    ["info", "zero.toml"],
    ["info", ""],
    ["info", "paper-case1"],
    ["modes", "bad.yaml", "--json"],
    ["solve", "tf.toml", "--link-model", "rigid", "--json", "--intervals", "4", "--out", "failed"],
    ["solve", "example:paper-case1", "--link-model", "rigid", "--out", "afile"],
    ["simulate", "three-link-arm", "--link-model", "rigid", "--torques", "latin1.csv", "--out", "sim"],
    ["examples", "three-link-arm", "--copy", "fifo.toml", "--force"],
]


def test_subprocess_cases(tmp_path):
    """The same invariants through ``python -m madl`` (the entry point with its signal handling)."""
    _special_paths(tmp_path)
    data = example_dict("paper-case1")
    data["task"]["tf"] = 1e-9  # a solve that fails: its JSON must still be strict (no NaN, Infinity)
    (tmp_path / "tf.toml").write_text(toml_text(data), encoding="utf-8")
    (tmp_path / "bad.yaml").write_text("a: &a [1, 2]\nb: [*a, *a]\nname: 1:30\nname: 2\n", encoding="utf-8")
    (tmp_path / "afile").write_text("", encoding="utf-8")
    (tmp_path / "latin1.csv").write_bytes("t\xe9 [s],tau_1,tau_2,tau_3\n0,0,0,0\n1,0,0,0\n".encode("latin-1"))
    with ThreadPoolExecutor(max_workers=3) as pool:  # each child spends ~1.5 s importing: three at a time
        outcomes = list(pool.map(lambda args: invoke_subprocess(args, cwd=tmp_path), SUBPROCESS_CASES))
    for args, out in zip(SUBPROCESS_CASES, outcomes):
        check(out, {0, 1}, (tmp_path / "failed",))
        assert out.exit_code == (0 if args == SUBPROCESS_CASES[0] else 1), (args, out.stderr)
    summary = (tmp_path / "failed" / "summary.json").read_text(encoding="utf-8")
    assert "NaN" not in summary and "Infinity" not in summary


def test_the_corpus_covers_every_bundled_config():
    assert set(EXAMPLES) == {"paper-case1", "paper-case2", "paper-case3", "three-link-arm"}
    assert sum(FULL.values()) >= 500 and sum(FAST.values()) + len(SUBPROCESS_CASES) + 20 >= 300
