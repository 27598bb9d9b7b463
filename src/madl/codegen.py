"""Compiled CasADi Functions, cached on disk.

``compiled(fn)`` generates C code for a CasADi Function, compiles it once with
``gcc -O1`` (higher levels took minutes on large expression graphs for little
gain) and loads it back with :func:`casadi.external`. The library is cached
under ``$MADL_CACHE_DIR`` (default ``~/.cache/madl``), keyed by a SHA-256 hash
of the generated source and the compiler flags, so a second run (or another
process) loads it in milliseconds.

The user is told once per process, on stderr, when a compile is under way and
when no C compiler was found (the uncompiled Function is used then). Set
``MADL_COMPILE=0`` to never compile.
"""

from __future__ import annotations

import hashlib
import os
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import casadi as ca

from madl.errors import MadlError

__all__ = ["compiled", "compile_source", "cache_dir", "compiler_available", "CompileStats", "compile_stats"]

FLAGS = ("-O1", "-fPIC", "-shared")


class CompileStats:
    """Counters of this process: compiles done, cache hits, seconds compiling."""

    def __init__(self) -> None:
        self.compiled = 0
        self.cache_hits = 0
        self.compile_time_s = 0.0
        self.told_compiling = False
        self.told_no_compiler = False


compile_stats = CompileStats()
_loaded: dict[str, ca.Function] = {}


def cache_dir() -> Path:
    """Directory of the compiled libraries."""
    return Path(os.environ.get("MADL_CACHE_DIR", Path.home() / ".cache" / "madl"))


def compiler_available() -> str | None:
    """Path of the C compiler, or None (also None when ``MADL_COMPILE=0``)."""
    if os.environ.get("MADL_COMPILE", "1") == "0":
        return None
    return shutil.which(os.environ.get("CC", "gcc"))


def _tell(message: str) -> None:
    print(f"madl: {message}", file=sys.stderr, flush=True)


def _no_compiler() -> None:
    if not compile_stats.told_no_compiler:
        compile_stats.told_no_compiler = True
        reason = "MADL_COMPILE=0" if os.environ.get("MADL_COMPILE") == "0" else "no C compiler (gcc) found"
        _tell(f"{reason}: running CasADi functions uncompiled (slower)")


def compile_source(name: str, source: bytes) -> Path | None:
    """Compile C ``source`` into a cached shared library; None when no compiler exists.

    The cache key is a hash of the source, the flags and CasADi's version.
    """
    cc = compiler_available()
    if cc is None:
        _no_compiler()
        return None
    key = hashlib.sha256(source + " ".join(FLAGS).encode() + ca.__version__.encode()).hexdigest()[:20]
    target = cache_dir() / f"{name}_{key}.so"
    if target.exists():
        compile_stats.cache_hits += 1
        return target
    target.parent.mkdir(parents=True, exist_ok=True)
    if not compile_stats.told_compiling:
        compile_stats.told_compiling = True
        _tell(f"compiling model functions with {Path(cc).name} -O1 (once; cached in {target.parent})")
    start = time.perf_counter()
    with tempfile.TemporaryDirectory() as tmp:
        source_path = Path(tmp) / f"{name}.c"
        source_path.write_bytes(source)
        partial = Path(tmp) / target.name
        proc = subprocess.run([cc, *FLAGS, str(source_path), "-o", str(partial), "-lm"], capture_output=True, text=True)
        if proc.returncode != 0:
            raise MadlError(f"compiling {name} failed ({cc}): {proc.stderr.strip()[:500]}")
        staged = target.with_suffix(f".{os.getpid()}.tmp")
        shutil.copyfile(partial, staged)
        os.replace(staged, target)  # atomic: a parallel process never loads half a library
    compile_stats.compiled += 1
    compile_stats.compile_time_s += time.perf_counter() - start
    return target


def compiled(fn: ca.Function) -> ca.Function:
    """``fn`` as a compiled external Function (or ``fn`` itself when no compiler exists).

    Parameters
    ----------
    fn
        Any CasADi Function (SX or MX) whose C code CasADi can generate.

    Returns
    -------
    casadi.Function
        Same inputs and outputs as ``fn``.
    """
    if compiler_available() is None:
        _no_compiler()
        return fn
    name = fn.name()
    with tempfile.TemporaryDirectory() as tmp:
        cg = ca.CodeGenerator(f"{name}.c", {"with_header": False})
        cg.add(fn)
        cg.generate(str(Path(tmp)) + os.sep)
        source = (Path(tmp) / f"{name}.c").read_bytes()
    memo = hashlib.sha256(source).hexdigest()
    if memo in _loaded:
        return _loaded[memo]
    target = compile_source(name, source)
    ext = ca.external(name, str(target))
    _loaded[memo] = ext
    return ext
