"""The unique factor ``F`` with ``F F^T = Q`` that every seeded noise draw uses.

A seeded noise realisation is ``F z`` with unit normals ``z``: it is a function of the seed and
of the covariance only if ``F`` is a function of the covariance only. An eigendecomposition
``F = V sqrt(Lambda)`` is not: the eigenvectors of a covariance with repeated eigenvalues (the
two tilts of a symmetric device, the identical filters of the sense channels, a noise source
switched off) are any basis of the eigenspace, and which basis a LAPACK kernel returns decides
the draw. The factor here is the Cholesky factor, lower triangular with a non-negative
diagonal, which is unique for a positive-definite covariance and depends continuously on it,
with two rules for the directions that carry no noise:

* **structural zeros**: the states outside ``support`` (by default those with an exactly zero
  variance; :func:`noise_support` gives the states a noise input can reach at all, from the
  sparsity of the system) get exactly zero rows and columns, whatever rounding left in ``Q``;
* **singular directions**: a pivot (the variance of a state given the states before it) at or
  below :data:`PIVOT_FLOOR` times that state's variance is taken as zero: its column is zero
  and the later states keep their residual covariance. Such a pivot is rounding on a direction
  that is singular in exact arithmetic; it never raises.

The elimination is written with numpy's element-wise operations only (no BLAS, no LAPACK): each
operation is correctly rounded, so the factor of a given ``Q`` is the same to the last bit on
every processor and BLAS kernel. What kernels still change is ``Q`` itself, in its last bits
when it is computed stably (Van Loan's exponential for a step,
:func:`~reduced_order.models.noise.step_covariance`; the stationary covariance of
:meth:`~reduced_order.models.sensor.SensorStepper.initial_state`), and the factor, being
continuous, passes that on unamplified beyond the covariance's own conditioning. numpy only
(vendored into the FMUs).
"""

from __future__ import annotations

import numpy as np

__all__ = ["PIVOT_FLOOR", "covariance_factor", "noise_support"]

#: relative pivot (conditional variance / variance) at or below which a direction is singular:
#: rounding leaves about ``n eps`` (1e-15 to 1e-14, of either sign) on a singular direction, and
#: the smallest relative pivot of the project's covariances is 3e-6 (the baseband sensor's
#: covariance over a 0.1 ms step in force rebalance), so neither comes near the floor
PIVOT_FLOOR = 1e-10


def noise_support(A: np.ndarray, B: np.ndarray) -> np.ndarray:
    """The states that the noise of ``x' = A x + B w`` can reach, from the sparsity pattern.

    A state is reached if a nonzero entry of ``B`` drives it, or if a nonzero entry of ``A``
    couples it to a reached state. The pattern, not the values, decides: a covariance of the
    system (over a step or stationary) is exactly zero in the rows and columns of the other
    states, and :func:`covariance_factor` gives them zero columns.

    Parameters
    ----------
    A : ndarray, shape (n, n)
        State matrix [1/s] (or its exponential: the pattern is what counts).
    B : ndarray, shape (n, m)
        Noise input matrix [state units s^-1/2, for unit white noises ``w``].

    Returns
    -------
    ndarray of bool, shape (n,)
        True for the states the noise reaches.

    Examples
    --------
    >>> A = np.array([[-1.0, 0.0, 0.0], [2.0, -1.0, 0.0], [0.0, 0.0, -1.0]])
    >>> noise_support(A, np.array([[1.0], [0.0], [0.0]])).tolist()
    [True, True, False]
    """
    coupled = np.asarray(A) != 0.0
    reached = np.any(np.asarray(B) != 0.0, axis=1)
    new = reached
    while new.any():
        new = np.any(coupled[:, new], axis=1) & ~reached
        reached = reached | new
    return reached


def covariance_factor(Q: np.ndarray, support: np.ndarray | None = None) -> np.ndarray:
    """The lower-triangular ``F`` with ``F F^T = Q`` (Cholesky, semi-definite ``Q`` allowed).

    Unique: the Cholesky factor of the positive-definite part of ``Q``, in the order of the
    states, with a non-negative diagonal; the states outside ``support`` and the singular
    directions get zero columns (module docstring). The result does not depend on the
    processor, the BLAS kernel or the thread count, and is invariant under a diagonal scaling
    of ``Q`` by powers of two (``F`` scales with it).

    Parameters
    ----------
    Q : ndarray, shape (n, n)
        Symmetric positive semi-definite covariance [state units^2]; only its symmetric part
        ``(Q + Q^T) / 2`` is used.
    support : ndarray of bool, shape (n,), optional
        The states that carry noise (e.g. :func:`noise_support`); the rows and columns of the
        others are taken as zero. Default: the states with a nonzero variance ``Q_jj``.

    Returns
    -------
    ndarray, shape (n, n)
        ``F`` [state units], lower triangular, with exactly zero columns for the states outside
        ``support`` and for the singular directions.

    Raises
    ------
    ValueError
        If ``Q`` is not a finite square matrix or ``support`` does not fit it.

    Examples
    --------
    >>> Q = np.array([[4.0, 2.0, 0.0], [2.0, 2.0, 0.0], [0.0, 0.0, 0.0]])
    >>> covariance_factor(Q).tolist()
    [[2.0, 0.0, 0.0], [1.0, 1.0, 0.0], [0.0, 0.0, 0.0]]
    >>> covariance_factor(np.ones((2, 2))).tolist()  # rank one: the second pivot is zero
    [[1.0, 0.0], [1.0, 0.0]]
    """
    Q = np.asarray(Q, dtype=float)
    if Q.ndim != 2 or Q.shape[0] != Q.shape[1] or not np.all(np.isfinite(Q)):
        raise ValueError(f"the covariance must be a finite square matrix (got shape {Q.shape})")
    n = Q.shape[0]
    diag = np.diag(Q).copy()
    keep = diag != 0.0 if support is None else np.asarray(support, dtype=bool)
    if keep.shape != (n,):
        raise ValueError(f"support must have {n} entries (got shape {keep.shape})")
    idx = np.flatnonzero(keep)
    F = np.zeros((n, n))
    # the Schur complement of the states eliminated so far, on the support (symmetric: the
    # rank-one updates below keep it symmetric to the last bit, a*b == b*a)
    S = 0.5 * (Q[np.ix_(idx, idx)] + Q[np.ix_(idx, idx)].T)
    L = np.zeros_like(S)
    floor = PIVOT_FLOOR * np.maximum(np.diag(S), 0.0)
    for j in range(idx.size):
        pivot = S[j, j]
        if not pivot > floor[j]:  # a singular direction (also rounding below zero)
            continue
        root = np.sqrt(pivot)
        col = S[j + 1:, j] / root
        L[j, j] = root
        L[j + 1:, j] = col
        S[j + 1:, j + 1:] -= np.multiply.outer(col, col)
    F[np.ix_(idx, idx)] = L
    return F
