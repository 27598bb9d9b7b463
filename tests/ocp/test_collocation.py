"""The collocation Newton engine (madl.ocp.indirect.collocation) against solve_bvp and closed forms."""

from __future__ import annotations

import numpy as np
import pytest

from madl import build_model
from madl.config.load import parse_config
from madl.ocp.indirect.collocation import solve_collocation
from madl.ocp.indirect import Engine, IndirectOptions, solve_indirect
from madl.ocp.problem import build_spec
from tests.ocp.problems import link_spec, two_link_free_goal_dict


def test_linear_bvp_with_a_known_solution():
    """y'' = −ω²y, y(0) = 0, y(1) = 1: y = sin(ωt)/sin(ω); fourth order in h."""
    w = 3.0

    def fun(y):
        return np.vstack([y[1], -(w**2) * y[0]])

    def jac_t(y):  # transposed Jacobians, one per column
        J = np.zeros((y.shape[1], 2, 2))
        J[:, 1, 0] = 1.0
        J[:, 0, 1] = -(w**2)
        return J

    errors = []
    for m in (21, 41):
        t = np.linspace(0, 1, m)
        sol = solve_collocation(fun, jac_t, lambda ya: (ya[:1], np.array([[1.0, 0.0]])),
                                lambda yb, p: (yb[:1] - 1.0, np.array([[1.0, 0.0]]), np.zeros((1, 0))),
                                t, np.zeros((2, m)), tol=1e-9, refine=False)
        assert sol.success, sol.message
        errors.append(np.max(np.abs(sol.y[0] - np.sin(w * t) / np.sin(w))))
    assert 12 < errors[0] / errors[1] < 20  # 2^4 = 16: fourth order


@pytest.mark.parametrize("spec_fn", [
    lambda: link_spec(theta=1.0, tf=1.0),
    lambda: link_spec(link_model="nonlinear", modes=1, theta=1.0, tf=0.6, payload=0.5),
    lambda: build_spec(build_model(parse_config(two_link_free_goal_dict())), impose_bounds=False),
])
def test_collocation_engine_agrees_with_solve_bvp(spec_fn):
    spec = spec_fn()
    a = solve_indirect(spec, IndirectOptions(compile=False, engine=Engine.SOLVE_BVP, tol=1e-6))
    b = solve_indirect(spec, IndirectOptions(compile=False, engine=Engine.COLLOCATION, tol=1e-6))
    assert a.success and b.success, (a.message, b.message)
    assert "collocation" in b.scheme
    np.testing.assert_allclose(b.cost, a.cost, rtol=1e-6)
    assert b.replay.h <= spec.epsilon


def test_refinement_puts_nodes_where_the_residual_is_and_meets_the_tolerance():
    """y' = −50(y − cos t) − sin t from y(0) = 1 has y = cos t; on [0, 1] with a boundary layer made by
    y(0) = 0 instead: y = cos t − e^{−50 t}. A uniform 20-interval mesh misses the layer; the refined mesh
    meets the tolerance, with its nodes gathered near t = 0."""
    k = 50.0

    def fun(y, t_of=None):
        return np.vstack([-k * (y[0] - np.cos(y[1])) - np.sin(y[1]), np.ones(y.shape[1])])

    def jac_t(y):
        J = np.zeros((y.shape[1], 2, 2))
        J[:, 0, 0] = -k
        J[:, 1, 0] = -k * np.sin(y[1]) - np.cos(y[1])
        return J

    t = np.linspace(0, 1, 21)
    y0 = np.vstack([np.zeros(21), t])
    sol = solve_collocation(fun, jac_t, lambda ya: (ya, np.eye(2)), lambda yb, p: (np.zeros(0), np.zeros((0, 2)), np.zeros((0, 0))),
                            t, y0, tol=1e-6)
    assert sol.success, sol.message
    assert sol.stats["refinements"] >= 1 and np.max(sol.rms_residuals) <= 1e-6
    exact = np.cos(sol.x) - np.exp(-k * sol.x)
    np.testing.assert_allclose(sol.y[0], exact, rtol=0, atol=1e-5)
    h = np.diff(sol.x)
    assert h[: 5].mean() < 0.2 * h[-5:].mean()  # refined where the layer is


def _three_state_ode(A):
    """A nonlinear 3-state ODE y' = A·y + g(y) and its transposed Jacobians ((M, n, n), [k] = J_kᵀ)."""

    def fun(y):
        return A @ y + np.vstack([np.sin(y[1]) * y[2], y[0] ** 2, np.cos(y[0] * y[1])])

    def jac_t(y):
        J = np.broadcast_to(A, (y.shape[1], 3, 3)).copy()
        J[:, 0, 1] += np.cos(y[1]) * y[2]
        J[:, 0, 2] += np.sin(y[1])
        J[:, 1, 0] += 2 * y[0]
        J[:, 2, 0] += -np.sin(y[0] * y[1]) * y[1]
        J[:, 2, 1] += -np.sin(y[0] * y[1]) * y[0]
        return np.ascontiguousarray(J.transpose(0, 2, 1))

    return fun, jac_t


def _bratu(lam):
    """y'' + λ·e^y = 0 as a first-order system, its transposed Jacobians, and θ of its lower solution
    y = −2·ln(cosh((t − ½)·θ/2)/cosh(θ/4)), θ = √(2λ)·cosh(θ/4)."""
    from scipy.optimize import brentq

    def fun(y):
        return np.vstack([y[1], -lam * np.exp(y[0])])

    def jac_t(y):
        J = np.zeros((y.shape[1], 2, 2))
        J[:, 1, 0] = 1.0  # d(y0')/dy1, transposed
        J[:, 0, 1] = -lam * np.exp(y[0])
        return J

    return fun, jac_t, brentq(lambda th: th - np.sqrt(2 * lam) * np.cosh(th / 4), 0.1, 4.0)


@pytest.mark.parametrize("m", [2, 3, 1500])
def test_newton_matrix_is_the_jacobian_of_the_collocation_equations(m):
    """The assembled banded Newton matrix against central differences of the residual vector.

    A nonlinear 3-state ODE with parameters in its right end condition, on a non-uniform mesh of
    one or two intervals and on more than one chunk of the threaded assembly.
    """
    from madl.ocp.indirect.collocation import _collocation, residual_vector
    from madl.ocp.indirect.newton_matrix import newton_matrix

    rng = np.random.default_rng(3)
    fun, jac_t = _three_state_ode(rng.normal(size=(3, 3)))

    def bc_a(ya):
        return np.array([ya[0] - 0.1, ya[1] ** 2]), np.array([[1.0, 0, 0], [0, 2 * ya[1], 0]])

    def bc_b(yb, p):
        res = np.array([yb[2] - p[0] * yb[0], yb[1] + p[0] ** 2])
        return (res, np.array([[-p[0], 0, 1.0], [0, 1.0, 0]]), np.array([[-yb[0]], [2 * p[0]]]))

    t = 30.0 * np.sort(np.concatenate([[0.0, 1.0], rng.uniform(0, 1, m - 2)]))  # h ~ 0.02: the h² terms count
    y = rng.normal(scale=0.5, size=(3, m))
    p = np.array([0.7])
    _, _, ym, _ = _collocation(fun, t, y)
    Ja, Jb, Jp = bc_a(y[:, 0])[1], *bc_b(y[:, -1], p)[1:]
    J = newton_matrix(jac_t, t, y, ym, Ja, Jb, Jp).toarray()

    z = np.concatenate([y.ravel(order="F"), p])
    # the first and last nodes, a seam between the assembly's chunks (every 128 intervals), the parameter
    cols = np.unique(np.clip(np.concatenate([np.arange(0, 12), np.arange(3 * 1022, 3 * 1027),
                                             np.arange(3 * m - 9, 3 * m + 1)]), 0, 3 * m))
    eps = 1e-6
    for j in cols:
        dz = np.zeros_like(z)
        dz[j] = eps
        rp = residual_vector(fun, bc_a, bc_b, t, (z + dz)[:-1].reshape(3, m, order="F"), (z + dz)[-1:])
        rm = residual_vector(fun, bc_a, bc_b, t, (z - dz)[:-1].reshape(3, m, order="F"), (z - dz)[-1:])
        np.testing.assert_allclose(J[:, j], (rp - rm) / (2 * eps), atol=1e-7, rtol=1e-6)


def _newton_blocks(rng, n, n_a, m):
    """Jacobians, mesh, iterate and boundary Jacobians of a made-up Hermite–Simpson Newton system."""
    A = rng.normal(size=(n, n))

    def jac_t(y):
        J = np.broadcast_to(A, (y.shape[1], n, n)) + 0.1 * y.T[:, :, None]
        return np.ascontiguousarray(J.transpose(0, 2, 1))

    t = np.sort(np.concatenate([[0.0, 2.0], rng.uniform(0, 2, m - 2)]))
    y = rng.normal(size=(n, m))
    ym = rng.normal(size=(n, m - 1))
    Ja, Jb = rng.normal(size=(n_a, n)), rng.normal(size=(n - n_a, n))
    return jac_t, t, y, ym, Ja, Jb


@pytest.mark.parametrize("m", [2, 3, 1500])
def test_band_lu_solves_the_newton_system(m):
    """BandLU (LAPACK's banded LU, written block by block into band storage) solves J·x = b for the CSC matrix J.

    J is the independently checked CSC assembly (test above); x is checked by J·x − b, not against another solver.
    """
    from madl.ocp.indirect.newton_matrix import BandLU, newton_matrix

    rng = np.random.default_rng(5)
    n, n_a = 4, 3
    jac_t, t, y, ym, Ja, Jb = _newton_blocks(rng, n, n_a, m)
    J = newton_matrix(jac_t, t, y, ym, Ja, Jb, np.zeros((n - n_a, 0)))
    lu = BandLU(jac_t, t, y, ym, Ja, Jb)  # kl != ku: the one piece
    b = rng.normal(size=n * m)
    x = lu.solve(b)
    np.testing.assert_allclose(J @ x, b, atol=1e-9 * np.max(np.abs(b)), rtol=0)
    xt = lu.solve(b, trans="T")
    np.testing.assert_allclose(J.T @ xt, b, atol=1e-9 * np.max(np.abs(b)), rtol=0)


@pytest.mark.parametrize("n, m", [(2, 5), (4, 5), (4, 12), (4, 1501), (6, 400), (4, 257)])
def test_the_split_band_lu_solves_the_newton_system(n, m):
    """The band LU in two halves, factorised at once on two threads and joined through their tails
    (madl.ocp.indirect.band), solves J·x = b and Jᵀ·x = b for the independently assembled CSC matrix J, and its
    blocks are written straight into the two halves (the second one reversed): checked by J·x − b, at the smallest
    sizes the tails allow (m = 5: each half has kl + ku unknowns), at odd and even node counts, with the two
    blocks that straddle the split in different chunks of the threaded assembly (m = 257), and for a 2-D
    right-hand side."""
    from madl.ocp.indirect import band
    from madl.ocp.indirect.newton_matrix import BandLU, newton_matrix

    if not band.available():
        pytest.skip("no C compiler: the split's sweeps do not compile")
    rng = np.random.default_rng(7)
    n_a = n // 2  # the split needs kl == ku: as many conditions at 0 as at tf, as for the TPBVP of a fixed start
    jac_t, t, y, ym, Ja, Jb = _newton_blocks(rng, n, n_a, m)
    J = newton_matrix(jac_t, t, y, ym, Ja, Jb, np.zeros((n - n_a, 0)))
    lu = BandLU(jac_t, t, y, ym, Ja, Jb, split=True)
    assert lu._split is not None and not lu.split_singular
    for _ in range(2):  # a second right-hand side: the solve leaves the factors as they were
        b = rng.normal(size=n * m)
        x = lu.solve(b)
        np.testing.assert_allclose(J @ x, b, atol=1e-9 * np.max(np.abs(b)), rtol=0)
        xt = lu.solve(b, trans="T")
        np.testing.assert_allclose(J.T @ xt, b, atol=1e-9 * np.max(np.abs(b)), rtol=0)
    b2 = rng.normal(size=(n * m, 2))
    np.testing.assert_allclose(J @ lu.solve(b2), b2, atol=1e-9 * np.max(np.abs(b2)), rtol=0)
    with pytest.raises(ValueError, match="each half"):
        BandLU(*_newton_blocks(rng, n, n_a, 4), split=True)


def test_a_singular_half_of_the_split_is_reported_and_the_newton_matrix_factorised_whole(monkeypatch):
    """A1 = A[:K, :K] can be singular, or nearly, where A is not. SplitBandLU says so for a band whose column K − 1
    has entries only below row K (dgbtrf's info), or within A1 only at 1e-14 of their values (the growth of the
    tails' system, above SPLIT_MAX_GROWTH; at full values it is small); BandLU then factorises the matrix in one
    piece and still solves it."""
    from madl.ocp.indirect import band
    from madl.ocp.indirect.newton_matrix import BandLU, newton_matrix

    if not band.available():
        pytest.skip("no C compiler: the split's sweeps do not compile")
    rng = np.random.default_rng(3)
    N, kl, K = 60, 4, 30
    ab = np.zeros((3 * kl + 1, N), order="F")
    for j in range(N):
        for i in range(max(0, j - kl), min(N, j + kl + 1)):
            ab[2 * kl + i - j, j] = rng.normal() + (5.0 if i == j else 0.0)
    for i in range(K - 1 - kl, K):
        ab[2 * kl + i - (K - 1), K - 1] = 0.0  # column K − 1 of A1 is zero: A1 singular, A (via C) not
    dense = band._dense(ab, kl, kl, range(N), range(N))
    assert np.linalg.matrix_rank(dense) == N and np.linalg.matrix_rank(dense[:K, :K]) < K
    lu = band.SplitBandLU(*band.split_band(ab, kl, kl, K), kl, kl)
    assert lu.info[0] > 0 and lu.info[1] == 0
    # nearly singular: column K − 1 of A1 at 1e-14 of its values; the tails' system's growth says so
    col = [rng.normal() for _ in range(kl + 1)]
    for r, i in enumerate(range(K - 1 - kl, K)):
        ab[2 * kl + i - (K - 1), K - 1] = 1e-14 * col[r]
    near = band.SplitBandLU(*band.split_band(ab, kl, kl, K), kl, kl)
    assert near.info == (0, 0) and near.growth > band.SPLIT_MAX_GROWTH and not near.sound
    for r, i in enumerate(range(K - 1 - kl, K)):
        ab[2 * kl + i - (K - 1), K - 1] = col[r]
    fine = band.SplitBandLU(*band.split_band(ab, kl, kl, K), kl, kl)
    assert fine.info == (0, 0) and fine.growth < 1e3 and fine.sound

    class Singular:
        def __init__(self, *args):
            self.info = (1, 0)
            self.sound = False

    monkeypatch.setattr(band, "SplitBandLU", Singular)
    n, n_a, m = 4, 2, 200
    jac_t, t, y, ym, Ja, Jb = _newton_blocks(rng, n, n_a, m)
    J = newton_matrix(jac_t, t, y, ym, Ja, Jb, np.zeros((n - n_a, 0)))
    whole = BandLU(jac_t, t, y, ym, Ja, Jb, split=True)
    assert whole.split_singular and whole._split is None
    b = rng.normal(size=n * m)
    np.testing.assert_allclose(J @ whole.solve(b), b, atol=1e-9 * np.max(np.abs(b)), rtol=0)


def test_a_nearly_singular_matrix_with_sound_halves_is_split(monkeypatch):
    """Near a fold of the solutions the Newton matrix A itself is nearly singular while its halves are sound; the
    split must not be refused there (the one piece faces the same A). A band with sound halves is coupled through C
    so that A's tails' system I − (P·B)(Q·C) is singular to 1e-12: cond(A) is then above 1e11, the growth stays
    small, and the split's solution is the dense LU's to what that condition number allows, with a backward error
    (‖A·x − b‖ / (‖A‖·‖x‖)) at rounding, like the dense LU's."""
    from madl.ocp.indirect import band

    if not band.available():
        pytest.skip("no C compiler: the split's sweeps do not compile")
    rng = np.random.default_rng(11)
    N, kl, K = 70, 5, 35  # kl odd: (P·B)(Q·C) has a real eigenvalue

    ab = np.zeros((3 * kl + 1, N), order="F")
    for j in range(N):
        for i in range(max(0, j - kl), min(N, j + kl + 1)):
            ab[2 * kl + i - j, j] = rng.normal() + (6.0 if i == j else 0.0)
    first = band.SplitBandLU(*band.split_band(ab, kl, kl, K), kl, kl)
    _, _, B, C = band.split_band(ab, kl, kl, K)
    eig = np.linalg.eigvals(first._P @ B @ first._Q @ C)
    lam = eig[np.argmin(np.abs(eig.imag) + (np.abs(eig.real) < 1e-3) * 1e9)].real  # a real one, away from zero
    for j in range(K - kl, K):  # C = A[K:K+kl, K−kl:K] scaled by 1/λ (1 − 1e-12): I − (P·B)(Q·C) then singular to 1e-12
        for i in range(K, min(K + kl, j + kl + 1)):
            ab[2 * kl + i - j, j] *= (1 - 1e-12) / lam
    A = band._dense(ab, kl, kl, range(N), range(N))
    assert np.linalg.cond(A) > 1e11
    lu = band.SplitBandLU(*band.split_band(ab, kl, kl, K), kl, kl)
    assert lu.info == (0, 0) and lu.growth < 1e3 < band.SPLIT_MAX_GROWTH and lu.sound
    _, _, B, C = band.split_band(ab, kl, kl, K)
    tails = np.block([[np.eye(kl), lu._P @ B], [lu._Q @ C, np.eye(kl)]])
    assert np.linalg.cond(tails) > 1e11  # (the condition number of the tails' system, refused here until 2026-12-24)
    assert np.linalg.cond(A[:K, :K]) < 1e4 and np.linalg.cond(A[K:, K:]) < 1e4
    b = rng.normal(size=N)
    x, x_dense = lu.solve(b), np.linalg.solve(A, b)
    backward = np.linalg.norm(A @ x - b) / (np.linalg.norm(A, 2) * np.linalg.norm(x))
    backward_dense = np.linalg.norm(A @ x_dense - b) / (np.linalg.norm(A, 2) * np.linalg.norm(x_dense))
    assert backward < 1e-14 and backward_dense < 1e-14
    assert np.linalg.norm(x - x_dense) / np.linalg.norm(x_dense) < 1e-2  # (x's error bound: cond(A)·u ≈ 1e-2)


def _band_of(A: np.ndarray, kl: int) -> np.ndarray:
    """LAPACK band storage (2·kl + kl + 1 rows) of a dense matrix with kl sub- and super-diagonals."""
    N = A.shape[0]
    ab = np.zeros((3 * kl + 1, N), order="F")
    for j in range(N):
        for i in range(max(0, j - kl), min(N, j + kl + 1)):
            ab[2 * kl + i - j, j] = A[i, j]
    return ab


def test_the_split_is_refused_where_only_its_transposed_solves_or_an_exactly_singular_whole_would_fail():
    """Two more cases the split must not take. (1) The transposed solves' tails couple through ‖C·P‖ and ‖B·Q‖,
    not ‖P·B‖ and ‖Q·C‖: with A1 = tridiag(1, 4, 1) singular to 1e-13 and B = 1e-6, P·B is 1e7 but C·P 1e13,
    and Aᵀ·x = b solved through the split would be off by about 1e-4 (the dense LU's error 1e-9). (2) An exactly
    singular A with sound halves (identities, coupled by 2 and 0.5) has a zero pivot in its tails' system: refused,
    so that the one piece reports the singular matrix (dgbtrf's info) as before the split, instead of returning
    inf."""
    from scipy.linalg import lapack

    from madl.ocp.indirect import band

    if not band.available():
        pytest.skip("no C compiler: the split's sweeps do not compile")
    kl, K = 1, 10
    A = np.diag(np.full(2 * K, 4.0)) + np.diag(np.ones(2 * K - 1), 1) + np.diag(np.ones(2 * K - 1), -1)
    A1 = A[:K, :K]
    A[K - 1, K - 1] = A1[K - 1, : K - 1] @ np.linalg.solve(A1[: K - 1, : K - 1], A1[: K - 1, K - 1]) + 1e-13
    A[K - 1, K] = 1e-6
    lu = band.SplitBandLU(*band.split_band(_band_of(A, kl), kl, kl, K), kl, kl)
    _, _, B, C = band.split_band(_band_of(A, kl), kl, kl, K)
    assert max(np.linalg.norm(lu._P @ B, 2), np.linalg.norm(lu._Q @ C, 2)) < band.SPLIT_MAX_GROWTH
    assert np.linalg.norm(C @ lu._P, 2) > band.SPLIT_MAX_GROWTH
    assert lu.growth > band.SPLIT_MAX_GROWTH and not lu.sound
    x_true = np.random.default_rng(5).normal(size=2 * K)
    b = A.T @ x_true
    assert np.linalg.norm(lu.solve(b, trans="T") - x_true) > 1e-6 * np.linalg.norm(x_true)  # why it is refused
    assert np.linalg.norm(np.linalg.solve(A.T, b) - x_true) < 1e-8 * np.linalg.norm(x_true)

    N, K = 12, 6
    A = np.eye(N)
    A[K - 1, K], A[K, K - 1] = 2.0, 0.5  # det(I − (P·B)(Q·C)) = 1 − 2·0.5 = 0
    singular = band.SplitBandLU(*band.split_band(_band_of(A, kl), kl, kl, K), kl, kl)
    assert singular.info == (0, 0) and singular.growth <= 2.0 and not singular.sound
    assert lapack.dgbtrf(_band_of(A, kl), kl, kl)[2] > 0  # the one piece's report


def test_a_solve_frees_each_band_lu_before_it_builds_the_next(monkeypatch):
    """At most one band LU is alive while a solve builds the next: the old factorisation of Newton's matrix is freed
    first (a band LU is 0.47 GB at two modes per link and 1.5 GB at three, and two of them had been the solve's peak
    memory). Checked through every stage of a bounded solve: the unbounded stage, then the saturation widths."""
    import madl.ocp.indirect.collocation as collocation
    from madl.ocp.solve import solve
    from tests.ocp.problems import count_band_lus, paper_spec

    alive_when_built = count_band_lus(monkeypatch, collocation)
    traj = solve(paper_spec("rigid", bounds=True).with_payload(12.0), IndirectOptions())
    assert traj.success, traj.message
    assert len(traj.solver_stats["stages"]) > 2  # the widths' continuation ran
    assert len(alive_when_built) >= 4 and max(alive_when_built) == 0, alive_when_built


def test_the_averaged_midpoint_newton_matrix_is_the_exact_one_to_third_order_in_h():
    """``midpoints=False`` replaces F(y_m) by the mean of F at the interval's nodes: the matrix then differs from the
    exact one (checked against differences of the residual above) by h/3·(F_m − mean) = O(h³). Measured on meshes of
    h and h/2 along a smooth path: the difference falls eightfold, and it is not zero (the two matrices differ)."""
    from madl.ocp.indirect.collocation import _collocation
    from madl.ocp.indirect.newton_matrix import newton_matrix

    fun, jac_t = _three_state_ode(np.array([[0.0, 1.0, 0.0], [-4.0, -0.1, 0.5], [0.3, 0.0, -1.0]]))

    def path(t):
        return np.vstack([np.sin(3 * t), np.cos(2 * t), 0.5 * t**2])
    Ja, Jb, Jp = np.eye(3)[:2], np.eye(3)[2:], np.zeros((1, 0))
    gaps = []
    for m in (41, 81):
        t = np.linspace(0.0, 2.0, m)
        y = path(t)
        _, _, ym, _ = _collocation(fun, t, y)
        exact = newton_matrix(jac_t, t, y, ym, Ja, Jb, Jp).toarray()
        mean = newton_matrix(jac_t, t, y, ym, Ja, Jb, Jp, midpoints=False).toarray()
        gaps.append(np.max(np.abs(exact - mean)))
    assert gaps[1] > 0
    assert 6.5 < gaps[0] / gaps[1] < 9.5, gaps  # 2³ = 8


@pytest.mark.parametrize("exact_matrix", [True, False])
def test_newton_with_either_matrix_solves_the_bratu_problem(exact_matrix):
    """y'' + λ·e^y = 0, y(0) = y(1) = 0 (Bratu), whose lower solution is y = −2·ln(cosh((t − ½)·θ/2)/cosh(θ/4)) with
    θ = √(2λ)·cosh(θ/4). With the exact Newton matrix and with the averaged-midpoint one (the default) the collocation
    Newton converges, in the same number of iterations give or take one, to the closed form."""
    fun, jac_t, theta = _bratu(2.0)

    t = np.linspace(0.0, 1.0, 41)
    runs = {}
    for exact in (exact_matrix, not exact_matrix):
        sol = solve_collocation(fun, jac_t, lambda ya: (ya[:1], np.array([[1.0, 0.0]])),
                                lambda yb, p: (yb[:1], np.array([[1.0, 0.0]]), np.zeros((1, 0))),
                                t, np.zeros((2, t.size)), tol=1e-8, exact_matrix=exact)
        assert sol.success, sol.message
        runs[exact] = sol
    sol = runs[exact_matrix]
    closed = -2 * np.log(np.cosh((sol.x - 0.5) * theta / 2) / np.cosh(theta / 4))
    np.testing.assert_allclose(sol.y[0], closed, rtol=0, atol=1e-7)
    assert abs(runs[True].niter - runs[False].niter) <= 1


def test_the_averaged_matrix_is_built_near_a_solution_only(monkeypatch):
    """With ``exact_matrix=False`` a Newton matrix is averaged only where the iterate's largest scaled defect is at
    most AVERAGED_MATRIX_DEFECT: from a start far from the solution (zeros) the first matrix is exact, from one near it
    (the closed form, perturbed by 1e-5) it is averaged, and with ``exact_matrix=True`` every one is exact."""
    import madl.ocp.indirect.collocation as collocation
    from madl.ocp.indirect.newton_matrix import BandLU

    built: list[bool] = []

    class Recorded(BandLU):
        def __init__(self, *args, midpoints=True):
            built.append(midpoints)
            super().__init__(*args, midpoints=midpoints)

    monkeypatch.setattr(collocation, "BandLU", Recorded)
    fun, jac_t, theta = _bratu(2.0)

    t = np.linspace(0.0, 1.0, 41)
    closed = -2 * np.log(np.cosh((t - 0.5) * theta / 2) / np.cosh(theta / 4))
    near = np.vstack([closed, -theta * np.tanh((t - 0.5) * theta / 2)]) + 1e-5 * np.sin(7 * t)
    bcs = (lambda ya: (ya[:1], np.array([[1.0, 0.0]])),
           lambda yb, p: (yb[:1], np.array([[1.0, 0.0]]), np.zeros((1, 0))))
    firsts = {}
    for name, y0, exact in (("far", np.zeros((2, t.size)), False), ("near", near, False), ("exact", near, True)):
        built.clear()
        sol = solve_collocation(fun, jac_t, *bcs, t, y0, tol=1e-8, refine=False, exact_matrix=exact)
        assert sol.success, sol.message
        firsts[name] = list(built)
    assert firsts["far"][0] is True  # exact: far from the solution
    assert firsts["near"][0] is False  # averaged: near it
    assert all(firsts["exact"])
