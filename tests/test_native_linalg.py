"""The dense linear algebra of the native FMUs (``fmu_src/native/native_linalg.c``).

The C file is compiled once per module into a shared library with the system ``cc`` and called
through ctypes. References: ``scipy.linalg.expm`` (no balancing either), a 50-digit Taylor
exponential in ``decimal`` (the exact answer, which also judges where scipy itself is off),
closed forms (a nilpotent matrix, a damped oscillator, the scalar Ornstein-Uhlenbeck process),
``numpy.linalg.solve``, ``scipy.signal.cont2discrete`` and the Lyapunov identity of the step
covariance. Accuracy targets are physics grade: relative Frobenius errors of 1e-13 or better.

* ``nl_expm``: every Pade branch (1-norms 1e-3 ... 1e3), the squaring count exactly at powers of
  two (bit for bit against explicit squaring), a power-of-two scaled oscillator pair with badly
  scaled physical states, non-finite input and overflow.
* ``nl_solve``, ``nl_matmul``, ``nl_matvec``: against numpy, pivots reproduce ``P A = L U``.
* ``nl_psd_factor``: ``F F^T = S`` for a full-rank and a rank-deficient matrix, the rank.
* ``nl_zoh``, ``nl_step_covariance``: against scipy and closed forms.
* The file compiles warning-free with the host compiler and (if installed) MinGW-w64.
"""

from __future__ import annotations

import ctypes
import shutil
import subprocess
from decimal import Decimal, localcontext
from fractions import Fraction
from math import factorial
from pathlib import Path

import numpy as np
import pytest
import scipy.linalg as sla
from scipy.signal import cont2discrete

SOURCE = Path(__file__).resolve().parents[1] / "fmu_src" / "native" / "native_linalg.c"

#: the 1-norm thresholds of Higham (2005) for the Pade degrees 3, 5, 7, 9, 13
THETA = {3: 1.495585217958292e-2, 5: 2.539398330063230e-1, 7: 9.504178996162932e-1,
         9: 2.097847961257068, 13: 5.371920351148152}

#: 1-norms of the random matrices: every Pade degree, then 0 ... 8 squarings
NORMS = (1e-3, 1e-2, 0.1, 0.5, 1.5, 4.0, 10.0, 100.0, 1e3)

WARNINGS = ["-std=c99", "-O2", "-Wall", "-Wextra", "-pedantic", "-Werror"]

_DP = np.ctypeslib.ndpointer(dtype=np.float64, flags="C_CONTIGUOUS")
_IP = np.ctypeslib.ndpointer(dtype=np.intc, flags="C_CONTIGUOUS")
_I, _D = ctypes.c_int, ctypes.c_double


class Linalg:
    """ctypes front end of the compiled library (arrays in and out as numpy)."""

    def __init__(self, path: Path):
        lib = ctypes.CDLL(str(path))
        sig = {"nl_matmul": (None, [_I, _I, _I, _DP, _DP, _DP]),
               "nl_matvec": (None, [_I, _I, _DP, _DP, _DP]),
               "nl_expm_work": (_I, [_I]),
               "nl_expm": (_I, [_I, _DP, _DP, _DP]),
               "nl_solve": (_I, [_I, _I, _DP, _DP, _IP]),
               "nl_psd_factor": (_I, [_I, _DP, _DP, _D, _DP, _IP]),
               "nl_zoh": (_I, [_I, _I, _DP, _DP, _D, _DP, _DP, _DP]),
               "nl_step_covariance": (_I, [_I, _DP, _DP, _D, _DP, _DP])}
        for name, (res, args) in sig.items():
            f = getattr(lib, name)
            f.restype, f.argtypes = res, args
        self.lib = lib

    @staticmethod
    def _work(size: int) -> np.ndarray:
        # NaN-filled: a result that read uninitialised work space would show it
        return np.full(max(size, 1), np.nan)

    def matmul(self, A, B):
        """``A @ B``."""
        A, B = _c(A), _c(B)
        C = np.empty((A.shape[0], B.shape[1]))
        self.lib.nl_matmul(A.shape[0], A.shape[1], B.shape[1], A, B, C)
        return C

    def matvec(self, A, x):
        """``A @ x``."""
        A, x = _c(A), _c(x)
        y = np.empty(A.shape[0])
        self.lib.nl_matvec(A.shape[0], A.shape[1], A, x, y)
        return y

    def expm_rc(self, A):
        """``(return code, expm(A))``."""
        A = _c(A)
        n = A.shape[0]
        E = np.empty_like(A)
        return self.lib.nl_expm(n, A, E, self._work(self.lib.nl_expm_work(n))), E

    def expm(self, A):
        """``expm(A)`` (asserts success)."""
        rc, E = self.expm_rc(A)
        assert rc == 0
        return E

    def solve(self, A, B):
        """``(return code, X, LU, piv)`` of ``A X = B``."""
        LU, X = _c(A).copy(), _c(B).copy()
        piv = np.full(A.shape[0], -1, dtype=np.intc)
        rc = self.lib.nl_solve(A.shape[0], X.shape[1], LU, X, piv)
        return rc, X, LU, piv

    def psd_factor(self, S, tol):
        """``(rank, F, pivot order)``."""
        S = _c(S)
        n = S.shape[0]
        F = np.full_like(S, np.nan)
        iwork = np.full(n, -1, dtype=np.intc)
        rank = self.lib.nl_psd_factor(n, S, F, tol, self._work(n), iwork)
        return rank, F, iwork

    def zoh(self, A, B, h):
        """``(Phi, Gamma)`` of the zero-order hold over ``h``."""
        A, B = _c(A), _c(B)
        n, m = B.shape
        Phi, Gamma = np.empty((n, n)), np.empty((n, m))
        work = self._work(self.lib.nl_expm_work(n + m) + 2 * (n + m) ** 2)
        assert self.lib.nl_zoh(n, m, A, B, h, Phi, Gamma, work) == 0
        return Phi, Gamma

    def step_covariance(self, A, W, h):
        """Covariance of the noise increment over ``h``."""
        A, W = _c(A), _c(W)
        n = A.shape[0]
        Q = np.empty((n, n))
        work = self._work(self.lib.nl_expm_work(2 * n) + 8 * n * n)
        assert self.lib.nl_step_covariance(n, A, W, h, Q, work) == 0
        return Q


def _c(a) -> np.ndarray:
    return np.ascontiguousarray(a, dtype=np.float64)


def _compile(compiler: str, out: Path, *flags: str) -> subprocess.CompletedProcess:
    return subprocess.run([compiler, *flags, str(SOURCE), "-o", str(out)],
                          capture_output=True, text=True, timeout=120)


@pytest.fixture(scope="module")
def nl(tmp_path_factory) -> Linalg:
    """The library compiled with ``cc -O2 -fPIC -shared -std=c99``."""
    cc = shutil.which("cc")
    if cc is None:
        pytest.skip("no C compiler (cc)")
    so = tmp_path_factory.mktemp("native_linalg") / "libnative_linalg.so"
    out = _compile(cc, so, "-O2", "-fPIC", "-shared", "-std=c99", "-lm")
    assert out.returncode == 0, out.stderr
    return Linalg(so)


def rel(X, R) -> float:
    """Relative Frobenius error of ``X`` against ``R``."""
    return float(np.linalg.norm(X - R) / np.linalg.norm(R))


def expm_exact(A, digits: int = 50) -> np.ndarray:
    """``expm(A)`` to ``digits`` digits: Taylor series of ``A / 2^k`` (norm <= 1/64), squared."""
    n = A.shape[0]
    with localcontext() as ctx:
        ctx.prec = digits
        nrm = max(float(np.abs(A).sum(axis=0).max()), 1e-300)
        k = max(0, int(np.ceil(np.log2(nrm * 64))))
        M = [[Decimal(float(x)) / Decimal(2) ** k for x in row] for row in A]

        def mul(X, Y):
            return [[sum(X[i][l] * Y[l][j] for l in range(n)) for j in range(n)]
                    for i in range(n)]

        E = [[Decimal(int(i == j)) for j in range(n)] for i in range(n)]
        T = [row[:] for row in E]
        for t in range(1, 30):  # (1/64)^30 / 30! is far below 1e-50
            T = [[x / t for x in row] for row in mul(T, M)]
            E = [[e + x for e, x in zip(er, tr)] for er, tr in zip(E, T)]
        for _ in range(k):
            E = mul(E, E)
        return np.array([[float(x) for x in row] for row in E])


def random_matrix(rng, n: int, norm1: float) -> np.ndarray:
    """Gaussian ``n x n`` matrix scaled to the given 1-norm."""
    G = rng.standard_normal((n, n))
    return G * (norm1 / np.abs(G).sum(axis=0).max())


def oscillators(f_hz, q_factors, coupling=()) -> np.ndarray:
    """State matrix of damped oscillators, states ``(x_1, v_1, x_2, v_2, ...)`` in m and m/s.

    Parameters
    ----------
    f_hz, q_factors : sequence of float
        Natural frequencies and quality factors.
    coupling : sequence of (int, int, float)
        ``(i, j, g)``: velocity coupling ``dv_i += g v_j``, ``dv_j -= g v_i`` (Coriolis).
    """
    n = len(f_hz)
    A = np.zeros((2 * n, 2 * n))
    for i, (f, q) in enumerate(zip(f_hz, q_factors)):
        w = 2 * np.pi * f
        A[2 * i, 2 * i + 1] = 1.0
        A[2 * i + 1, 2 * i] = -w * w
        A[2 * i + 1, 2 * i + 1] = -w / q
    for i, j, g in coupling:
        A[2 * i + 1, 2 * j + 1] += g
        A[2 * j + 1, 2 * i + 1] -= g
    return A


def power_of_two_scaling(f_hz) -> np.ndarray:
    """Diagonal ``D`` (powers of two) with the velocities scaled by about ``omega``."""
    d = []
    for f in f_hz:
        d += [1.0, 2.0 ** round(np.log2(2 * np.pi * f))]
    return np.diag(d)


#: a gyroscope-like set: a drive/sense pair 50 Hz apart (Coriolis coupled), two parasitic modes
F_MODES = (20.0e3, 20.05e3, 31.0e3, 47.0e3)
Q_MODES = (1.0e4, 1.2e4, 3.0e3, 2.0e3)
COUPLING = ((0, 1, 2 * 2 * np.pi * 300.0), (2, 3, 2 * np.pi * 50.0))


# -- nl_expm ---------------------------------------------------------------------------------


@pytest.mark.parametrize("norm1", NORMS)
def test_expm_every_pade_branch_against_scipy_and_exact(nl, norm1):
    """13 x 13 Gaussian matrices: 1e-13 against scipy and against the exact exponential."""
    rng = np.random.default_rng(20250)
    for _ in range(3):
        A = random_matrix(rng, 13, norm1)
        E = nl.expm(A)
        assert rel(E, sla.expm(A)) <= 1e-13
        assert rel(E, expm_exact(A)) <= 1e-13


@pytest.mark.parametrize("kind", ["gaussian", "symmetric"])
def test_expm_small_matrices_large_norm_exact(nl, kind):
    """6 x 6 matrices of norm 10 and 100 (where scipy 1.17 is off by up to 1e-12): 2e-14."""
    rng = np.random.default_rng(7)
    for norm1 in (10.0, 100.0):
        for _ in range(4):
            G = random_matrix(rng, 6, 1.0)
            A = G if kind == "gaussian" else G + G.T
            A = A * (norm1 / np.abs(A).sum(axis=0).max())
            assert rel(nl.expm(A), expm_exact(A)) <= 2e-14


def test_expm_nilpotent_closed_form(nl):
    """Strictly upper triangular integer matrix (norm ~ 40): ``sum_k N^k / k!``, exactly."""
    rng = np.random.default_rng(3)
    n = 7
    N = np.triu(rng.integers(-9, 10, size=(n, n)), 1).astype(float)
    assert np.abs(N).sum(axis=0).max() > 4 * THETA[13]  # the squaring path
    Nf = [[Fraction(int(x)) for x in row] for row in N]
    term = [[Fraction(int(i == j)) for j in range(n)] for i in range(n)]
    total = [row[:] for row in term]
    for k in range(1, n):
        term = [[sum(term[i][l] * Nf[l][j] for l in range(n)) for j in range(n)]
                for i in range(n)]
        total = [[t + x / factorial(k) for t, x in zip(tr, xr)] for tr, xr in zip(total, term)]
    exact = np.array([[float(x) for x in row] for row in total])
    E = nl.expm(N)
    assert rel(E, exact) <= 1e-14
    assert np.array_equal(np.tril(E, -1), np.zeros((n, n)))  # the structure is kept exactly
    assert np.array_equal(np.diag(E), np.ones(n))


@pytest.mark.parametrize("k", [1, 3, 10])
def test_expm_squaring_count_exact_at_powers_of_two(nl, k):
    """1-norm exactly ``theta_13 2^k``: ``k`` squarings; one ulp more: ``k + 1`` (bit for bit)."""
    rng = np.random.default_rng(k)
    n = 5
    for top, s in ((THETA[13] * 2.0**k, k), (np.nextafter(THETA[13] * 2.0**k, np.inf), k + 1)):
        G = rng.standard_normal((n, n))
        A = random_matrix(rng, n, 1.0) * 0.25 * top + (G - G.T) * (0.25 * top / 2 / n)
        A[:, 0] = 0.0
        A[0, 0] = -top  # column 0 carries the 1-norm exactly
        assert np.abs(A).sum(axis=0).max() == top
        E = nl.expm(A * 2.0**-s)  # norm in (theta_9, theta_13]: degree 13, no squaring
        for _ in range(s):
            E = nl.matmul(E, E)
        assert np.array_equal(nl.expm(A), E)


def test_expm_threshold_boundaries(nl):
    """At each ``theta_m`` and one ulp above (the degree changes): accurate on both sides."""
    rng = np.random.default_rng(11)
    G = random_matrix(rng, 6, 0.9)  # column sums below 1 after rounding too
    for theta in THETA.values():
        for nrm in (theta, np.nextafter(theta, np.inf)):
            A = G * nrm
            A[:, 0] = 0.0
            A[1, 0] = nrm
            assert np.abs(A).sum(axis=0).max() == nrm
            assert rel(nl.expm(A), expm_exact(A)) <= 1e-14


def test_expm_damped_oscillator_closed_form(nl):
    """One oscillator (20 kHz, Q = 1e4, 2.37 periods) in m and m/s, scaled by ``D``: entrywise."""
    f, q, h = 20.0e3, 1.0e4, 2.37 / 20.0e3
    A = oscillators([f], [q])
    D = power_of_two_scaling([f])
    Dinv = np.diag(1.0 / np.diag(D))
    As = Dinv @ A @ D * h  # exact: D holds powers of two
    E = D @ nl.expm(As) @ Dinv
    w = 2 * np.pi * f
    zeta = 1 / (2 * q)
    wd = w * np.sqrt(1 - zeta**2)
    c, s, g = np.cos(wd * h), np.sin(wd * h), np.exp(-zeta * w * h)
    exact = g * np.array([[c + zeta * w / wd * s, s / wd],
                          [-w * w / wd * s, c - zeta * w / wd * s]])
    assert np.all(np.abs(E - exact) <= 2e-14 * np.abs(exact))


@pytest.mark.parametrize("h", [2e-6, 5e-5, 1e-3])
def test_expm_scaled_oscillator_set(nl, h):
    """The 8-state mode set, power-of-two scaled, 0.25 ... 300 rad per step.

    5e-14 against the exact exponential; 1e-13 against scipy up to 16 rad per step (beyond,
    scipy 1.17 itself is off by ~1e-13 while nl_expm stays at 1e-14).
    """
    A = oscillators(F_MODES, Q_MODES, COUPLING)
    D = power_of_two_scaling(F_MODES)
    Dinv = np.diag(1.0 / np.diag(D))
    As = Dinv @ A @ D * h
    assert np.array_equal(D @ As @ Dinv, A * h)  # the similarity is exact
    E = nl.expm(As)
    exact = expm_exact(As)
    assert rel(E, exact) <= 5e-14
    if h > 5e-5:
        return
    assert rel(E, sla.expm(As)) <= 1e-13
    # the physical exponential (the exact back-transform), block by block of (x, v)
    Ep, Ex = D @ E @ Dinv, D @ exact @ Dinv
    for r in (0, 1):
        for c in (0, 1):
            assert rel(Ep[r::2, c::2], Ex[r::2, c::2]) <= 1e-13


def test_expm_failures_and_trivial_sizes(nl):
    """Non-finite input and an overflowing result give -1; ``n = 0`` is a no-op; 1 x 1 exact."""
    A = np.eye(3)
    for bad in (np.nan, np.inf, -np.inf):
        A[1, 2] = bad
        assert nl.expm_rc(A)[0] == -1
    assert nl.expm_rc(800.0 * np.eye(2))[0] == -1  # e^800 overflows
    assert nl.lib.nl_expm(0, _c(np.zeros(1)), np.zeros(1), np.zeros(1)) == 0
    assert nl.lib.nl_expm_work(13) == 6 * 13 * 13
    # a real eigenvalue near +-theta_13 costs up to ~e^theta_13 u = 5e-14: V -+ U cancel
    for a in (-50.0, -5.3, -1e-3, 0.0, 0.7, 3.0, 5.3, 30.0):
        assert abs(nl.expm([[a]])[0, 0] - np.exp(a)) <= 5e-14 * np.exp(a)


def test_expm_does_not_touch_input(nl):
    """``A`` is read only (a squaring case)."""
    A = random_matrix(np.random.default_rng(5), 9, 50.0)
    before = A.copy()
    nl.expm(A)
    assert np.array_equal(A, before)


def test_work_sizes_are_enough(nl):
    """Work spaces of exactly the documented size: the guard words after them stay untouched."""
    rng = np.random.default_rng(8)
    guard = 64

    def call(f, size, *args):
        work = np.full(size + guard, np.nan)
        work[size:] = 12345.0
        rc = f(*args, work)
        assert np.all(work[size:] == 12345.0)
        return rc

    for n in (1, 2, 5, 13):
        for norm1 in NORMS:
            G = rng.standard_normal((n, n))
            A = (G - G.T) * (0.5 * norm1 / max(np.abs(G - G.T).sum(axis=0).max(), 1.0))
            A -= 0.5 * norm1 * np.eye(n)  # bounded exponential at every norm
            E = np.full((n + 1, n), 777.0)  # one guard row after E
            assert call(nl.lib.nl_expm, nl.lib.nl_expm_work(n), n, A, E[:n]) == 0
            assert np.all(E[n] == 777.0)
        m = 3
        B = rng.standard_normal((n, m))
        Phi, Gamma = np.empty((n, n)), np.empty((n, m))
        size = nl.lib.nl_expm_work(n + m) + 2 * (n + m) ** 2
        assert call(nl.lib.nl_zoh, size, n, m, A * 1e-3, B, 0.5, Phi, Gamma) == 0
        Q = np.empty((n, n))
        size = nl.lib.nl_expm_work(2 * n) + 8 * n * n
        assert call(nl.lib.nl_step_covariance, size, n, A * 1e-3, np.eye(n), 0.5, Q) == 0


# -- products and nl_solve -------------------------------------------------------------------


def test_matmul_matvec_against_numpy(nl):
    """Rectangular products: 1e-15 relative."""
    rng = np.random.default_rng(1)
    A, B, x = rng.standard_normal((7, 4)), rng.standard_normal((4, 9)), rng.standard_normal(4)
    assert rel(nl.matmul(A, B), A @ B) <= 1e-15
    assert rel(nl.matvec(A, x), A @ x) <= 1e-15


def test_solve_against_numpy(nl):
    """13 x 13 system with 4 right-hand sides: ``numpy.linalg.solve`` to 1e-13; ``P A = L U``."""
    rng = np.random.default_rng(2)
    n = 13
    A, B = rng.standard_normal((n, n)), rng.standard_normal((n, 4))
    rc, X, LU, piv = nl.solve(A, B)
    assert rc == 0
    assert rel(X, np.linalg.solve(A, B)) <= 1e-13
    assert rel(A @ X, B) <= 1e-14
    # piv[k]: the row interchanged with row k at step k (LAPACK getrf, 0-based)
    assert np.all((piv >= np.arange(n)) & (piv < n))
    PA = A.copy()
    for k, p in enumerate(piv):
        PA[[k, p]] = PA[[p, k]]
    L, U = np.tril(LU, -1) + np.eye(n), np.triu(LU)
    assert np.all(np.abs(np.tril(LU, -1)) <= 1.0)  # partial pivoting bounds the multipliers
    assert rel(L @ U, PA) <= 1e-15


def test_solve_needs_pivoting_and_detects_singular(nl):
    """A zero leading entry is solved exactly; an exactly singular matrix returns -1."""
    A = np.array([[0.0, 1.0], [2.0, 0.0]])
    rc, X, _, piv = nl.solve(A, np.array([[3.0], [4.0]]))
    assert rc == 0 and list(piv) == [1, 1]
    assert np.array_equal(X, np.array([[2.0], [3.0]]))
    assert nl.solve(np.array([[1.0, 2.0], [2.0, 4.0]]), np.ones((2, 1)))[0] == -1
    assert nl.solve(np.zeros((3, 3)), np.ones((3, 2)))[0] == -1


# -- nl_psd_factor ---------------------------------------------------------------------------


def test_psd_factor_full_rank(nl):
    """Random SPD 13 x 13 with variances over 8 decades: rank 13, ``F F^T = S`` to 1e-14."""
    rng = np.random.default_rng(4)
    n = 13
    G = rng.standard_normal((n, n))
    d = 10.0 ** rng.uniform(-4, 4, n)
    S = (G @ G.T + n * np.eye(n)) * np.sqrt(np.outer(d, d))
    rank, F, order = nl.psd_factor(S, 1e-12)
    assert rank == n
    assert rel(F @ F.T, S) <= 1e-14
    assert sorted(order) == list(range(n))
    assert order[0] == np.argmax(np.diag(S))  # the largest variance is the first pivot
    # lower triangular in the pivot order
    Fp = F[order]
    assert np.array_equal(np.triu(Fp, 1), np.zeros((n, n)))
    assert np.all(np.diag(Fp) > 0)


def test_psd_factor_rank_deficient(nl):
    """``S = G G^T`` with ``G`` 13 x 5: rank 5, zero columns after it, ``F F^T = S`` to 1e-14."""
    rng = np.random.default_rng(6)
    n, r = 13, 5
    G = rng.standard_normal((n, r))
    S = G @ G.T
    S = 0.5 * (S + S.T)
    rank, F, _ = nl.psd_factor(S, 1e-10)
    assert rank == r
    assert np.array_equal(F[:, r:], np.zeros((n, n - r)))
    assert rel(F @ F.T, S) <= 1e-14
    # a state without variance (a deterministic state) and the zero matrix
    S2 = np.zeros((4, 4))
    S2[np.ix_([0, 2, 3], [0, 2, 3])] = np.array([[4.0, 2.0, 0.0], [2.0, 5.0, 1.0],
                                                  [0.0, 1.0, 3.0]])
    rank2, F2, _ = nl.psd_factor(S2, 1e-12)
    assert rank2 == 3
    assert np.array_equal(F2[1], np.zeros(4))
    assert rel(F2 @ F2.T, S2) <= 1e-15
    rank0, F0, _ = nl.psd_factor(np.zeros((3, 3)), 1e-12)
    assert rank0 == 0 and np.array_equal(F0, np.zeros((3, 3)))


def test_psd_factor_tolerance_and_bad_input(nl):
    """A variance below ``tol * max(diag S)`` is dropped; a non-finite ``S`` returns -1."""
    S = np.diag([1.0, 1e-9, 0.25])
    rank, F, order = nl.psd_factor(S, 1e-6)
    assert rank == 2 and list(order) == [0, 2, 1]  # pivots, then the dropped direction
    assert np.array_equal(F @ F.T, np.diag([1.0, 0.0, 0.25]))
    assert nl.psd_factor(S, 1e-12)[0] == 3
    S[0, 1] = S[1, 0] = np.nan
    F = np.zeros((3, 3))
    assert nl.lib.nl_psd_factor(3, S, F, 1e-12, np.zeros(3), np.zeros(3, dtype=np.intc)) == -1
    assert np.all(np.isnan(F))  # a caller that only checks F sees the failure


# -- nl_zoh and nl_step_covariance -----------------------------------------------------------


def test_zoh_against_cont2discrete(nl):
    """Scaled 8-state mode set with two force inputs: ``cont2discrete(zoh)`` to 1e-13."""
    A = oscillators(F_MODES, Q_MODES, COUPLING)
    D = power_of_two_scaling(F_MODES)
    Dinv = np.diag(1.0 / np.diag(D))
    As = Dinv @ A @ D
    B = np.zeros((8, 2))
    B[1, 0], B[3, 1], B[5, 1] = 1.0, 1.0, 0.3
    Bs = Dinv @ B
    h = 5e-6
    Phi, Gamma = nl.zoh(As, Bs, h)
    Phi_r, Gamma_r, *_ = cont2discrete((As, Bs, np.eye(8), np.zeros((8, 2))), h, method="zoh")
    assert rel(Phi, Phi_r) <= 1e-13
    assert rel(Gamma, Gamma_r) <= 1e-13
    # against the block exponential directly, and Phi against nl_expm of A h alone
    blk = sla.expm(np.block([[As, Bs], [np.zeros((2, 10))]]) * h)
    assert rel(Gamma, blk[:8, 8:]) <= 1e-13
    assert rel(Phi, nl.expm(As * h)) <= 1e-13


def test_zoh_scalar_closed_form(nl):
    """``x' = a x + b u``: ``Phi = e^{a h}``, ``Gamma = b (e^{a h} - 1) / a``."""
    a, b, h = -2.5, 4.0, 0.3
    Phi, Gamma = nl.zoh([[a]], [[b]], h)
    assert abs(Phi[0, 0] - np.exp(a * h)) <= 2e-16 * np.exp(a * h)
    g = b * np.expm1(a * h) / a
    assert abs(Gamma[0, 0] - g) <= 4e-16 * abs(g)


@pytest.mark.parametrize("a", [-3.0, -1e-4, 0.8])
def test_step_covariance_ornstein_uhlenbeck(nl, a):
    """Scalar OU process: ``q = W (e^{2 a h} - 1) / (2 a)`` to 1e-14."""
    w, h = 2.5, 0.1
    q = nl.step_covariance([[a]], [[w]], h)[0, 0]
    exact = w * np.expm1(2 * a * h) / (2 * a)
    assert abs(q - exact) <= 1e-14 * exact


def test_step_covariance_oscillator_set(nl):
    """8-state lightly damped set (scaled): scipy Van Loan to 1e-13, Lyapunov identity 1e-9."""
    A = oscillators(F_MODES, Q_MODES, COUPLING)
    D = power_of_two_scaling(F_MODES)
    Dinv = np.diag(1.0 / np.diag(D))
    As = Dinv @ A @ D
    # thermal force noise on the velocities, plus a correlated part on the pair
    W = np.zeros((8, 8))
    W[np.ix_([1, 3, 5, 7], [1, 3, 5, 7])] = np.array([[2.0, 0.5, 0, 0], [0.5, 1.5, 0, 0],
                                                      [0, 0, 1.0, 0], [0, 0, 0, 0.7]]) * 1e-3
    Ws = Dinv @ W @ Dinv
    h = 2e-6
    Q = nl.step_covariance(As, Ws, h)
    assert np.array_equal(Q, Q.T)
    n = 8
    F = sla.expm(np.block([[-As, Ws], [np.zeros((n, n)), As.T]]) * h)
    Q_r = F[n:, n:].T @ F[:n, n:]
    assert rel(Q, 0.5 * (Q_r + Q_r.T)) <= 1e-13
    # independent: Q = P - Phi P Phi^T with A P + P A^T + W = 0 (cancels ~4 digits here)
    P = sla.solve_continuous_lyapunov(As, -Ws)
    Phi = sla.expm(As * h)
    assert rel(Q, P - Phi @ P @ Phi.T) <= 1e-9
    # and the increment can be sampled: Q is PSD of rank 8 (every state is driven within h)
    rank, Fq, _ = nl.psd_factor(Q, 1e-14)
    assert rank == n
    assert rel(Fq @ Fq.T, Q) <= 1e-14


def test_step_covariance_quadrature(nl):
    """A 2-state oscillator: the Van Loan result equals a Gauss-Legendre quadrature (1e-13)."""
    A = np.array([[0.0, 1.0], [-4.0, -0.4]])
    W = np.array([[0.0, 0.0], [0.0, 1.3]])
    h = 0.7
    Q = nl.step_covariance(A, W, h)
    x, wq = np.polynomial.legendre.leggauss(30)
    s = 0.5 * h * (x + 1)
    ref = sum(0.5 * h * wk * sla.expm(A * sk) @ W @ sla.expm(A.T * sk) for sk, wk in zip(s, wq))
    assert rel(Q, ref) <= 1e-13


# -- compilers -------------------------------------------------------------------------------


def test_compiles_warning_free_host(tmp_path):
    """``cc -std=c99 -O2 -Wall -Wextra -pedantic -Werror -fPIC -c``."""
    cc = shutil.which("cc")
    if cc is None:
        pytest.skip("no C compiler (cc)")
    out = _compile(cc, tmp_path / "native_linalg.o", *WARNINGS, "-fPIC", "-c")
    assert out.returncode == 0 and out.stderr == "", out.stderr


@pytest.mark.skipif(shutil.which("x86_64-w64-mingw32-gcc") is None,
                    reason="MinGW-w64 (x86_64-w64-mingw32-gcc) is not installed")
def test_compiles_warning_free_mingw(tmp_path):
    """``x86_64-w64-mingw32-gcc -std=c99 -O2 -Wall -Wextra -pedantic -Werror -c``."""
    out = _compile("x86_64-w64-mingw32-gcc", tmp_path / "native_linalg.obj", *WARNINGS, "-c")
    assert out.returncode == 0 and out.stderr == "", out.stderr
    assert (tmp_path / "native_linalg.obj").stat().st_size > 0
