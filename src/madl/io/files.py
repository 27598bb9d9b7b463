"""Reading the text files a user hands to madl (configs, CSV tables, summary.json), safely.

Every path is checked with :func:`os.stat` before it is opened: only regular
files are read (a folder, a FIFO, a device such as ``/dev/zero`` or a socket is
refused by name, so nothing blocks or streams forever), at most ``limit``
bytes, and the bytes must be UTF-8 text (a byte-order mark is skipped). Each
problem raises the caller's error class with one line naming the path and what
is wrong with it, never an ``OSError`` or ``UnicodeDecodeError``.
"""

from __future__ import annotations

import errno
import os
import stat
from pathlib import Path

from madl.errors import MadlError

__all__ = ["read_text_file", "write_text_file", "check_file_target", "path_problem", "describe_size", "shorten"]

_KINDS = (
    (stat.S_ISDIR, "a folder"),
    (stat.S_ISFIFO, "a named pipe (FIFO)"),
    (stat.S_ISCHR, "a character device"),
    (stat.S_ISBLK, "a block device"),
    (stat.S_ISSOCK, "a socket"),
)


def shorten(text: str, limit: int = 160) -> str:
    """``text`` cut to ``limit`` characters (with ``…`` and the full length when cut), for messages."""
    text = str(text)
    return text if len(text) <= limit else f"{text[:limit]}… ({len(text)} characters)"


def describe_size(n: int) -> str:
    """``1536`` -> ``'1.5 KiB'``."""
    value = float(n)
    for unit in ("bytes", "KiB", "MiB", "GiB"):
        if value < 1024 or unit == "GiB":
            return f"{n} bytes" if unit == "bytes" else f"{value:.3g} {unit}"
        value /= 1024
    return f"{n} bytes"  # pragma: no cover - the loop always returns


def path_problem(exc: OSError) -> str:
    """What an ``OSError`` of opening or stat-ing a path means, in a few words."""
    if exc.errno == errno.ENOENT:
        return "no such file"
    if exc.errno == errno.ENAMETOOLONG:
        return "the path is too long for the file system (a name is at most 255 bytes)"
    if exc.errno in (errno.EACCES, errno.EPERM):
        return "not readable (permission denied)"
    if exc.errno == errno.ENOTDIR:
        return "a part of the path is a file, not a folder"
    if exc.errno == errno.ELOOP:
        return "too many levels of symbolic links"
    return exc.strerror or type(exc).__name__


def _kind(mode: int) -> str | None:
    for test, name in _KINDS:
        if test(mode):
            return name
    return None if stat.S_ISREG(mode) else "not a regular file"


def read_text_file(path: str | Path, what: str, limit: int, error: type[MadlError]) -> str:
    """The UTF-8 text of the regular file ``path``, at most ``limit`` bytes.

    Parameters
    ----------
    path
        The file.
    what
        What the file is, for messages (``"config"``, ``"torque table"``).
    limit
        Largest size read [bytes]; a larger file is refused.
    error
        The exception class raised (ConfigError, InputError), with one line
        ``<what> '<path>': <problem>``.
    """
    shown = f"{what} {shorten(repr(str(path)))}"
    if str(path) == "":
        raise error(f"{what} '': an empty path; give a file name")
    try:
        info = os.stat(path)
    except OSError as exc:
        raise error(f"{shown}: {path_problem(exc)}") from None
    except ValueError:  # a NUL character in the path
        raise error(f"{shown}: the path contains a NUL character") from None
    kind = _kind(info.st_mode)
    if kind is not None:
        raise error(f"{shown}: is {kind}, not a text file")
    if info.st_size > limit:
        raise error(f"{shown}: {describe_size(info.st_size)}; a {what} may be at most {describe_size(limit)}")
    try:
        # O_NONBLOCK: should the path have turned into a FIFO since the stat, opening it does not wait for a writer
        fd = os.open(path, os.O_RDONLY | getattr(os, "O_NONBLOCK", 0) | getattr(os, "O_CLOEXEC", 0))
    except OSError as exc:
        raise error(f"{shown}: {path_problem(exc)}") from None
    try:
        if _kind(os.fstat(fd).st_mode) is not None:
            raise error(f"{shown}: is not a regular file")
        chunks, size = [], 0
        while size <= limit:
            chunk = os.read(fd, min(1 << 20, limit + 1 - size))
            if not chunk:
                break
            chunks.append(chunk)
            size += len(chunk)
    except OSError as exc:
        raise error(f"{shown}: cannot read it ({path_problem(exc)})") from None
    finally:
        os.close(fd)
    data = b"".join(chunks)
    if len(data) > limit:
        raise error(f"{shown}: larger than {describe_size(limit)}, the most a {what} may be")
    return _decode(data, shown, error)


def _decode(data: bytes, shown: str, error: type[MadlError]) -> str:
    if data.startswith((b"\xff\xfe", b"\xfe\xff")):
        raise error(f"{shown}: is UTF-16 text; save it as UTF-8")
    nul = data.find(b"\x00")
    if nul >= 0:
        raise error(f"{shown}: is binary (a NUL byte at offset {nul}), not text")
    try:
        return data.decode("utf-8-sig")
    except UnicodeDecodeError as exc:
        line = data.count(b"\n", 0, exc.start) + 1
        column = exc.start - (data.rfind(b"\n", 0, exc.start) + 1) + 1
        raise error(f"{shown}: is not UTF-8 text (byte 0x{data[exc.start]:02x} at line {line}, column {column}); "
                    "save it as UTF-8") from None


def check_file_target(path: str | Path, *, force: bool, error: type[MadlError], suggestion: str = "NAME.toml") -> Path:
    """Check that a regular file may be written at ``path`` (new, or existing with ``force``), changing nothing.

    Refused, with one line: a folder (or a path ending in a separator), an
    existing file without ``force``, an existing FIFO or device (never
    opened: writing to a FIFO waits for a reader), a missing parent folder.
    """
    raw = str(path)
    path = Path(path)
    shown = shorten(raw)
    if raw == "":
        raise error("an empty file name")
    if os.path.isdir(path):
        raise error(f"{shown}: is a folder; give the file to write, e.g. {shorten(str(path / suggestion))}")
    if raw.endswith(("/", os.sep)):
        raise error(f"{shown}: ends with a '/'; give the file to write, e.g. {shorten(str(path / suggestion))}")
    try:
        info = os.lstat(path)
    except FileNotFoundError:
        info = None
    except OSError as exc:
        raise error(f"{shown}: {path_problem(exc)}") from None
    if info is not None:
        kind = None if os.path.isfile(path) else ("a broken symbolic link" if stat.S_ISLNK(info.st_mode) and
                                                   not os.path.exists(path) else _kind(os.stat(path).st_mode))
        if kind is not None:
            raise error(f"{shown}: exists and is {kind}; madl writes regular files only")
        if not force:
            raise error(f"{shown}: already exists (use --force to overwrite)")
    if not path.parent.is_dir():
        raise error(f"{shorten(str(path.parent))}: no such folder")
    if not os.access(path.parent, os.W_OK | os.X_OK):
        raise error(f"{shorten(str(path.parent))}: not writable (permission denied)")
    return path


def write_text_file(path: str | Path, text: str, *, force: bool, error: type[MadlError],
                    suggestion: str = "NAME.toml") -> Path:
    """Write ``text`` to the regular file ``path`` atomically, after :func:`check_file_target`."""
    path = check_file_target(path, force=force, error=error, suggestion=suggestion)
    tmp = path.parent / f".{path.name[:200]}.{os.getpid()}.tmp"
    try:
        tmp.write_text(text, encoding="utf-8")
        os.replace(tmp, path)
    except OSError as exc:
        tmp.unlink(missing_ok=True)
        raise error(f"{shorten(str(path))}: cannot write it ({path_problem(exc)})") from None
    return path
