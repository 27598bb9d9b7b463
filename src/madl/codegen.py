"""Compiled CasADi Functions, cached on disk.

``compiled(fn)`` generates C code for a CasADi Function, compiles it once with
``gcc -O1`` (higher levels took minutes on large expression graphs for little
gain) and loads it back with :func:`casadi.external`. The library is cached
under ``$MADL_CACHE_DIR`` (default ``~/.cache/madl``), keyed by a SHA-256 hash
of the generated source and the compiler flags, so a second run (or another
process) loads it in milliseconds.

A large model function that a :class:`NativeFunction` calls (the TPBVP's, its
C at least ``UPGRADE_MIN_BYTES``) is then compiled again with ``UPGRADE``
(``-O2 -ffp-contract=off``) in the background: at the lowest CPU priority, in
a process of its own that outlives this one, one compile at a time per cache
directory (:func:`wait_for_upgrades`). Once that
library is in the cache it is the one loaded, and a :class:`NativeFunction`
that is already running switches to it at a call at least ``UPGRADE_POLL_S``
after it last looked, after checking on that call's inputs that both
libraries give the same outputs to the bit (else it stays, and marks the -O2
library so that no process uses it). gcc without ``-ffast-math`` and without
FMA contraction computes the same IEEE operations at both levels
(``tests/unit/test_codegen.py`` checks it on the one-mode TPBVP Jacobian);
only the time changes. The first solve waits for the quick ``-O1`` compile
only.

The user is told once per process, on stderr, when a compile is under way and
when no C compiler was found (the uncompiled Function is used then). Set
``MADL_COMPILE=0`` to never compile, and ``MADL_CFLAGS`` (e.g. ``"-O2"``) to compile with other optimisation
flags than ``-O1`` (:func:`optimisation_flags`; the cache keeps each set's libraries apart). With
``MADL_CFLAGS`` set, only those flags are used and nothing is compiled in the background.
"""

from __future__ import annotations

import ctypes
import hashlib
import os
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import casadi as ca
import numpy as np

from madl._upgrade import compile_library
from madl.errors import MadlError

__all__ = ["tell_uncompiled", "compiled", "compiled_with_derivatives", "compiled_with_jacobian", "native",
           "native_many", "NativeFunction",
           "compile_source", "cache_dir", "compiler_available", "optimisation_flags", "CompileStats", "compile_stats",
           "wait_for_upgrades"]

OPTIMISATION = ("-O1",)  # unless MADL_CFLAGS says otherwise (optimisation_flags)
BUILD = ("-fPIC", "-shared")  # a shared library, whatever the optimisation
# (the flags' text, optimisation then build, is part of a library's cache key: compile_source)
# Measured, the two-mode TPBVP Jacobian of paper case 1 (1.7 MB of C; `python benchmarks/bench_compile_flags.py
# --flags="-O1,-O1 -fgcse,-O2"`, 2026-12-22): -O1 -fgcse evaluates it 0.85-0.91 times as long as -O1 and compiles it
# 1.12 times as long, -O2 0.61-0.86 and 1.56-1.68; the outputs the same to the bit. At -O1 -fgcse the first compile
# of the two-mode model took 67 s against 58 s at -O1 (`bench_speed.py --only compile-2`, over the 60 s target),
# so -O1 is the first compile (what a first solve waits for), and -O2 the background one that replaces it
# (compile_source). On the whole damped two-mode touch search, -O2 took 0.83-0.89 of -O1's time, run in turn
# (`bench_speed.py --only touch-2-kv`, MADL_CFLAGS="-O2" against unset, 2026-12-24; docs/optimal-control.md, *Speed*)
# -ffp-contract=off: gcc fuses a·b + c into an FMA only from -O2 on (-fexpensive-optimizations), and only where the
# target has FMA (not baseline x86-64; aarch64 does); without it the two levels compute the same IEEE operations
UPGRADE = ("-O2", "-ffp-contract=off")
UPGRADE_NICE = 19  # the background compile's niceness: it takes only what the solves leave
# the C of a NativeFunction's model function at least this long is compiled again with UPGRADE: paper case 1's
# TPBVP Jacobian, 0.68 MB at one mode per link and 1.7 MB at two (its -O2 compile 40 s, 1.6 times -O1's). The
# rigid model's, 0.18 MB, solves in 0.16 s and stays at -O1, as do the many small models of the tests. The
# libraries CasADi loads (f with its Jacobian for CVODES, 3.2 MB at two modes: its -O2 compile took over 2 min of
# one core at 1.7 GB; f with its derivatives for IPOPT) are not upgraded: the replay is 8 % of a two-mode search
UPGRADE_MIN_BYTES = 300_000
THREADS = max(1, int(os.environ.get("MADL_THREADS", os.cpu_count() or 1)))  # for NativeFunction.columns
# a batch of points is split between threads when one thread would take longer than this (measured, paper case 1:
# the 1-mode TPBVP right-hand side, 5 ms a batch, is slower on two threads; the 2-mode one, 58 ms, 1.5x faster)
PARALLEL_BATCH_S = 0.01
UPGRADE_POLL_S = 2.0  # how often a running NativeFunction looks for its -O2 library
# beside an -O2 library that will not be used: its compile failed (gcc's message), or it gave other numbers
UPGRADE_MARKERS = (".failed", ".mismatch")


class CompileStats:
    """Counters of this process: compiles done, cache hits, seconds compiling."""

    def __init__(self) -> None:
        self.compiled = 0
        self.cache_hits = 0
        self.compile_time_s = 0.0
        self.told_compiling = False
        self.told_no_compiler = False


compile_stats = CompileStats()
# the background compiles this process started: the -O2 library's path -> its process
_upgrades: dict[Path, subprocess.Popen] = {}
# an -O1 library -> the -O2 library that will replace it (NativeFunction switches when it exists)
_upgrade_of: dict[Path, Path] = {}
_loaded: dict[str, ca.Function] = {}
# the same Function object asked again: no source to regenerate and hash (that alone took 1.4 s per replay of
# the one-mode model); the entry keeps the Function alive so that its id is not reused
_by_identity: dict[tuple, tuple[ca.Function, object]] = {}


def _remembered(kind: str, fn: ca.Function, build):
    key = (kind, id(fn))
    hit = _by_identity.get(key)
    if hit is not None and hit[0] is fn:
        return hit[1]
    result = build()
    if len(_by_identity) > 256:
        _by_identity.clear()
    _by_identity[key] = (fn, result)
    return result


def cache_dir() -> Path:
    """Directory of the compiled libraries."""
    return Path(os.environ.get("MADL_CACHE_DIR", Path.home() / ".cache" / "madl"))


def optimisation_flags() -> tuple[str, ...]:
    """The optimisation flags compiles use: ``$MADL_CFLAGS`` split at spaces, or ``-O1`` when it is unset or empty.

    Raises MadlError when a word of it is not a compiler option (does not start with '-').
    """
    value = os.environ.get("MADL_CFLAGS", "").strip()
    if not value:
        return OPTIMISATION
    words = tuple(value.split())
    bad = [w for w in words if not w.startswith("-")]
    if bad:
        raise MadlError(f"MADL_CFLAGS = {value!r}: {bad[0]!r} is not a compiler option; give gcc options that start "
                        f"with '-', e.g. MADL_CFLAGS=\"-O2\" (unset: -O1)")
    return words


def compiler_available() -> str | None:
    """Path of the C compiler, or None (also None when ``MADL_COMPILE=0``)."""
    if os.environ.get("MADL_COMPILE", "1") == "0":
        return None
    return shutil.which(os.environ.get("CC", "gcc"))


def _tell(message: str) -> None:
    print(f"madl: {message}", file=sys.stderr, flush=True)


def tell_uncompiled() -> None:
    """Say once per process that functions run uncompiled (and why)."""
    if not compile_stats.told_no_compiler:
        compile_stats.told_no_compiler = True
        reason = "MADL_COMPILE=0" if os.environ.get("MADL_COMPILE") == "0" else "no C compiler (gcc) found"
        _tell(f"{reason}: running CasADi functions uncompiled (slower)")


def compile_source(name: str, source: bytes, optimisation: tuple[str, ...] | None = None, *,
                   upgrade: bool = False) -> Path | None:
    """Compile C ``source`` into a cached shared library; None when no compiler exists.

    ``optimisation``: the flags of a small hand-written source (its compile is not announced, and it takes a
    fraction of a second); None: :func:`optimisation_flags`, the model functions'. ``upgrade``: a model
    function that a :class:`NativeFunction` will call, compiled again with UPGRADE in the background when its
    source is large (see the module's docstring); its -O2 library, once cached, is the one returned.
    The cache key is a hash of the source, the flags and CasADi's version.
    """
    cc = compiler_available()
    if cc is None:
        tell_uncompiled()
        return None
    announce = optimisation is None
    if upgrade and announce and not os.environ.get("MADL_CFLAGS", "").strip() and len(source) >= UPGRADE_MIN_BYTES:
        tuned = _library_path(name, source, (*UPGRADE, *BUILD))
    else:
        tuned = None
    if tuned is not None:
        if _upgrade_refused(tuned):
            tuned = None
        elif tuned.exists():
            compile_stats.cache_hits += 1
            return tuned
    optimisation = optimisation_flags() if optimisation is None else optimisation
    target = _library_path(name, source, (*optimisation, *BUILD))
    if tuned is not None:
        _upgrade_of[target] = tuned
    if target.exists():
        compile_stats.cache_hits += 1
        if tuned is not None:
            _upgrade_later(cc, source, tuned)
        return target
    flags = (*optimisation, *BUILD)
    target.parent.mkdir(parents=True, exist_ok=True)
    if announce and not compile_stats.told_compiling:
        compile_stats.told_compiling = True
        later = f", then {' '.join(UPGRADE)} in the background" if tuned is not None else ""
        _tell(f"compiling model functions with {Path(cc).name} {' '.join(optimisation)}{later} (once; cached in "
              f"{target.parent})")
    start = time.perf_counter()
    with tempfile.TemporaryDirectory() as tmp:
        source_path = Path(tmp) / f"{name}.c"
        source_path.write_bytes(source)
        proc = compile_library(cc, flags, source_path, target)
        if proc.returncode != 0:
            raise MadlError(f"compiling {name} failed ({cc}): {proc.stderr.strip()[:500]}")
    compile_stats.compiled += 1
    compile_stats.compile_time_s += time.perf_counter() - start
    if tuned is not None:
        _upgrade_later(cc, source, tuned)
    return target


def _library_path(name: str, source: bytes, flags: tuple[str, ...]) -> Path:
    """Where the library of ``source`` compiled with ``flags`` is cached (a hash of both and of CasADi's version)."""
    key = hashlib.sha256(source + " ".join(flags).encode() + ca.__version__.encode()).hexdigest()[:20]
    return cache_dir() / f"{name}_{key}.so"


def _upgrade_refused(target: Path) -> bool:
    """``target`` (an -O2 library) is not to be compiled or used: a marker of UPGRADE_MARKERS lies beside it."""
    return any(target.with_suffix(m).exists() for m in UPGRADE_MARKERS)


def _upgrade_later(cc: str, source: bytes, target: Path) -> None:
    """Compile ``source`` into ``target`` with UPGRADE in a background process (see the module's docstring).

    Started once per process and library. The process (:mod:`madl._upgrade`, run by its path: it needs only the
    standard library) takes the cache directory's upgrade lock first, so the upgrades of one cache run one after
    another, and one another process has made meanwhile is skipped. A compile that gcc refused leaves
    ``target.with_suffix(".failed")`` (its message) and is not tried again. Nothing here may fail the -O1
    library's caller: a cache that cannot take the source, or a process that cannot start, means no upgrade.
    """
    for path, proc in list(_upgrades.items()):  # reap the ended ones (no zombies while this process lives)
        if proc.pid_owner == os.getpid():
            proc.poll()
    if target in _upgrades or target.exists() or _upgrade_refused(target):
        return
    try:
        import fcntl  # noqa: F401  (POSIX: the lock the background process takes)
    except ImportError:
        return
    try:
        pending = target.parent / "upgrades"
        pending.mkdir(parents=True, exist_ok=True)
        fd, source_path = tempfile.mkstemp(suffix=".c", prefix=f"{target.stem}.", dir=pending)
        with os.fdopen(fd, "wb") as out:
            out.write(source)
        proc = subprocess.Popen(
            [sys.executable, str(Path(__file__).with_name("_upgrade.py")), cc, source_path, str(target),
             str(UPGRADE_NICE), *UPGRADE, *BUILD],
            stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, start_new_session=True)
    except OSError:
        return
    proc.pid_owner = os.getpid()  # a forked child inherits the dict, not the process: it does not wait for it
    _upgrades[target] = proc


def wait_for_upgrades(timeout_s: float | None = None) -> bool:
    """Wait until this process's background compiles have ended; True when all have, each with its library.

    False when ``timeout_s`` ran out first, or a compile ended without its library (its ``.failed`` says why)."""
    deadline = None if timeout_s is None else time.monotonic() + timeout_s
    for target, proc in list(_upgrades.items()):
        if getattr(proc, "pid_owner", None) != os.getpid():
            continue
        try:
            proc.wait(None if deadline is None else max(0.0, deadline - time.monotonic()))
        except subprocess.TimeoutExpired:
            return False
        if not target.exists():
            return False
    return True


def _source(fn: ca.Function, *more: ca.Function) -> bytes:
    with tempfile.TemporaryDirectory() as tmp:
        cg = ca.CodeGenerator(f"{fn.name()}.c", {"with_header": False})
        for g in (fn, *more):
            cg.add(g)
        cg.generate(str(Path(tmp)) + os.sep)
        return (Path(tmp) / f"{fn.name()}.c").read_bytes()


def compiled_with_derivatives(fn: ca.Function) -> ca.Function:
    """``fn`` compiled together with the derivatives an NLP solver asks for.

    The library holds ``fn``, its Jacobian, its reverse derivative and the
    Jacobian of that (CasADi's ``jac_<name>``, ``adj1_<name>``,
    ``jac_adj1_<name>`` naming, which :func:`casadi.external` picks up), and
    its forward derivative — enough for IPOPT's exact Hessian of a Lagrangian
    in which ``fn`` is mapped over any number of points. The library does not
    depend on that number, so one compile serves every mesh.
    """
    if compiler_available() is None:
        tell_uncompiled()
        return fn

    def build():
        source = _source(fn, fn.jacobian(), fn.reverse(1), fn.reverse(1).jacobian(), fn.forward(1))
        memo = "derivs:" + hashlib.sha256(source).hexdigest()
        if memo not in _loaded:
            _loaded[memo] = ca.external(fn.name(), str(compile_source(f"{fn.name()}_with_derivatives", source)))
        return _loaded[memo]

    return _remembered("derivatives", fn, build)


def compiled_with_jacobian(fn: ca.Function) -> ca.Function:
    """``fn`` compiled together with its Jacobian only: what an implicit integrator (CVODES) needs.

    Smaller than :func:`compiled_with_derivatives` (no Hessian), so it compiles much faster.
    """
    if compiler_available() is None:
        tell_uncompiled()
        return fn

    def build():
        source = _source(fn, fn.jacobian())
        memo = "jacobian:" + hashlib.sha256(source).hexdigest()
        if memo not in _loaded:
            _loaded[memo] = ca.external(fn.name(), str(compile_source(f"{fn.name()}_with_jacobian", source)))
        return _loaded[memo]

    return _remembered("jacobian", fn, build)


class NativeFunction:
    """A compiled CasADi Function called through ctypes with NumPy buffers.

    For many calls on single points (an ODE right-hand side inside solve_ivp),
    where CasADi's Python call costs tens of microseconds: this one costs a few.
    Inputs are dense vectors/matrices; outputs are returned as new dense arrays
    of the Function's output shapes.
    """

    def __init__(self, fn: ca.Function, library: Path, parallel: bool | None = None):
        self.name = fn.name()
        self._load(library)
        # the -O2 library that will replace this one (compile_source), looked for at most every UPGRADE_POLL_S
        self._upgrade = _upgrade_of.get(library)
        self._upgrade_check = time.monotonic()
        int_t = {4: ctypes.c_int32, 8: ctypes.c_int64}[self._lib[f"{self.name}_casadi_int_size"]()]
        sizes = [int_t() for _ in range(4)]
        work = getattr(self._lib, f"{self.name}_work")
        if work(*[ctypes.byref(v) for v in sizes]) != 0:
            raise MadlError(f"{self.name}: could not query the compiled function's work sizes")
        n_arg, n_res, n_iw, n_w = (int(v.value) for v in sizes)
        self._arg = (ctypes.c_void_p * max(n_arg, 1))()
        self._res = (ctypes.c_void_p * max(n_res, 1))()
        self._iw = np.zeros(max(n_iw, 1), dtype=np.int64 if int_t is ctypes.c_int64 else np.int32)
        self._w = np.zeros(max(n_w, 1))
        # threads pay off only when one evaluation takes much longer than the Python loop step
        self._heavy = parallel if parallel is not None else (fn.is_a("SXFunction") and fn.n_instructions() > 100_000)
        self._in_shapes = [fn.size_in(i) for i in range(fn.n_in())]
        self._out_shapes = [fn.size_out(i) for i in range(fn.n_out())]
        self._keep = []
        self._scratches: list = []
        self._point_s: float | None = None  # seconds per point of one thread, measured

    def _load(self, library: Path) -> None:
        """Call ``library``'s function from now on (the same source, so the same work sizes and outputs)."""
        lib = ctypes.CDLL(str(library))
        fn = getattr(lib, self.name)
        fn.restype = ctypes.c_int
        columns = getattr(lib, f"{self.name}_columns")
        columns.restype = ctypes.c_int
        ll = ctypes.c_longlong
        columns.argtypes = [ctypes.c_void_p, ctypes.c_void_p, ctypes.c_void_p, ctypes.c_void_p, ll, ll, ll, ll,
                            ctypes.c_void_p, ctypes.c_void_p, ctypes.c_void_p, ctypes.c_void_p]
        self._lib, self._fn, self._columns, self.library = lib, fn, columns, library

    def _upgrade_ready(self) -> bool:
        """The -O2 library is in the cache now (looked for at most every UPGRADE_POLL_S); one that will not be
        used ends the looking."""
        if self._upgrade is None:  # (every call asks: the per-point path must pay nothing once it is settled)
            return False
        now = time.monotonic()
        if now < self._upgrade_check:
            return False
        self._upgrade_check = now + UPGRADE_POLL_S
        if _upgrade_refused(self._upgrade):
            self._upgrade = None
            return False
        return self._upgrade.exists()

    def _switch(self, check) -> None:
        """Call the -O2 library from now on if ``check(old, new)`` — the same outputs from both on this call's
        inputs — holds; else leave it, marked ``.mismatch`` so that no process loads it (reproducibility: a run's
        numbers must not depend on when the background compile ended)."""
        old = (self._lib, self._fn, self._columns, self.library)
        upgrade, self._upgrade = self._upgrade, None
        try:
            self._load(upgrade)
        except (OSError, AttributeError):  # a library that does not load: the -O1 one goes on, and no more looking
            self._lib, self._fn, self._columns, self.library = old
            return
        new = (self._lib, self._fn, self._columns, self.library)
        try:
            same = check(old, new)
        except BaseException:  # the call itself failed (bad input, an interrupt): as before, and look again later
            self._lib, self._fn, self._columns, self.library = old
            self._upgrade = upgrade
            raise
        if not same:
            self._lib, self._fn, self._columns, self.library = old
            try:
                upgrade.with_suffix(".mismatch").write_text(f"{self.name}: other outputs than {old[3].name}\n")
            except OSError:
                pass

    def __call__(self, *inputs: np.ndarray) -> list[np.ndarray]:
        if len(inputs) != len(self._in_shapes):
            raise MadlError(f"{self.name}: {len(inputs)} inputs given, {len(self._in_shapes)} expected")
        if self._upgrade_ready():
            def same(old, new):
                self._fn = old[1]
                before = self._call_now(inputs)
                self._fn = new[1]
                return all(np.array_equal(a, b, equal_nan=True) for a, b in zip(before, self._call_now(inputs)))

            self._switch(same)
        return self._call_now(inputs)

    def _call_now(self, inputs) -> list[np.ndarray]:
        self._keep = [np.asfortranarray(a, dtype=float) for a in inputs]
        for i, a in enumerate(self._keep):
            if a.size != self._in_shapes[i][0] * self._in_shapes[i][1]:
                raise MadlError(f"{self.name}: input {i} has {a.size} entries, expected shape {self._in_shapes[i]}")
            self._arg[i] = a.ctypes.data
        outs = [np.zeros(shape, order="F") for shape in self._out_shapes]
        for j, o in enumerate(outs):
            self._res[j] = o.ctypes.data
        rc = self._fn(self._arg, self._res, self._iw.ctypes.data_as(ctypes.c_void_p), self._w.ctypes.data_as(ctypes.c_void_p), 0)
        if rc != 0:
            raise MadlError(f"{self.name}: the compiled function returned error code {rc}")
        return outs

    def columns(self, *inputs: np.ndarray) -> list[np.ndarray]:
        """Evaluate at M points given as columns; 1-D inputs are shared by all points.

        Returns one array per output, shape (rows·cols of that output, M), each
        column the output at one point in column-major order. The loop over the
        points runs in C (``<name>_columns``, :func:`_columns_source`), so a point
        costs only its compiled evaluation; large SX functions split the points
        between ``THREADS`` threads (ctypes releases the GIL during each call).
        """
        arrays = [np.asfortranarray(a, dtype=float) for a in inputs]
        m = max((a.shape[1] for a in arrays if a.ndim == 2), default=1)
        for i, a in enumerate(arrays):
            rows = self._in_shapes[i][0] * self._in_shapes[i][1]
            if (a.ndim == 2 and a.shape != (rows, m)) or (a.ndim == 1 and a.size != rows):
                raise MadlError(f"{self.name}: input {i} has shape {a.shape}, expected ({rows}, {m}) or ({rows},)")
        if self._upgrade_ready():
            def same(old, new):
                self._columns = old[2]
                before = self._columns_now(arrays, m)
                self._columns = new[2]
                return all(np.array_equal(a, b, equal_nan=True) for a, b in zip(before, self._columns_now(arrays, m)))

            self._switch(same)
        return self._columns_now(arrays, m)

    def _columns_now(self, arrays: list[np.ndarray], m: int) -> list[np.ndarray]:
        outs = [np.zeros((shape[0] * shape[1], m), order="F") for shape in self._out_shapes]
        n_in, n_out = len(arrays), len(outs)
        in_base = (ctypes.c_void_p * n_in)(*[a.ctypes.data for a in arrays])
        out_base = (ctypes.c_void_p * n_out)(*[o.ctypes.data for o in outs])
        in_step = (ctypes.c_longlong * n_in)(*[a.shape[0] if a.ndim == 2 else 0 for a in arrays])
        out_step = (ctypes.c_longlong * n_out)(*[o.shape[0] for o in outs])
        loop = self._columns

        def run(k0: int, k1: int, scratch) -> int:
            arg, res, iw, w = scratch
            return loop(in_base, in_step, out_base, out_step, n_in, n_out, k0, k1, arg, res,
                        iw.ctypes.data_as(ctypes.c_void_p), w.ctypes.data_as(ctypes.c_void_p))

        # threads pay off when the batch takes much longer than handing it to the pool (~0.1 ms): decided
        # from the seconds per point measured on this function's earlier batches
        threads = 1
        if self._heavy and self._point_s is not None and m * self._point_s > PARALLEL_BATCH_S:
            threads = min(THREADS, max(1, m // 64))
        started = time.perf_counter()
        if threads == 1:
            failed = [run(0, m, self._scratch(0))]
        else:
            bounds = np.linspace(0, m, threads + 1).astype(int)
            jobs = [_pool().submit(run, int(a), int(b), self._scratch(j))
                    for j, (a, b) in enumerate(zip(bounds[:-1], bounds[1:]))]
            failed = [job.result() for job in jobs]
        if m >= 64:
            self._point_s = (time.perf_counter() - started) * threads / m
        bad = [k for k in failed if k]
        if bad:
            raise MadlError(f"{self.name}: the compiled function returned an error at point {bad[0] - 1}")
        return outs

    def _scratch(self, j: int):
        """Argument and result pointer arrays and work arrays of thread ``j`` (kept between calls)."""
        while len(self._scratches) <= j:
            self._scratches.append(((ctypes.c_void_p * len(self._arg))(), (ctypes.c_void_p * len(self._res))(),
                                    np.zeros_like(self._iw), np.zeros_like(self._w)))
        return self._scratches[j]


_POOL = None


def _pool():
    """The threads of :meth:`NativeFunction.columns`, started once per process."""
    global _POOL
    if _POOL is None:
        from concurrent.futures import ThreadPoolExecutor

        _POOL = ThreadPoolExecutor(max_workers=THREADS, thread_name_prefix="madl-columns")
    return _POOL


def _forget_pool() -> None:
    """In a forked child the parent's pool threads do not exist: start a new pool there when one is needed."""
    global _POOL
    _POOL = None


os.register_at_fork(after_in_child=_forget_pool)


def _columns_source(name: str) -> bytes:
    """C of ``<name>_columns``: ``name`` at points k0..k1-1, argument i of point k at base_in[i] + k·in_step[i].

    Returns 0, or k+1 for the first point k whose evaluation failed.
    """
    return f"""
CASADI_SYMBOL_EXPORT int {name}_columns(const casadi_real** base_in, const long long* in_step,
    casadi_real** base_out, const long long* out_step, long long n_in, long long n_out, long long k0, long long k1,
    const casadi_real** arg, casadi_real** res, casadi_int* iw, casadi_real* w) {{
  long long i, k;
  for (k = k0; k < k1; ++k) {{
    for (i = 0; i < n_in; ++i) arg[i] = base_in[i] + k * in_step[i];
    for (i = 0; i < n_out; ++i) res[i] = base_out[i] + k * out_step[i];
    if ({name}(arg, res, iw, w, 0)) return (int)(k + 1);
  }}
  return 0;
}}
""".encode()


def _dense_outputs(fn: ca.Function) -> ca.Function:
    """The same Function with every output densified (so C buffers are plain arrays)."""
    args = fn.sx_in() if fn.is_a("SXFunction") else fn.mx_in()
    outs = fn.call(args)
    return ca.Function(fn.name(), args, [ca.densify(o) for o in outs], fn.name_in(), fn.name_out())


def native(fn: ca.Function, parallel: bool | None = None):
    """``fn`` compiled and wrapped for cheap single-point calls.

    Returns a callable taking NumPy arrays and returning a list of dense
    arrays; without a compiler, a wrapper of the uncompiled Function with the
    same interface (and the user told once). ``parallel``: evaluate many
    points (``columns``) on all cores (default: for large SX functions).
    """
    if compiler_available() is None:
        tell_uncompiled()
        return lambda *a: [np.array(o) for o in (lambda r: r if isinstance(r, (list, tuple)) else [r])(fn(*a))]
    return native_many([fn], [parallel])[0]


def native_many(fns: list[ca.Function], parallel: list[bool | None] | None = None) -> list:
    """Several Functions compiled at once, each into its own library, the compiles run side by side.

    gcc compiles one file on one core, so the libraries of a model (its
    right-hand side, Jacobian, control law) are compiled in parallel threads
    (each a separate gcc process); cached ones load at once.
    """
    from concurrent.futures import ThreadPoolExecutor

    parallel = parallel or [True] * len(fns)
    known = [_by_identity.get(("native", id(fn))) for fn in fns]
    if all(k is not None and k[0] is fn for k, fn in zip(known, fns)):
        return [k[1] for k in known]
    dense = [_dense_outputs(fn) for fn in fns]
    sources = [_source(d) + _columns_source(d.name()) for d in dense]
    memos = ["native:" + hashlib.sha256(src).hexdigest() for src in sources]
    todo = [k for k, memo in enumerate(memos) if memo not in _loaded]
    if todo:
        with ThreadPoolExecutor(max_workers=max(1, min(len(todo), THREADS))) as pool:
            libraries = list(pool.map(lambda k: compile_source(dense[k].name(), sources[k], upgrade=True), todo))
        for k, library in zip(todo, libraries):
            _loaded[memos[k]] = NativeFunction(dense[k], library, parallel[k])
    for fn, memo in zip(fns, memos):
        _by_identity[("native", id(fn))] = (fn, _loaded[memo])
    return [_loaded[memo] for memo in memos]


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
        tell_uncompiled()
        return fn
    def build():
        source = _source(fn)
        memo = hashlib.sha256(source).hexdigest()
        if memo not in _loaded:
            _loaded[memo] = ca.external(fn.name(), str(compile_source(fn.name(), source)))
        return _loaded[memo]

    return _remembered("compiled", fn, build)
