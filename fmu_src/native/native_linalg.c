/* Dense linear algebra for the native FMUs (declarations and contracts: native_linalg.h).
 *
 * Row-major double matrices, no allocation, no global state. Every result is a fixed sequence
 * of IEEE double +, -, *, / and sqrt, so it does not depend on the platform as long as the
 * compiler neither reassociates (-ffast-math) nor contracts a * b + c into a fused
 * multiply-add. GCC contracts only outside ISO mode (build with -std=c99, or pass
 * -ffp-contract=off); clang and MSVC are told here.
 */
#if defined(__clang__)
#pragma STDC FP_CONTRACT OFF
#elif defined(_MSC_VER)
#pragma fp_contract(off)
#endif

#include "native_linalg.h"

#include <float.h>
#include <math.h>
#include <stddef.h>
#include <string.h>

/* ---------------------------------------------------------------------------------------- */
/* products                                                                                  */

void nl_matmul(int n, int m, int p, const double *A, const double *B, double *C)
{
    int i, j, k;
    for (i = 0; i < n; ++i) {
        double *c = C + (size_t)i * (size_t)p;
        const double *a = A + (size_t)i * (size_t)m;
        for (j = 0; j < p; ++j)
            c[j] = 0.0;
        /* i-k-j order: the inner loop runs along rows of B and C (contiguous) */
        for (k = 0; k < m; ++k) {
            const double aik = a[k];
            const double *b = B + (size_t)k * (size_t)p;
            for (j = 0; j < p; ++j)
                c[j] += aik * b[j];
        }
    }
}

void nl_matvec(int n, int m, const double *A, const double *x, double *y)
{
    int i, k;
    for (i = 0; i < n; ++i) {
        const double *a = A + (size_t)i * (size_t)m;
        double acc = 0.0;
        for (k = 0; k < m; ++k)
            acc += a[k] * x[k];
        y[i] = acc;
    }
}

/* ---------------------------------------------------------------------------------------- */
/* helpers                                                                                   */

static int all_finite(size_t count, const double *x)
{
    size_t i;
    for (i = 0; i < count; ++i)
        if (!(fabs(x[i]) <= DBL_MAX)) /* false for +-inf and NaN */
            return 0;
    return 1;
}

/* max over columns of the sum of |a_ij| */
static double norm1(int n, const double *A)
{
    double best = 0.0;
    int i, j;
    for (j = 0; j < n; ++j) {
        double col = 0.0;
        for (i = 0; i < n; ++i)
            col += fabs(A[(size_t)i * (size_t)n + (size_t)j]);
        if (col > best)
            best = col;
    }
    return best;
}

/* Gaussian elimination with partial pivoting on A X = B; the row interchanges are applied to
 * B as they happen, so no pivot vector is needed to finish the solve (piv may be NULL). */
static int lu_solve(int n, int m, double *A, double *B, int *piv)
{
    const size_t un = (size_t)n, um = (size_t)m;
    int i, j, k;
    for (k = 0; k < n; ++k) {
        double *ak = A + (size_t)k * un;
        double *bk = B + (size_t)k * um;
        double amax = fabs(ak[k]);
        int p = k;
        for (i = k + 1; i < n; ++i) {
            const double v = fabs(A[(size_t)i * un + (size_t)k]);
            if (v > amax) {
                amax = v;
                p = i;
            }
        }
        if (!(amax > 0.0) || !(amax <= DBL_MAX)) /* zero, NaN or infinite pivot */
            return -1;
        if (piv != NULL)
            piv[k] = p;
        if (p != k) {
            double *ap = A + (size_t)p * un;
            double *bp = B + (size_t)p * um;
            for (j = 0; j < n; ++j) {
                const double t = ak[j];
                ak[j] = ap[j];
                ap[j] = t;
            }
            for (j = 0; j < m; ++j) {
                const double t = bk[j];
                bk[j] = bp[j];
                bp[j] = t;
            }
        }
        for (i = k + 1; i < n; ++i) {
            double *ai = A + (size_t)i * un;
            double *bi = B + (size_t)i * um;
            const double l = ai[k] / ak[k];
            ai[k] = l;
            for (j = k + 1; j < n; ++j)
                ai[j] -= l * ak[j];
            for (j = 0; j < m; ++j)
                bi[j] -= l * bk[j];
        }
    }
    /* back substitution, one row of X at a time */
    for (i = n - 1; i >= 0; --i) {
        const double *ai = A + (size_t)i * un;
        double *bi = B + (size_t)i * um;
        for (k = i + 1; k < n; ++k) {
            const double aik = ai[k];
            const double *bk = B + (size_t)k * um;
            for (j = 0; j < m; ++j)
                bi[j] -= aik * bk[j];
        }
        for (j = 0; j < m; ++j)
            bi[j] /= ai[i];
    }
    return 0;
}

int nl_solve(int n, int m, double *A, double *B, int *piv)
{
    if (n < 0 || m < 0)
        return -1;
    return lu_solve(n, m, A, B, piv);
}

/* ---------------------------------------------------------------------------------------- */
/* matrix exponential: Higham, "The scaling and squaring method for the matrix exponential  */
/* revisited", SIAM J. Matrix Anal. Appl. 26 (2005) 1179-1193, Algorithm 2.3                 */

/* 1-norm bounds up to which the [m/m] Pade approximant has backward error <= 2^-53 */
static const double THETA3 = 1.495585217958292e-2;
static const double THETA5 = 2.539398330063230e-1;
static const double THETA7 = 9.504178996162932e-1;
static const double THETA9 = 2.097847961257068e0;
static const double THETA13 = 5.371920351148152e0;

/* coefficients b_0 .. b_m of the [m/m] Pade numerator, b_k proportional to
 * (2m - k)! m! / ((2m)! k! (m - k)!) and scaled to integers with b_m = 1 (all exact doubles);
 * the denominator has (-1)^k b_k */
static const double PADE3[4] = {120.0, 60.0, 12.0, 1.0};
static const double PADE5[6] = {30240.0, 15120.0, 3360.0, 420.0, 30.0, 1.0};
static const double PADE7[8] = {17297280.0, 8648640.0, 1995840.0, 277200.0,
                                25200.0,    1512.0,    56.0,      1.0};
static const double PADE9[10] = {17643225600.0, 8821612800.0, 2075673600.0, 302702400.0,
                                 30270240.0,    2162160.0,    110880.0,     3960.0,
                                 90.0,          1.0};
static const double PADE13[14] = {64764752532480000.0, 32382376266240000.0, 7771770303897600.0,
                                  1187353796428800.0,  129060195264000.0,   10559470521600.0,
                                  670442572800.0,      33522128640.0,       1323241920.0,
                                  40840800.0,          960960.0,            16380.0,
                                  182.0,               1.0};

int nl_expm_work(int n)
{
    return n > 0 ? 6 * n * n : 0;
}

/* The smallest s >= 0 with nrm <= THETA13 * 2^s, i.e. max(0, ceil(log2(nrm / THETA13))) in
 * exact arithmetic: frexp gives the candidate, exact comparisons against THETA13 * 2^s (an
 * ldexp, exact) correct the one rounding of the division. nrm is finite. */
static int squarings(double nrm)
{
    int e, s;
    if (nrm <= THETA13)
        return 0;
    (void)frexp(nrm / THETA13, &e); /* 2^(e-1) <= ratio < 2^e */
    s = e;
    while (s > 0 && nrm <= ldexp(THETA13, s - 1))
        --s;
    while (nrm > ldexp(THETA13, s))
        ++s;
    return s;
}

/* T = c0 I + c2 X2 (+ c4 X4) (+ c6 X6) (+ c8 X8): the even sums of the Pade polynomials;
 * a NULL matrix with its coefficient is skipped */
static void poly_even(int n, double *T, double c0, double c2, const double *X2, double c4,
                      const double *X4, double c6, const double *X6, double c8, const double *X8)
{
    const size_t un = (size_t)n, nn = un * un;
    size_t q;
    for (q = 0; q < nn; ++q) {
        double t = c2 * X2[q];
        if (X4 != NULL)
            t += c4 * X4[q];
        if (X6 != NULL)
            t += c6 * X6[q];
        if (X8 != NULL)
            t += c8 * X8[q];
        T[q] = t;
    }
    for (q = 0; q < un; ++q)
        T[q * un + q] += c0;
}

int nl_expm(int n, const double *A, double *E, double *work)
{
    const size_t un = (size_t)n, nn = un * un;
    double *X, *A2, *A4, *A6, *V, *T;
    const double *As = A;
    double *Ub, *Vb, *Qb, *cur, *spare;
    double nrm;
    int s = 0, i;
    size_t q;

    if (n <= 0)
        return n == 0 ? 0 : -1;
    if (!all_finite(nn, A))
        return -1;
    nrm = norm1(n, A);
    if (!(nrm <= DBL_MAX)) /* the column sums overflow: so would the result */
        return -1;

    X = work;
    A2 = X + nn;
    A4 = A2 + nn;
    A6 = A4 + nn;
    V = A6 + nn;
    T = V + nn;

    if (nrm > THETA9) {
        s = squarings(nrm);
        if (s > 0) {
            const double f = ldexp(1.0, -s); /* s <= 1022 here: a normal power of two */
            for (q = 0; q < nn; ++q)
                X[q] = A[q] * f;
            As = X;
        }
    }
    nl_matmul(n, n, n, As, As, A2);

    if (nrm <= THETA3) {
        const double *b = PADE3;
        poly_even(n, T, b[1], b[3], A2, 0.0, NULL, 0.0, NULL, 0.0, NULL);
        nl_matmul(n, n, n, A, T, A4);
        poly_even(n, V, b[0], b[2], A2, 0.0, NULL, 0.0, NULL, 0.0, NULL);
        Ub = A4;
        Vb = V;
    } else if (nrm <= THETA5) {
        const double *b = PADE5;
        nl_matmul(n, n, n, A2, A2, A4);
        poly_even(n, T, b[1], b[3], A2, b[5], A4, 0.0, NULL, 0.0, NULL);
        nl_matmul(n, n, n, A, T, A6);
        poly_even(n, V, b[0], b[2], A2, b[4], A4, 0.0, NULL, 0.0, NULL);
        Ub = A6;
        Vb = V;
    } else if (nrm <= THETA7) {
        const double *b = PADE7;
        nl_matmul(n, n, n, A2, A2, A4);
        nl_matmul(n, n, n, A2, A4, A6);
        poly_even(n, T, b[1], b[3], A2, b[5], A4, b[7], A6, 0.0, NULL);
        nl_matmul(n, n, n, A, T, E);
        poly_even(n, V, b[0], b[2], A2, b[4], A4, b[6], A6, 0.0, NULL);
        Ub = E;
        Vb = V;
    } else if (nrm <= THETA9) {
        const double *b = PADE9;
        nl_matmul(n, n, n, A2, A2, A4);
        nl_matmul(n, n, n, A2, A4, A6);
        nl_matmul(n, n, n, A4, A4, X); /* A^8: X is free, there is no scaling */
        poly_even(n, T, b[1], b[3], A2, b[5], A4, b[7], A6, b[9], X);
        nl_matmul(n, n, n, A, T, E);
        poly_even(n, V, b[0], b[2], A2, b[4], A4, b[6], A6, b[8], X);
        Ub = E;
        Vb = V;
    } else {
        const double *b = PADE13;
        nl_matmul(n, n, n, A2, A2, A4);
        nl_matmul(n, n, n, A2, A4, A6);
        /* U = As [A6 (b13 A6 + b11 A4 + b9 A2) + b7 A6 + b5 A4 + b3 A2 + b1 I] */
        for (q = 0; q < nn; ++q)
            T[q] = b[13] * A6[q] + b[11] * A4[q] + b[9] * A2[q];
        nl_matmul(n, n, n, A6, T, E);
        for (q = 0; q < nn; ++q)
            E[q] += b[7] * A6[q] + b[5] * A4[q] + b[3] * A2[q];
        for (q = 0; q < un; ++q)
            E[q * un + q] += b[1];
        nl_matmul(n, n, n, As, E, T);
        /* V = A6 (b12 A6 + b10 A4 + b8 A2) + b6 A6 + b4 A4 + b2 A2 + b0 I */
        for (q = 0; q < nn; ++q)
            V[q] = b[12] * A6[q] + b[10] * A4[q] + b[8] * A2[q];
        nl_matmul(n, n, n, A6, V, E);
        for (q = 0; q < nn; ++q)
            E[q] += b[6] * A6[q] + b[4] * A4[q] + b[2] * A2[q];
        for (q = 0; q < un; ++q)
            E[q * un + q] += b[0];
        Ub = T;
        Vb = E;
    }

    /* numerator P = V + U into E, denominator Q = V - U into whichever of the two buffers is
     * not E (element by element, so in place is fine) */
    Qb = (Ub != E) ? Ub : Vb;
    for (q = 0; q < nn; ++q) {
        const double u = Ub[q], v = Vb[q];
        E[q] = v + u;
        Qb[q] = v - u;
    }
    if (lu_solve(n, n, Qb, E, NULL) != 0)
        return -1;

    /* undo the scaling: s squarings, alternating between E and A2 (free now) */
    cur = E;
    spare = A2;
    for (i = 0; i < s; ++i) {
        double *t;
        nl_matmul(n, n, n, cur, cur, spare);
        t = cur;
        cur = spare;
        spare = t;
    }
    if (cur != E)
        memcpy(E, cur, nn * sizeof *E);
    return all_finite(nn, E) ? 0 : -1;
}

/* ---------------------------------------------------------------------------------------- */
/* positive semi-definite factor                                                             */

int nl_psd_factor(int n, const double *S, double *F, double tol, double *work, int *iwork)
{
    const size_t un = (size_t)n, nn = un * un;
    double *d = work;    /* the diagonal of the Schur complement still to factorise */
    int *perm = iwork;   /* perm[0..k-1]: the pivots so far, perm[k..n-1]: the rest */
    double dmax = 0.0, thr;
    int i, k, l, rank = 0;
    size_t q;

    if (n <= 0)
        return n == 0 ? 0 : -1;
    if (!all_finite(nn, S)) {
        for (q = 0; q < nn; ++q) /* so a caller that only looks at F sees it too */
            F[q] = NAN;
        return -1;
    }
    for (q = 0; q < nn; ++q)
        F[q] = 0.0;
    for (i = 0; i < n; ++i) {
        d[i] = S[(size_t)i * un + (size_t)i];
        perm[i] = i;
        if (d[i] > dmax)
            dmax = d[i];
    }
    thr = tol * dmax;

    /* F is built with rows in the original order: column k holds step k of the pivoted
     * Cholesky factorisation, with zeros in the rows pivoted before step k; so F F^T = S
     * without any permutation (F is lower triangular in the pivot order perm). */
    for (k = 0; k < n; ++k) {
        int jbest = k, p;
        double piv;
        double *fp;
        for (i = k + 1; i < n; ++i)
            if (d[perm[i]] > d[perm[jbest]])
                jbest = i;
        p = perm[jbest];
        if (!(d[p] > thr) || !(d[p] > 0.0))
            break; /* the rest has (numerically) zero variance: zero columns */
        perm[jbest] = perm[k];
        perm[k] = p;
        piv = sqrt(d[p]);
        fp = F + (size_t)p * un;
        fp[k] = piv;
        for (i = k + 1; i < n; ++i) {
            const int r = perm[i];
            double *fr = F + (size_t)r * un;
            /* the symmetric part of S, so a slightly asymmetric S is read consistently */
            double acc = 0.5 * (S[(size_t)r * un + (size_t)p] + S[(size_t)p * un + (size_t)r]);
            for (l = 0; l < k; ++l)
                acc -= fr[l] * fp[l];
            acc /= piv;
            fr[k] = acc;
            d[r] -= acc * acc;
        }
        rank = k + 1;
    }
    return rank;
}

/* ---------------------------------------------------------------------------------------- */
/* discretisation                                                                            */

int nl_zoh(int n, int m, const double *A, const double *B, double h, double *Phi,
           double *Gamma, double *work)
{
    const int N = n + m;
    const size_t un = (size_t)n, um = (size_t)m, uN = (size_t)N, NN = uN * uN;
    double *M = work, *E = work + NN, *w = E + NN;
    size_t i, j;

    if (n < 0 || m < 0)
        return -1;
    if (n == 0)
        return 0;
    /* M = h [[A, B], [0, 0]] */
    for (i = 0; i < NN; ++i)
        M[i] = 0.0;
    for (i = 0; i < un; ++i) {
        for (j = 0; j < un; ++j)
            M[i * uN + j] = h * A[i * un + j];
        for (j = 0; j < um; ++j)
            M[i * uN + un + j] = h * B[i * um + j];
    }
    if (nl_expm(N, M, E, w) != 0)
        return -1;
    for (i = 0; i < un; ++i) {
        for (j = 0; j < un; ++j)
            Phi[i * un + j] = E[i * uN + j];
        for (j = 0; j < um; ++j)
            Gamma[i * um + j] = E[i * uN + un + j];
    }
    return 0;
}

int nl_step_covariance(int n, const double *A, const double *W, double h, double *Q,
                       double *work)
{
    const size_t un = (size_t)n, uN = 2 * un, NN = uN * uN;
    double *M = work, *E = work + NN, *w = E + NN;
    size_t i, j, k;

    if (n < 0)
        return -1;
    if (n == 0)
        return 0;
    /* M = h [[-A, W], [0, A^T]] */
    for (i = 0; i < un; ++i) {
        for (j = 0; j < un; ++j) {
            M[i * uN + j] = -(h * A[i * un + j]);
            M[i * uN + un + j] = h * W[i * un + j];
            M[(un + i) * uN + j] = 0.0;
            M[(un + i) * uN + un + j] = h * A[j * un + i];
        }
    }
    if (nl_expm(2 * n, M, E, w) != 0)
        return -1;
    /* expm(M) = [[F11, F12], [0, F22]] with F22 = expm(A^T h): Q = F22^T F12 */
    for (i = 0; i < un; ++i) {
        double *qi = Q + i * un;
        for (j = 0; j < un; ++j)
            qi[j] = 0.0;
        for (k = 0; k < un; ++k) {
            const double f22ki = E[(un + k) * uN + un + i];
            const double *f12k = E + k * uN + un;
            for (j = 0; j < un; ++j)
                qi[j] += f22ki * f12k[j];
        }
    }
    for (i = 0; i < un; ++i) {
        for (j = i + 1; j < un; ++j) {
            const double v = 0.5 * (Q[i * un + j] + Q[j * un + i]);
            Q[i * un + j] = v;
            Q[j * un + i] = v;
        }
    }
    return 0;
}
