/* Dense linear algebra for the native FMUs: row-major double matrices, no allocation (the
 * caller passes the work space), no global state, only +, -, *, / and sqrt / frexp / ldexp,
 * so results are the same on every platform and compiler that keeps IEEE double arithmetic
 * (no -ffast-math, and no contraction into fused multiply-adds: GCC contracts only outside
 * ISO mode, so build with -std=c99 or -ffp-contract=off; the .c file tells clang and MSVC).
 * Outputs must not alias inputs unless a function says otherwise. n = 0 is a no-op.
 */
#ifndef NATIVE_LINALG_H
#define NATIVE_LINALG_H

/* C (n x p) = A (n x m) B (m x p); C must not alias A or B */
void nl_matmul(int n, int m, int p, const double *A, const double *B, double *C);
/* y (n) = A (n x m) x (m); y must not alias x */
void nl_matvec(int n, int m, const double *A, const double *x, double *y);

/* Work space (doubles) nl_expm needs for an n x n matrix: 6 n^2 (0 for n <= 0). */
int nl_expm_work(int n);
/* E = expm(A), n x n (E must not alias A; A is not modified): scaling and squaring with
 * Pade degree 3, 5, 7, 9 or 13 chosen by the 1-norm of A (Higham 2005, Algorithm 2.3; no
 * balancing), s = max(0, ceil(log2(|A|_1 / theta_13))) squarings computed exactly. Relative
 * accuracy ~1e-15 in norm for moderate norms, growing like |A|_1 * 1e-16 for large ones (the
 * conditioning of the exponential; ~1e-13 at |A|_1 = 1e3); a real eigenvalue near
 * +-theta_13 = 5.37 costs up to ~e^5.37 * 1e-16 ~ 5e-14 relative in its own direction. A
 * caller whose states differ in scale by many orders scales them first with an exact
 * power-of-two diagonal similarity. Returns 0, or -1 if A is not finite, the Pade denominator
 * is singular or the result overflows (E then holds garbage). */
int nl_expm(int n, const double *A, double *E, double *work);

/* Solve A X = B in place (A n x n overwritten by its LU factors, B n x m overwritten by X),
 * partial pivoting; piv: n ints. On return P A = L U as in LAPACK's dgetrf (0-based): piv[k]
 * is the row interchanged with row k at step k, A holds L below the diagonal (unit diagonal
 * not stored) and U on and above it. Returns 0, or -1 if A is singular (an exactly zero
 * pivot, or a non-finite one); A and B are then partly overwritten. */
int nl_solve(int n, int m, double *A, double *B, int *piv);

/* F (n x n) with F F^T = S for a symmetric positive semi-definite S (n x n): the Cholesky
 * factor with diagonal pivoting (the largest remaining variance first); a pivot (remaining
 * variance) at or below tol * max(diag S), or not positive, ends the factorisation and the
 * remaining directions (numerically zero variance) get zero columns: columns rank .. n-1 of
 * F are zero. The rows of F are in the original order (F F^T = S with no permutation; F is
 * lower triangular in the pivot order, not in the original one). Only the symmetric part
 * (S + S^T) / 2 is read. Returns the rank, or -1 (F all NaN) if S has a non-finite entry.
 * work: n doubles + n ints given as iwork; on return iwork[0 .. rank-1] is the pivot order
 * (original indices), iwork[rank .. n-1] the dropped ones. */
int nl_psd_factor(int n, const double *S, double *F, double tol, double *work, int *iwork);

/* Zero-order-hold discretisation: [[Phi, Gamma], [0, I]] = expm(h [[A, B], [0, 0]]),
 * A n x n, B n x m (m = 0 allowed: Phi only); work: nl_expm_work(n + m) + 2 (n + m)^2
 * doubles. Returns 0, or -1 as nl_expm. */
int nl_zoh(int n, int m, const double *A, const double *B, double h, double *Phi,
           double *Gamma, double *work);
/* Covariance of the exact noise increment over h (Van Loan):
 * Q = int_0^h expm(A s) W expm(A^T s) ds for the white-noise intensity W (n x n, symmetric);
 * expm(h [[-A, W], [0, A^T]]) = [[F11, F12], [0, F22]], Q = F22^T F12 (F22 = expm(A^T h)).
 * work: nl_expm_work(2 n) + 8 n^2 doubles. Q is returned symmetrised ((Q + Q^T) / 2, exactly
 * symmetric). Returns 0, or -1 as nl_expm. */
int nl_step_covariance(int n, const double *A, const double *W, double h, double *Q,
                       double *work);

#endif
