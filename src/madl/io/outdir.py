"""Result folders a command writes into (``--out``): checked and claimed before the work, marked until done.

The rule for ``--out DIR``:

- DIR is checked before anything is solved: it must be a folder (or not
  exist yet: it is created, with its parents) that madl can write into.
  A file, a device such as /dev/null, a path through a file, an over-long
  name or a folder without write permission is refused with one line.
- An empty folder is used as it is.
- A folder madl wrote before (it holds madl's record, ``.madl-files``) is
  reused: every file that record lists (and every file of an interrupted run
  that was not there before it) is removed first, so no stale figure or
  table of an earlier run stays beside the new ones. Files you added are kept.
- Any other non-empty folder is refused unless ``force`` (``--force``): madl
  then writes into it, replacing the files of the names it writes and keeping
  the others.

While a command works, the folder holds ``INCOMPLETE`` (a short text saying
which command started when). It is removed only after ``summary.json`` (always
written last, atomically) and the record are written, so a folder is either
complete or visibly incomplete: interrupted, stopped by an error after it
started writing, or still being written. ``madl show`` refuses a folder with
``INCOMPLETE``.
"""

from __future__ import annotations

import datetime
import errno
import json
import os
from dataclasses import dataclass, field
from pathlib import Path

from madl.errors import MadlError
from madl.io.files import path_problem, shorten

__all__ = ["OutputFolderError", "ResultFolder", "claim_folder", "RECORD", "MARKER", "is_incomplete", "marker_text"]

RECORD = ".madl-files"  # what madl wrote into the folder (JSON), so that a rerun removes exactly that
MARKER = "INCOMPLETE"


class OutputFolderError(MadlError):
    """An ``--out`` folder cannot be used (one line: the path and why)."""


def _rel_files(root: Path) -> dict[str, tuple[int, int]]:
    """Every file below ``root`` (relative POSIX paths, not following links) -> (mtime_ns, size)."""
    out: dict[str, tuple[int, int]] = {}
    for dirpath, dirnames, filenames in os.walk(root, followlinks=False):
        for name in filenames + [d for d in dirnames if os.path.islink(os.path.join(dirpath, d))]:
            full = os.path.join(dirpath, name)
            try:
                st = os.lstat(full)
            except OSError:
                continue
            out[os.path.relpath(full, root).replace(os.sep, "/")] = (st.st_mtime_ns, st.st_size)
    return out


def _inside(root: Path, rel: str) -> Path | None:
    """``root / rel`` if ``rel`` is a plain relative path that stays inside ``root``, else None."""
    if not isinstance(rel, str) or not rel or rel.startswith("/") or "\x00" in rel:
        return None
    parts = rel.split("/")
    if any(p in ("", ".", "..") for p in parts):
        return None
    return root.joinpath(*parts)


def marker_text(folder: Path) -> str | None:
    """The first line of the folder's ``INCOMPLETE`` marker, or None when the folder has none."""
    path = Path(folder) / MARKER
    if not os.path.lexists(path):
        return None
    try:
        with open(path, encoding="utf-8", errors="replace") as fh:
            return fh.read(4096).strip().splitlines()[0] if path.is_file() else "INCOMPLETE"
    except (OSError, IndexError):
        return "INCOMPLETE"


def is_incomplete(folder: Path) -> bool:
    """True when ``folder`` holds the INCOMPLETE marker."""
    return os.path.lexists(Path(folder) / MARKER)


def _read_record(folder: Path) -> dict | None:
    path = folder / RECORD
    if not path.is_file() or path.stat().st_size > (16 << 20):
        return None
    try:
        record = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, json.JSONDecodeError, RecursionError):
        return None
    if not isinstance(record, dict) or record.get("madl") != "result folder":
        return None
    return record


def _check_path(folder: str | Path) -> None:
    """Refuse what cannot become a folder madl writes into, without changing anything."""
    text = str(folder)
    if text.strip() == "":
        raise OutputFolderError("--out '': an empty path; give a folder, e.g. --out results/run1")
    if "\x00" in text:
        raise OutputFolderError(f"--out {shorten(repr(text))}: the path contains a NUL character")
    probe = Path(os.path.abspath(text))
    for part in [probe, *probe.parents]:
        try:
            os.stat(part)
        except FileNotFoundError:
            continue
        except OSError as exc:
            raise OutputFolderError(f"--out {shorten(text)}: {path_problem(exc)}") from None
        if not os.path.isdir(part):
            what = "is" if part == probe else f"goes through {shorten(str(part))}, which is"
            kind = "a file" if os.path.isfile(part) else "not a folder (a device, pipe or socket)"
            raise OutputFolderError(f"--out {shorten(text)}: {what} {kind}; give a folder")
        if not os.access(part, os.W_OK | os.X_OK):
            raise OutputFolderError(f"--out {shorten(text)}: {shorten(str(part))} is not writable (permission denied)")
        break


@dataclass
class ResultFolder:
    """A claimed ``--out`` folder: INCOMPLETE until :meth:`complete` is called."""

    path: Path
    command: str
    created: bool
    kept: dict[str, tuple[int, int]] = field(default_factory=dict)
    done: bool = False

    def written(self) -> list[str]:
        """Files below the folder that madl wrote since it was claimed (new, or changed files of the kept ones)."""
        now = _rel_files(self.path)
        return sorted(rel for rel, stamp in now.items()
                      if rel not in (RECORD, MARKER) and (rel not in self.kept or self.kept[rel] != stamp))

    def complete(self) -> None:
        """The results are all written: record them, then remove INCOMPLETE (the folder is complete)."""
        written = self.written()
        _write_json_atomic(self.path / RECORD, {"madl": "result folder", "command": self.command,
                                                "complete": True, "written": written,
                                                "kept": sorted(self.kept)})
        os.unlink(self.path / MARKER)
        self.done = True

    def abandon(self, reason: str) -> None:
        """The command stopped before finishing: roll back if it wrote nothing, else say why in INCOMPLETE."""
        if self.done:
            return
        try:
            if not self.written():
                if self.created:
                    for name in (MARKER, RECORD):
                        (self.path / name).unlink(missing_ok=True)
                    self.path.rmdir()  # only if empty: files the user put there meanwhile stay
                else:  # a folder that was there: it stays madl's (its record), so a rerun needs no --force
                    self.complete()
                self.done = True
                return
            _write_marker(self.path, f"{self.command} stopped: {reason}")
        except OSError:
            pass  # the folder keeps its INCOMPLETE marker as it is


def _write_json_atomic(path: Path, data: dict) -> None:
    from madl.io.jsonio import write_json

    write_json(path, data)


def _write_marker(folder: Path, first_line: str) -> None:
    text = (f"{first_line}\n"
            "The files in this folder are partial: summary.json is written last, and this file is removed only "
            "when everything is written.\nRun the command again to replace them (madl removes what it wrote "
            "here before).\n")
    tmp = folder / f".{MARKER}.tmp"
    tmp.write_text(text, encoding="utf-8")
    os.replace(tmp, folder / MARKER)


def _clean(folder: Path, record: dict) -> None:
    """Remove what madl wrote into ``folder`` before (as its record says), keep everything else."""
    kept = set(record.get("kept") or [])
    written = record.get("written")
    if record.get("complete") and isinstance(written, list):
        targets = [rel for rel in written if isinstance(rel, str)]
    else:  # an interrupted run: everything that was not there before it started
        targets = [rel for rel in _rel_files(folder) if rel not in kept]
    root = os.path.realpath(folder)
    emptied: set[Path] = set()
    for rel in targets:
        if rel in (RECORD, MARKER):
            continue
        path = _inside(folder, rel)
        if path is None:
            continue
        parent = os.path.realpath(path.parent)
        if parent != root and not parent.startswith(root + os.sep):  # never through a link out of the folder
            continue
        if path.is_symlink() or path.is_file():
            path.unlink()
            emptied.add(path.parent)
    # the sub-folders madl made (touch-rigid/, …) that are now empty, deepest first
    for parent in sorted(emptied, key=lambda p: -len(p.parts)):
        while parent != folder and parent.is_dir() and not parent.is_symlink() and not any(parent.iterdir()):
            parent.rmdir()
            parent = parent.parent


def claim_folder(folder: str | Path, command: str, *, force: bool = False) -> ResultFolder:
    """Check, create, clean and mark ``folder`` for the results of ``command`` (see the module's rule).

    Raises
    ------
    OutputFolderError
        The folder cannot be used, or is a non-empty folder madl did not write and ``force`` is False.
    """
    _check_path(folder)  # before Path(): Path("") is the current folder
    folder = Path(folder)
    text = shorten(str(folder))
    created = not os.path.lexists(folder)
    try:
        folder.mkdir(parents=True, exist_ok=True)
        entries = [name for name in os.listdir(folder)]
        record = _read_record(folder)
        if record is not None:
            _clean(folder, record)
        elif entries and not force:
            raise OutputFolderError(
                f"--out {text}: a folder that is not empty and was not written by madl ({len(entries)} "
                f"entr{'y' if len(entries) == 1 else 'ies'}, e.g. {shorten(sorted(entries)[0], 40)}); give an empty "
                "or new folder, or --force to write into it (files of the names madl writes are replaced)")
        kept = {rel: stamp for rel, stamp in _rel_files(folder).items() if rel not in (RECORD, MARKER)}
        started = datetime.datetime.now().astimezone().isoformat(timespec="seconds")
        _write_json_atomic(folder / RECORD, {"madl": "result folder", "command": command, "complete": False,
                                             "written": None, "kept": sorted(kept)})
        _write_marker(folder, f"madl {command} started {started} and has not finished")
    except OutputFolderError:
        raise
    except OSError as exc:
        if exc.errno in (errno.EACCES, errno.EPERM, errno.EROFS):
            raise OutputFolderError(f"--out {text}: not writable ({path_problem(exc)})") from None
        raise OutputFolderError(f"--out {text}: cannot be used ({path_problem(exc)})") from None
    return ResultFolder(folder, command, created, kept)
