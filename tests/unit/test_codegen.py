"""Compiled CasADi functions equal the uncompiled ones; no compiler is said once, not hidden."""

from __future__ import annotations

import os
import signal

import casadi as ca
import numpy as np
import pytest

from madl import codegen


def _fn(name="cg_test"):
    x, y = ca.SX.sym("x", 3), ca.SX.sym("y", 2)
    return ca.Function(name, [x, y], [ca.sin(x) * y[0] + y[1], ca.jacobian(ca.sin(x) * y[0], x)])


def test_compiled_and_native_match_casadi(tmp_path, monkeypatch):
    monkeypatch.setenv("MADL_CACHE_DIR", str(tmp_path))
    fn = _fn()
    rng = np.random.default_rng(0)
    x, y = rng.standard_normal(3), rng.standard_normal(2)
    ref = [np.array(o) for o in fn(x, y)]
    ext = codegen.compiled(fn)
    for a, b in zip(ext(x, y), ref):
        np.testing.assert_allclose(np.array(a), b, rtol=1e-14, atol=1e-14)
    nat = codegen.native(fn)
    for a, b in zip(nat(x, y), ref):
        np.testing.assert_allclose(a, b, rtol=1e-14, atol=1e-14)
    assert list(tmp_path.glob("cg_test_*.so"))  # cached on disk
    # mapped over many points in one call
    X, Y = rng.standard_normal((3, 50)), rng.standard_normal((2, 50))
    np.testing.assert_allclose(np.array(ext.map(50)(X, Y)[0]), np.array(fn.map(50)(X, Y)[0]), rtol=1e-14)


def test_derivatives_travel_with_the_library(tmp_path, monkeypatch):
    monkeypatch.setenv("MADL_CACHE_DIR", str(tmp_path))
    x = ca.SX.sym("x", 2)
    fn = ca.Function("cg_deriv", [x], [ca.vertcat(x[0] ** 3 * x[1], ca.exp(x[1]))])
    ext = codegen.compiled_with_derivatives(fn)
    xm = ca.MX.sym("x", 2)
    lam = np.array([0.3, -1.2])
    hess = ca.Function("h", [xm], [ca.hessian(ca.dot(ca.DM(lam), ext(xm)), xm)[0]])
    x0 = np.array([0.7, 0.2])
    ref = ca.Function("r", [x], [ca.hessian(ca.dot(ca.DM(lam), fn(x)), x)[0]])
    np.testing.assert_allclose(np.array(hess(x0)), np.array(ref(x0)), rtol=1e-12)


def test_without_a_compiler_it_runs_uncompiled_and_says_so_once(monkeypatch, capsys):
    monkeypatch.setenv("MADL_COMPILE", "0")
    monkeypatch.setattr(codegen.compile_stats, "told_no_compiler", False)
    fn = _fn("cg_nocc")
    assert codegen.compiled(fn) is fn
    codegen.compiled(fn)
    err = capsys.readouterr().err
    assert err.count("running CasADi functions uncompiled") == 1
    out = codegen.native(fn)(np.ones(3), np.ones(2))
    np.testing.assert_allclose(out[0], np.array(fn(np.ones(3), np.ones(2))[0]))


def test_columns_loop_in_c_on_threads_matches_casadi(tmp_path, monkeypatch):
    """``NativeFunction.columns``: many points, one shared input, split over threads, equal to CasADi's map."""
    monkeypatch.setenv("MADL_CACHE_DIR", str(tmp_path))
    monkeypatch.setattr(codegen, "THREADS", 2)
    monkeypatch.setattr(codegen, "PARALLEL_BATCH_S", 0.0)  # split every batch after the first
    fn = _fn("cg_columns")
    nat = codegen.native(fn, parallel=True)
    rng = np.random.default_rng(1)
    m = 1001
    X, y = rng.standard_normal((3, m)), rng.standard_normal(2)
    ref_f, ref_j = (np.array(o) for o in fn.map(m)(X, np.tile(y[:, None], (1, m))))
    for _ in range(2):  # the first batch runs on one thread and measures; the second is split
        out_f, out_j = nat.columns(X, y)
        np.testing.assert_allclose(out_f, ref_f, rtol=1e-14, atol=1e-14)
        # CasADi's map puts the (3, 3) Jacobians side by side; columns gives each one column-major
        np.testing.assert_allclose(out_j, ref_j.reshape(3, m, 3).transpose(2, 0, 1).reshape(9, m), rtol=1e-14, atol=1e-14)
    assert nat._point_s is not None


def test_columns_work_in_a_forked_child(tmp_path, monkeypatch):
    """The thread pool started in the parent does not exist in a forked child; the child starts its own."""
    import multiprocessing as mp

    monkeypatch.setenv("MADL_CACHE_DIR", str(tmp_path))
    monkeypatch.setattr(codegen, "THREADS", 2)
    monkeypatch.setattr(codegen, "PARALLEL_BATCH_S", 0.0)
    nat = codegen.native(_fn("cg_fork"), parallel=True)
    X, y = np.ones((3, 500)), np.ones(2)
    nat.columns(X, y)
    nat.columns(X, y)  # split on the pool: its threads now run in this process
    ctx = mp.get_context("fork")
    queue = ctx.Queue()

    def child():
        queue.put(float(nat.columns(X, y)[0].sum()))

    proc = ctx.Process(target=child)
    proc.start()
    proc.join(timeout=60)
    alive = proc.is_alive()
    if alive:
        proc.kill()
    assert not alive, "the child hung on the parent's thread pool"
    assert queue.get(timeout=5) == float(nat.columns(X, y)[0].sum())


def test_madl_cflags_chooses_the_optimisation_flags_and_keeps_their_libraries_apart(tmp_path, monkeypatch):
    """MADL_CFLAGS="-O2" compiles another library (its own cache entry) with the same outputs; unset, -O1."""
    monkeypatch.setenv("MADL_CACHE_DIR", str(tmp_path))
    monkeypatch.delenv("MADL_CFLAGS", raising=False)
    assert codegen.optimisation_flags() == ("-O1",)
    fn = _fn("cg_flags")
    x, y = np.array([0.3, -0.2, 1.1]), np.array([0.7, -1.5])
    plain = [np.array(o) for o in codegen.compiled(fn)(x, y)]
    assert len(list(tmp_path.glob("cg_flags_*.so"))) == 1
    monkeypatch.setenv("MADL_CFLAGS", "-O2  -fno-math-errno")
    assert codegen.optimisation_flags() == ("-O2", "-fno-math-errno")
    codegen._loaded.clear()
    codegen._by_identity.clear()
    other = [np.array(o) for o in codegen.compiled(_fn("cg_flags"))(x, y)]
    assert len(list(tmp_path.glob("cg_flags_*.so"))) == 2
    for a, b in zip(other, plain):
        np.testing.assert_allclose(a, b, rtol=1e-14, atol=1e-14)


def test_madl_cflags_that_are_not_compiler_options_are_refused_by_name(monkeypatch):
    import pytest

    from madl.errors import MadlError

    monkeypatch.setenv("MADL_CFLAGS", "-O2 fast")
    with pytest.raises(MadlError, match=r"MADL_CFLAGS = '-O2 fast': 'fast' is not a compiler option"):
        codegen.optimisation_flags()


@pytest.fixture
def upgrades(tmp_path, monkeypatch):
    """A private cache, the default flags (no MADL_CFLAGS), and a fresh process state: no library loaded, no
    upgrade known; every model function counts as large, the background compile runs at normal priority and
    is looked for at every call. ``restart()`` forgets the loaded libraries, as a new process would. At the end
    every background compile still running is stopped."""
    monkeypatch.setenv("MADL_CACHE_DIR", str(tmp_path))
    monkeypatch.delenv("MADL_CFLAGS", raising=False)
    monkeypatch.setattr(codegen, "_upgrades", {})
    monkeypatch.setattr(codegen, "_upgrade_of", {})
    monkeypatch.setattr(codegen, "UPGRADE_MIN_BYTES", 0)
    monkeypatch.setattr(codegen, "UPGRADE_POLL_S", 0.0)
    monkeypatch.setattr(codegen, "UPGRADE_NICE", 0)

    every = []

    def restart():
        monkeypatch.setattr(codegen, "_loaded", {})
        monkeypatch.setattr(codegen, "_by_identity", {})
        every.extend(codegen._upgrades.values())
        codegen._upgrades.clear()

    restart()
    yield restart
    for proc in [*every, *codegen._upgrades.values()]:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)  # its own session: the process group holds gcc too
            proc.wait()


def test_a_large_function_runs_at_O1_at_once_and_switches_to_its_O2_library_once_that_is_compiled(tmp_path,
                                                                                              upgrades):
    fn = _fn("cg_upgrade")
    rng = np.random.default_rng(2)
    X, y = rng.standard_normal((3, 200)), rng.standard_normal(2)
    nat = codegen.native(fn, parallel=False)
    first = nat.library
    assert first.exists()
    assert codegen._upgrade_of[first] in codegen._upgrades  # its -O2 compile was started
    before = [o.copy() for o in nat.columns(X, y)]
    assert codegen.wait_for_upgrades(120.0)
    tuned = codegen._upgrade_of[first]
    assert tuned.exists() and tuned != first
    assert not list((tmp_path / "upgrades").glob("*.c"))  # the background compile's source is gone
    after = nat.columns(X, y)  # the running function switched libraries
    assert nat.library == tuned
    for a, b in zip(after, before):
        assert np.array_equal(a, b)  # the same numbers to the bit
    # a later process loads the -O2 library straight away and starts no compile
    upgrades()
    assert codegen.native(_fn("cg_upgrade"), parallel=False).library == tuned
    assert codegen._upgrades == {}


def test_small_functions_and_madl_cflags_compile_nothing_in_the_background(tmp_path, monkeypatch, upgrades):
    monkeypatch.setattr(codegen, "UPGRADE_MIN_BYTES", 10**9)
    codegen.native(_fn("cg_small"))
    assert codegen._upgrades == {}
    monkeypatch.setattr(codegen, "UPGRADE_MIN_BYTES", 0)
    monkeypatch.setenv("MADL_CFLAGS", "-O1")
    codegen.native(_fn("cg_flagged"))
    assert codegen._upgrades == {}
    assert len(list(tmp_path.glob("cg_flagged_*.so"))) == 1


def test_a_background_compile_that_fails_keeps_the_O1_library_and_is_not_tried_again(monkeypatch, upgrades):
    monkeypatch.setattr(codegen, "UPGRADE", ("-O2", "-fno-such-option-madl"))
    fn = _fn("cg_badflag")
    nat = codegen.native(fn, parallel=False)
    assert not codegen.wait_for_upgrades(120.0)  # it ended, without its library
    assert all(proc.poll() is not None for proc in codegen._upgrades.values())
    tuned = codegen._upgrade_of[nat.library]
    assert not tuned.exists()
    assert "no-such-option-madl" in tuned.with_suffix(".failed").read_text()
    x, y = np.array([0.3, -0.2, 1.1]), np.array([0.7, -1.5])
    np.testing.assert_allclose(nat(x, y)[0].ravel(), np.array(fn(x, y)[0]).ravel(), rtol=1e-14)
    assert nat._upgrade is None  # it stopped looking
    upgrades()
    assert codegen.native(_fn("cg_badflag"), parallel=False).library == nat.library
    assert codegen._upgrades == {}


def test_an_O2_library_with_other_numbers_is_not_switched_to_and_not_loaded_again(monkeypatch, upgrades):
    """The check before the switch: here the -O2 library is built from another function (sin(x)·y0 + 2·y1
    instead of + y1) under the right name, as a library that computed differently would be."""
    fn = _fn("cg_mismatch")
    nat = codegen.native(fn, parallel=False)
    tuned = codegen._upgrade_of[nat.library]
    assert codegen.wait_for_upgrades(120.0) and tuned.exists()
    x, y = ca.SX.sym("x", 3), ca.SX.sym("y", 2)
    other = ca.Function("cg_mismatch", [x, y], [ca.sin(x) * y[0] + 2 * y[1], ca.jacobian(ca.sin(x) * y[0], x)])
    dense = codegen._dense_outputs(other)
    wrong = codegen.compile_source("cg_other", codegen._source(dense) + codegen._columns_source("cg_mismatch"),
                                   optimisation=("-O1",))
    tuned.write_bytes(wrong.read_bytes())
    X, yv = np.random.default_rng(3).standard_normal((3, 20)), np.array([0.5, 1.0])
    out = nat.columns(X, yv)[0]
    assert nat.library != tuned and tuned.with_suffix(".mismatch").exists()
    np.testing.assert_allclose(out, np.sin(X) * 0.5 + 1.0, rtol=1e-14)  # the -O1 library's numbers
    upgrades()
    assert codegen.native(_fn("cg_mismatch"), parallel=False).library == nat.library
    assert codegen._upgrades == {}


def test_the_O2_library_of_the_one_mode_tpbvp_jacobian_gives_the_O1_numbers_to_the_bit(tmp_path, monkeypatch):
    """Why the switch may happen mid-search: the iterates, and so the answers, do not depend on which library ran.

    Both libraries of the real function a Newton matrix evaluates most (nonlinear links, one mode per link,
    bounded), at points around the start state with random costates."""
    from madl.ocp.indirect import tpbvp_functions
    from tests.ocp.problems import paper_spec

    monkeypatch.setenv("MADL_CACHE_DIR", str(tmp_path))
    spec = paper_spec("nonlinear", modes=1, bounds=True)
    fns = tpbvp_functions(spec, bounded=True, compile=False)
    dense = codegen._dense_outputs(fns.ode_jac)
    source = codegen._source(dense) + codegen._columns_source(dense.name())
    assert len(source) >= codegen.UPGRADE_MIN_BYTES  # it is one the background compile upgrades
    libs = [codegen.compile_source("tpbvp_jac", source, optimisation=flags) for flags in (("-O1",), codegen.UPGRADE)]
    assert libs[0] != libs[1]
    nx = spec.layout.nx
    rng = np.random.default_rng(5)
    Y = np.vstack([spec.x0[:, None] + 0.1 * rng.standard_normal((nx, 400)), rng.standard_normal((nx, 400))])
    p, s = np.asarray(spec.p, dtype=float), np.array([0.1])
    o1, o2 = (codegen.NativeFunction(dense, lib, parallel=False).columns(Y, p, s)[0] for lib in libs)
    assert np.all(np.isfinite(o1)) and np.max(np.abs(o1)) > 0
    assert np.array_equal(o1, o2)


def test_the_per_point_call_switches_too_and_a_failing_call_leaves_the_O1_library_in_place(upgrades):
    fn = _fn("cg_point")
    nat = codegen.native(fn, parallel=False)
    first = nat.library
    assert codegen.wait_for_upgrades(120.0)
    x, y = np.array([0.3, -0.2, 1.1]), np.array([0.7, -1.5])
    from madl.errors import MadlError

    with pytest.raises(MadlError, match="input 0 has 2 entries"):
        nat(np.ones(2), y)  # the check's own call fails: nothing switched, and it looks again
    assert nat.library == first and nat._upgrade is not None
    out = nat(x, y)
    assert nat.library == codegen._upgrade_of[first]
    np.testing.assert_allclose(out[0].ravel(), np.array(fn(x, y)[0]).ravel(), rtol=1e-14)
