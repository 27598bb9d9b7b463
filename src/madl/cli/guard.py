"""The command line's entry point and its result folders: Ctrl-C, SIGTERM and ``--out`` in one place.

:func:`main` (the ``madl`` script and ``python -m madl``) runs the command in
a worker thread; the main thread only waits, so a SIGINT (Ctrl-C) or SIGTERM
is handled within a fraction of a second whatever the command is doing — also
while native solver code runs (CasADi and IPOPT release the GIL), and during
the imports. It then marks every result folder still being written as
incomplete, prints one line and exits 130 (SIGINT) or 143 (SIGTERM), the
shell's 128 + signal number. Nothing is cleaned up beyond that: the folder
keeps its ``INCOMPLETE`` marker (:mod:`madl.io.outdir`).

This module imports nothing heavy, so that the handlers are in place before
NumPy, CasADi and the commands are loaded.
"""

from __future__ import annotations

import os
import signal
import sys
import threading
import time

__all__ = ["main", "open_out", "close_out", "abandon_open", "EXIT_CODES", "WAIT_S"]

EXIT_CODES = {signal.SIGINT: 130, signal.SIGTERM: 143}  # 128 + the signal's number, as a shell reports it
WAIT_S = 0.1  # how often the main thread looks up from waiting (a signal interrupts the wait at once anyway)

_open: list = []  # ResultFolders claimed by the running command and not yet complete
# held while --out is claimed and entered in _open: a signal handler waits for it, so that a folder the claim has
# marked is always one it names (CI once caught the signal between the two)
_claim_lock = threading.Lock()
CLAIM_WAIT_S = 2.0  # how long the handler waits for a claim under way (it only checks, cleans and marks a folder)
_stopping: list[int] = []


class _Stop(BaseException):
    """Raised in the main thread by the signal handler (a BaseException: no ``except Exception`` swallows it)."""

    def __init__(self, signum: int):
        super().__init__(signum)
        self.signum = signum


def _on_signal(signum, frame) -> None:
    if _stopping:  # a second Ctrl-C while the first is handled: the first one's exit is under way
        return
    _stopping.append(signum)
    raise _Stop(signum)


def open_out(out_dir, command: str, force: bool = False):
    """Claim ``--out`` before the work (checked, created, cleaned, marked INCOMPLETE); None when not given.

    Raises :class:`madl.io.outdir.OutputFolderError` (exit 1 through ``fail``) when it cannot be used.
    """
    if out_dir is None:
        return None
    from madl.io.outdir import claim_folder

    with _claim_lock:
        folder = claim_folder(out_dir, command, force=force)
        _open.append(folder)
    return folder


def close_out(folder) -> None:
    """The command has written everything (summary.json last): the folder is complete."""
    if folder is None:
        return
    folder.complete()
    if folder in _open:
        _open.remove(folder)


def abandon_open(reason: str) -> None:
    """The command stopped with an error: folders it wrote nothing into are rolled back, the others say why."""
    while _open:
        _open.pop().abandon(reason)


def _stop_live_displays() -> None:
    common = sys.modules.get("madl.cli.common")
    console = getattr(common, "err", None)
    for live in list(getattr(console, "_live_stack", [])):
        try:
            live.stop()  # a transient spinner erases itself, and the cursor comes back
        except Exception:  # noqa: BLE001 - the process is about to exit; a display problem must not hide the signal
            pass


def _interrupted(signum: int) -> None:
    """Mark the open folders, say so in one line, and leave at once (the worker thread is not waited for)."""
    name = signal.Signals(signum).name
    _claim_lock.acquire(timeout=CLAIM_WAIT_S)  # a claim under way ends first (never released: the process ends)
    _stop_live_displays()
    folders = []
    outdir = sys.modules.get("madl.io.outdir")
    when = time.strftime("%Y-%m-%d %H:%M:%S")
    for folder in list(_open):
        try:
            outdir._write_marker(folder.path, f"madl {folder.command} was interrupted by {name} at {when}")
        except OSError:
            pass  # its marker from the start stays
        folders.append(str(folder.path))
    where = f"; {', '.join(folders)} {'is' if len(folders) == 1 else 'are'} incomplete (marked INCOMPLETE)" \
        if folders else ""
    try:
        sys.stdout.flush()
    except (OSError, ValueError):
        pass
    try:
        sys.stderr.write(f"madl: interrupted by {name}{where}\n")
        sys.stderr.flush()
    except (OSError, ValueError):
        pass
    os._exit(EXIT_CODES[signum])


def _run_app(box: dict) -> None:
    try:
        from madl.cli.app import app

        app(prog_name="madl")
    except SystemExit as exc:  # Typer's standalone mode ends every command with SystemExit
        box["exit"] = exc.code
    except OSError as exc:  # the disk filled up, a folder vanished: one line, not a traceback
        box["os_error"] = exc
    except MemoryError:
        box["memory"] = True
    except BaseException as exc:  # a bug: re-raised in the main thread, with its traceback
        box["error"] = exc


def main() -> None:
    """Console-script entry point (``madl`` and ``python -m madl``)."""
    box: dict = {}
    try:
        for sig in EXIT_CODES:
            signal.signal(sig, _on_signal)
        worker = threading.Thread(target=_run_app, args=(box,), name="madl-command", daemon=True)
        worker.start()
        while worker.is_alive():
            worker.join(WAIT_S)
        for sig in EXIT_CODES:  # from here a signal ends the process the default way, without Python
            signal.signal(sig, signal.SIG_DFL)
    except _Stop as stop:
        _interrupted(stop.signum)
    if "error" in box:
        raise box["error"]
    if "os_error" in box or "memory" in box:
        exc = box.get("os_error")
        text = "out of memory" if exc is None else (
            f"{exc.filename}: {exc.strerror}" if exc.filename else (exc.strerror or str(exc)))
        sys.stderr.write(f"error: {text}\n")
        abandon_open(text)
        sys.exit(1)
    sys.exit(box.get("exit", 0))
