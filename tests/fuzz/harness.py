"""Running one fuzz case through the real command line and checking the invariants of issue 15.

Every case must end

- without a traceback (in-process: no exception but SystemExit escapes the
  command; subprocess: no ``Traceback`` on stderr),
- with a documented exit code (docs/errors.md: 0, 1, 2; 130/143 only for signals),
- with strict JSON wherever madl printed or wrote JSON (no NaN/Infinity tokens),
- without flooding the terminal (at most ``MAX_ERROR_LINES`` lines of errors,
  none longer than ``MAX_LINE_CHARS``),
- within ``TIME_LIMIT_S`` seconds (``WORK_TIME_LIMIT_S`` for commands that solve or simulate) and
  ``MEMORY_LIMIT_MB`` of memory.
"""

from __future__ import annotations

import json
import os
import resource
import subprocess
import sys
import time
from dataclasses import dataclass
from pathlib import Path

from typer.testing import CliRunner

from madl.cli.app import app

__all__ = ["Outcome", "invoke", "invoke_subprocess", "check", "strict_json", "TIME_LIMIT_S", "WORK_TIME_LIMIT_S",
           "MEMORY_LIMIT_MB"]

TIME_LIMIT_S = 30.0  # a validation command (info, modes, examples, show) takes well under 1 s
WORK_TIME_LIMIT_S = 120.0  # solve, simulate: ~1-5 s, but the first solve of a new structure compiles it with gcc
# (a mutated paper-case3 took 36 s once, then 5 s from the cache)
WORK_COMMANDS = ("solve", "simulate", "payload", "compare", "run")
MEMORY_LIMIT_MB = 1024  # peak growth of the test process (in-process) or the child's address space / 4 (subprocess)
MAX_ERROR_LINES = 25  # the 20 problems madl prints at most, a count, and a few lines of context
MAX_LINE_CHARS = 1000  # values are echoed cut to ~60 characters, paths to ~160
DOCUMENTED_EXIT = {0, 1, 2}

_runner = CliRunner()


@dataclass
class Outcome:
    args: list[str]
    exit_code: int
    stdout: str
    stderr: str
    seconds: float
    memory_mb: float
    exception: BaseException | None = None


def _reject_constant(token: str):
    raise ValueError(f"non-strict JSON token {token}")


def strict_json(text: str):
    """Parse ``text`` as strict JSON (NaN, Infinity and -Infinity are refused)."""
    return json.loads(text, parse_constant=_reject_constant)


def _rss_mb() -> float:
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0


def invoke(args: list[str]) -> Outcome:
    """Run ``madl ARGS`` in this process (Typer's test runner); measure time and memory."""
    before = _rss_mb()
    start = time.perf_counter()
    res = _runner.invoke(app, [str(a) for a in args])
    seconds = time.perf_counter() - start
    return Outcome([str(a) for a in args], res.exit_code, res.stdout, res.stderr, seconds, _rss_mb() - before,
                   None if isinstance(res.exception, SystemExit) else res.exception)


def _limit_memory() -> None:  # in the child, before exec
    limit = 4 * MEMORY_LIMIT_MB << 20  # address space, which threads' arenas inflate well beyond the resident size
    resource.setrlimit(resource.RLIMIT_AS, (limit, limit))


def invoke_subprocess(args: list[str], cwd: Path | None = None) -> Outcome:
    """Run ``python -m madl ARGS`` in a child process with a time limit and an address-space limit."""
    env = {**os.environ, "COLUMNS": "200"}
    limit = WORK_TIME_LIMIT_S if args and str(args[0]) in WORK_COMMANDS else TIME_LIMIT_S
    start = time.perf_counter()
    try:
        proc = subprocess.run([sys.executable, "-m", "madl", *[str(a) for a in args]], capture_output=True, text=True,
                              timeout=limit, cwd=cwd, env=env, preexec_fn=_limit_memory)
    except subprocess.TimeoutExpired as exc:
        return Outcome([str(a) for a in args], -1, str(exc.stdout or ""), str(exc.stderr or ""), limit, 0.0, exc)
    seconds = time.perf_counter() - start
    return Outcome([str(a) for a in args], proc.returncode, proc.stdout, proc.stderr, seconds, 0.0)


def check(out: Outcome, allowed: set[int] = DOCUMENTED_EXIT, folders: tuple[Path, ...] = ()) -> Outcome:
    """Assert the invariants on ``out``; ``folders`` are --out folders whose JSON files must be strict too."""
    where = f"madl {' '.join(a[:80] for a in out.args)}"
    assert out.exception is None, f"{where}: raised {type(out.exception).__name__}: {out.exception}"
    assert "Traceback" not in out.stderr and "Traceback" not in out.stdout, f"{where}: traceback\n{out.stderr[-3000:]}"
    assert out.exit_code in allowed, f"{where}: exit {out.exit_code}, allowed {sorted(allowed)}\n{out.stderr[-2000:]}"
    limit = WORK_TIME_LIMIT_S if out.args and out.args[0] in WORK_COMMANDS else TIME_LIMIT_S
    assert out.seconds < limit, f"{where}: took {out.seconds:.1f} s (the bound: {limit:g} s)"
    assert out.memory_mb < MEMORY_LIMIT_MB, f"{where}: memory grew by {out.memory_mb:.0f} MB"
    errors = [line for line in out.stderr.splitlines() if line.strip()]
    if out.exit_code == 1:
        assert errors, f"{where}: exit 1 without saying why"
    if out.exit_code != 2:  # Typer's usage box may wrap a long value over lines of its own
        assert len(errors) <= MAX_ERROR_LINES, f"{where}: {len(errors)} lines on stderr"
    assert all(len(line) <= MAX_LINE_CHARS for line in errors), f"{where}: a stderr line of {max(map(len, errors))} chars"
    if "--json" in out.args and out.exit_code in (0, 1) and out.stdout.strip():
        strict_json(out.stdout)
    for folder in folders:
        if folder.is_dir():
            for path in folder.rglob("*.json"):
                strict_json(path.read_text(encoding="utf-8"))
            for path in folder.rglob(".madl-files"):
                strict_json(path.read_text(encoding="utf-8"))
    return out
