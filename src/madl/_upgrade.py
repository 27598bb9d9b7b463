"""The background ``-O2`` compile of :mod:`madl.codegen`: ``python _upgrade.py CC SOURCE TARGET NICE FLAGS...``.

Standard library only, and run by its path, so that a compile waiting for its turn is a small process that does not
import madl. It lowers its priority to NICE, takes the upgrade lock of TARGET's directory (the upgrades of one
cache run one after another), compiles SOURCE into TARGET unless another process has made it (or given up on it)
meanwhile, and removes SOURCE. A compile gcc refused leaves ``TARGET`` with the suffix ``.failed`` holding gcc's
message, so that :func:`madl.codegen.compile_source` does not start it again; one the system stopped (cc1 killed,
for memory) leaves nothing, and a later process tries again.
"""

from __future__ import annotations

import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

STALE_S = 86_400.0  # a pending source or partial library this old belongs to a compile that was killed
# gcc's words for a compile the system stopped (memory, disk), not refused: tried again by a later process
TRANSIENT = ("Killed signal", "No space left", "virtual memory exhausted", "out of memory")


def main(argv: list[str]) -> int:
    import fcntl  # (POSIX; madl.codegen imports this module for compile_library on any system)

    cc, source, target, nice, flags = argv[0], Path(argv[1]), Path(argv[2]), int(argv[3]), argv[4:]
    os.nice(nice)
    try:
        with open(target.parent / ".upgrade.lock", "w") as lock:
            fcntl.flock(lock, fcntl.LOCK_EX)
            _sweep(target.parent)
            if target.exists() or any(target.with_suffix(m).exists() for m in (".failed", ".mismatch")):
                return 0
            proc = compile_library(cc, flags, source, target)
            if proc.returncode != 0:
                if not any(why in proc.stderr for why in TRANSIENT):
                    target.with_suffix(".failed").write_text(proc.stderr[-2000:])
                return 1
            return 0
    finally:
        source.unlink(missing_ok=True)


def compile_library(cc: str, flags, source: Path, target: Path) -> subprocess.CompletedProcess:
    """``cc flags source -o target -lm``, the library put in place at once when it is whole (also the -O1 compile of
    :func:`madl.codegen.compile_source`): built beside ``target`` under a unique name, then renamed, so that a
    parallel process never loads half a library. Returns gcc's run; on failure ``target`` is untouched."""
    fd, partial = tempfile.mkstemp(suffix=".part", prefix=f"{target.stem}.", dir=target.parent)
    os.close(fd)
    proc = subprocess.run([cc, *flags, str(source), "-o", partial, "-lm"], capture_output=True, text=True)
    if proc.returncode != 0:
        os.unlink(partial)
        return proc
    os.chmod(partial, 0o644)
    os.replace(partial, target)
    return proc


def _sweep(cache: Path) -> None:
    """Remove what killed compiles left: pending sources and partial libraries older than STALE_S."""
    now = time.time()
    for path in [*cache.glob("upgrades/*.c"), *cache.glob("*.part")]:
        try:
            if now - path.stat().st_mtime > STALE_S:
                path.unlink()
        except OSError:
            pass


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
