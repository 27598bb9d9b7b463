"""Ctrl-C and SIGTERM at several moments of ``solve``, ``payload`` and ``run`` (issue 15, item 3).

Each case starts ``python -m madl COMMAND ... --out DIR`` (the real entry point
with its signal handling), waits for a moment of the command's life, sends the
signal and checks that the process

- exits 130 (SIGINT) or 143 (SIGTERM) within ``STOP_S`` seconds,
- prints one line on stderr and no traceback,
- leaves DIR complete (summary.json, no marker) or marked ``INCOMPLETE``, and
  then ``madl show DIR`` says it is incomplete.

The moments: *starting* (0.3 s in, still importing; no folder yet), *working*
(just after the folder was claimed: model build and solve, native code
included) and *writing* (as soon as the first result file appears: figures
being written). Rigid links keep every command short (a solve takes about 5 s
with the imports, a payload search 6 s, ``run paper-case1`` 16 s); the cases
that wait longest are marked slow.
"""

from __future__ import annotations

import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
from typer.testing import CliRunner

from madl.cli.app import app
from madl.io.outdir import MARKER, RECORD

STOP_S = 3.0  # from the signal to the exit; measured 0.01-0.05 s (the main thread only waits)
START_TIMEOUT_S = 120.0  # a moment that never comes (a first run compiles the rigid model: ~10 s)
EXIT = {signal.SIGINT: 130, signal.SIGTERM: 143}

SOLVE = ["solve", "example:paper-case1", "--link-model", "rigid"]
PAYLOAD = ["payload", "example:paper-case1", "--link-model", "rigid"]
RUN = ["run", "paper-case1", "--link-models", "rigid"]

runner = CliRunner()


def _result_files(folder: Path) -> list[Path]:
    if not folder.is_dir():
        return []
    # (not the marker's temporary file either: seen while the folder is claimed, it is no result; taken for one,
    # the signal came before the command had the folder, and CI failed on the message that did not name it)
    return [p for p in folder.rglob("*") if p.is_file() and p.name not in (MARKER, RECORD, f".{MARKER}.tmp")]


def _wait(proc: subprocess.Popen, ready) -> bool:
    """Poll until ``ready()``; False when the process ended first."""
    deadline = time.perf_counter() + START_TIMEOUT_S
    while not ready():
        if proc.poll() is not None:
            return False
        assert time.perf_counter() < deadline, "the moment to interrupt never came"
        time.sleep(0.01)
    return True


MOMENTS = {
    "starting": lambda proc, folder: (time.sleep(0.3), proc.poll() is None)[1],
    "working": lambda proc, folder: _wait(proc, lambda: (folder / MARKER).exists()) and (time.sleep(0.2) or True),
    "writing": lambda proc, folder: _wait(proc, lambda: bool(_result_files(folder))),
}


def _interrupt(tmp_path: Path, args: list[str], sig: signal.Signals, moment: str) -> None:
    folder = tmp_path / "out"
    command = args[0] if args[0] != "run" else f"run {args[1]}"
    proc = subprocess.Popen([sys.executable, "-m", "madl", *args, "--out", str(folder)], cwd=tmp_path,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        if moment in MOMENTS:
            reached = MOMENTS[moment](proc, folder)
        else:  # "1.5 s": that long after the start
            time.sleep(float(moment.split()[0]))
            reached = proc.poll() is None
        sent = time.perf_counter()
        if reached:
            proc.send_signal(sig)
        stdout, stderr = proc.communicate(timeout=START_TIMEOUT_S if not reached else STOP_S + 10.0)
        stopped = time.perf_counter() - sent
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.communicate()
    where = f"madl {' '.join(args)} at {moment} ({sig.name})"
    assert "Traceback" not in stderr and "Traceback" not in stdout, f"{where}: traceback\n{stderr}"
    if not reached or proc.returncode == 0:  # it ended before the signal came: then it must have ended well
        assert proc.returncode == 0 and moment not in ("starting", "working"), \
            f"{where}: ended {proc.returncode} before the signal\n{stderr}"
        assert (folder / "summary.json").is_file() and not (folder / MARKER).exists()
        return
    assert proc.returncode == EXIT[sig], f"{where}: exit {proc.returncode}\n{stderr}"
    assert stopped < STOP_S, f"{where}: stopped {stopped:.2f} s after the signal"
    lines = stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith(f"madl: interrupted by {sig.name}"), f"{where}: {lines}"
    if not folder.exists():
        assert moment not in ("working", "writing"), f"{where}: no folder although the command had claimed it"
        return
    if not (folder / MARKER).exists():  # the signal came after the folder was complete
        assert (folder / "summary.json").is_file(), f"{where}: neither complete nor marked"
        return
    assert f"{folder} is incomplete (marked INCOMPLETE)" in lines[0]
    marker = (folder / MARKER).read_text(encoding="utf-8")
    assert marker.startswith(f"madl {command} was interrupted by {sig.name} at "), marker
    res = runner.invoke(app, ["show", str(folder), "--no-figures"])
    assert res.exit_code == 1 and f"{folder}: incomplete (madl {command} was interrupted by {sig.name}" in res.stderr


DEFAULT_CASES = [  # one of each command and each moment, both signals; every other combination is in the slow set
    (SOLVE, "starting", signal.SIGINT),
    (SOLVE, "working", signal.SIGINT),
    (SOLVE, "writing", signal.SIGTERM),
    (PAYLOAD, "working", signal.SIGTERM),
    (RUN, "working", signal.SIGINT),
]


def _ids(cases):
    return [f"{args[0]}-{moment}-{sig.name}" for args, moment, sig in cases]


@pytest.mark.parametrize("args, moment, sig", DEFAULT_CASES, ids=_ids(DEFAULT_CASES))
def test_a_signal_stops_the_command_at_once_and_leaves_a_marked_folder(tmp_path, args, moment, sig):
    _interrupt(tmp_path, args, sig, moment)


SLOW_CASES = [(args, moment, sig) for args in (SOLVE, PAYLOAD, RUN) for moment in MOMENTS
              for sig in (signal.SIGINT, signal.SIGTERM) if (args, moment, sig) not in DEFAULT_CASES]


@pytest.mark.slow
@pytest.mark.parametrize("args, moment, sig", SLOW_CASES, ids=_ids(SLOW_CASES))
def test_every_command_moment_and_signal(tmp_path, args, moment, sig):
    _interrupt(tmp_path, args, sig, moment)


@pytest.mark.slow
@pytest.mark.parametrize("delay", [0.5, 1.0, 1.5, 2.0, 2.5, 3.0, 3.5, 4.0])
def test_solve_stops_whenever_ctrl_c_comes(tmp_path, delay):
    """Ctrl-C at fixed times through a whole solve (the issue saw it ignored in 4 of 5 tries)."""
    _interrupt(tmp_path, SOLVE, signal.SIGINT, f"{delay} s")


def test_a_signal_while_the_folder_is_being_claimed_names_it(tmp_path, monkeypatch, capsys):
    """A signal between the claim's marker and the folder's entry among the open ones waits for the claim, then
    names the folder and marks it as interrupted (the window CI once hit: the folder was marked, the message did not
    name it). The claim is held in that window by a stand-in for claim_folder."""
    import threading

    from madl.cli import guard
    from madl.io import outdir

    monkeypatch.setattr(guard, "_open", [])
    monkeypatch.setattr(guard, "_claim_lock", threading.Lock(), raising=False)  # the handler keeps it: a fresh one
    release = threading.Event()
    claim = outdir.claim_folder

    def slow_claim(*args, **kwargs):
        folder = claim(*args, **kwargs)  # marked INCOMPLETE
        release.wait(5.0)
        return folder

    monkeypatch.setattr(outdir, "claim_folder", slow_claim)

    def leave(code):
        raise SystemExit(code)

    monkeypatch.setattr(guard.os, "_exit", leave)
    folder = tmp_path / "out"
    worker = threading.Thread(target=guard.open_out, args=(str(folder), "solve"))
    worker.start()
    deadline = time.perf_counter() + 5.0
    while not (folder / MARKER).exists():
        assert time.perf_counter() < deadline
        time.sleep(0.01)
    handled = []

    def handler():
        try:
            guard._interrupted(signal.SIGTERM)
        except SystemExit as exc:
            handled.append(exc.code)

    signalled = threading.Thread(target=handler)
    signalled.start()
    time.sleep(0.2)
    release.set()
    worker.join(5.0)
    signalled.join(5.0)
    assert handled, "the handler did not finish"
    err = capsys.readouterr().err
    assert err.startswith("madl: interrupted by SIGTERM") and f"{folder} is incomplete (marked INCOMPLETE)" in err
    assert (folder / MARKER).read_text(encoding="utf-8").startswith("madl solve was interrupted by SIGTERM at ")
