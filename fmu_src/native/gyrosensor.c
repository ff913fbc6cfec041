/* GyroSensor.fmu, native: the baseband sensor model (reduced_order/models/sensor.py) stepped
 * exactly, with no Python at run time.
 *
 * The build (gyrosensor_data.py) writes the continuous-time model x' = A x + B_u u + B_w w,
 * y = C x of sensor_model as an affine function of a coefficient vector p:
 * A = sum_k p_k A_k (p_0 = 1), likewise B_u, C and the noise intensity W = B_w B_w^T, sparse,
 * one set per sense mode (force_rebalance false / true), and checks it against sensor_model.
 * At initialisation this file computes p from the run-time parameters (the carrier is the PLL's
 * lock frequency, found with scipy's Brent method on the same function as lock_frequency;
 * the damping from the quality factors, the damping axis and the drive-tilt couplings; the
 * calibrations at the setpoint; the gains, cut-offs and noise intensities), appends the 1/f
 * processes of the sense
 * readout (models/flicker.py), checks the loops' stability from the eigenvalues (Hessenberg
 * QR) as SensorModel.unstable_loop does, and draws the stationary initial state
 * (SensorStepper.initial_state: the Lyapunov solution by exact doubling of the step
 * covariance). Per step size (memoised, GS_MEMO sizes, round robin) it forms
 * SensorStepper.matrix: one matrix exponential of the model augmented with the rate inputs,
 * their ramp and the rotating inertial forcing 2 J W' e^{-j phi(t)}, and the noise covariance
 * of the step (Van Loan over h / 2^k, then k doublings) with its factor, and keeps the
 * nonzero entries of [Phi G F] by rows. A step is then x <- Phi x + G v + F z: no matrix
 * exponential, no allocation. The states are balanced by exact powers of two; an integrator of
 * zero gain (agc_ki or fr_ki 0) keeps its value exactly.
 *
 * The die temperature (input die_temperature [K]) sets the mechanics (the device scaled by
 * similarity, native_temperature.h: each baked entry times e^a s^b with its baked powers, the
 * damping scaled in the coefficients), the Brownian noise temperature and so the lock
 * frequency; the calibrations stay those of the design's reference temperature. The model is
 * built at the input's value at initialisation and rebuilt at the start of a step whenever the
 * input differs from the temperature of the model in use by more than GS_TEMPERATURE_STEP
 * (held in between): the state vector carries over, the noise stream continues, and the drive
 * phase at t = 0 moves so that the phase at the switch is continuous. The temperature of the
 * model in use and that phase are part of the dynamic state; the model in memory is a memo of
 * them (rebuilt when a restored state or a rejected step changes them).
 *
 * geometric_nonlinearity (sensor_model with the design's stretching terms, baked as GS_NL_*):
 * at initialisation the operating point of the run-time drive_amplitude_setpoint
 * (models/operating_point.py, the same Gauss-Legendre quadratures of the drive orbit: its
 * peak, the exact period's ratio f_D(a) / f_D(0), the cycle mean and 2 f_D parts of the tilt
 * and bounce stiffening), which depends on the terms and the amplitude only. Each model (at
 * each die temperature) then has the diagonal stiffness K_ii (1 + s_i) of operating_model
 * (so the lock frequency is near f_D(a)) and the 2 f_D modulation as the coupling of each
 * envelope with its conjugate: the coefficients stiff_* and mod_*, 0 without the option. A
 * calibration of 0 is the nominal device's harmonic-balance calibration at w_D(a). A setpoint
 * outside the terms' range, or one at which the tilt (of the nominal device, or of the device
 * at the die temperature) is in the parametric resonance of its modulation, fails
 * initialisation naming drive_amplitude_setpoint (a rebuild then rejects the step).
 *
 * Units: SI throughout (rad, rad/s, s, N m, K); states in the units of sensor_model.
 */
#include <float.h>
#include <math.h>
#include <stddef.h>
#include <string.h>

#include "native_damping.h"
#include "native_linalg.h"
#include "native_model.h"
#include "native_temperature.h"

/* ---------------------------------------------------------------- baked data ------------ */
/* GyroSensor_data.c (fmu_src/native/gyrosensor_data.py, gyro_sensor_data) */
extern const int GS_DRIVE_LPF_ORDER, GS_LPF_ORDER, GS_SENSE_LPF_START, GS_N_COEFFICIENTS;
extern const double GS_SENSE_B[];                  /* the sense filter's input, per rad/s */
extern const double GS_DEVICE_M[], GS_DEVICE_K[];  /* 4 x 4 [kg m^2 ..., N m/rad ...] */
extern const double GS_LOCK_W0;                    /* drive natural frequency [rad/s] */
extern const double GS_CRITICAL[];                 /* omega_i M_i [N m s/rad, N s/m] */
extern const double GS_CAL_W, GS_CAL_K33, GS_CAL_M33, GS_G; /* nominal calibration */
extern const double GS_H_ADC;                      /* ADC sample interval [s] */
extern const double GS_KICK[];                     /* 2 J, 8 x 3, at the reference */
extern const double GS_KICK_S_POWER[];             /* the power of s of each entry of 2 J */
extern const double GS_TEMPERATURE_STEP;           /* rebuild beyond this change [K] */
extern const double GS_GROWTH_LIMIT, GS_BOLTZMANN; /* [1/s], [J/K] */
extern const double GS_FLICKER_LO_HZ, GS_FLICKER_HI_HZ;
extern const int GS_OL_NC, GS_OL_A_NNZ, GS_OL_B_NNZ, GS_OL_C_NNZ, GS_OL_W_NNZ;
extern const double GS_OL_DRIVE_LOOP[], GS_OL_A[], GS_OL_B[], GS_OL_C[], GS_OL_W[];
extern const int GS_FR_NC, GS_FR_A_NNZ, GS_FR_B_NNZ, GS_FR_C_NNZ, GS_FR_W_NNZ;
extern const double GS_FR_DRIVE_LOOP[], GS_FR_A[], GS_FR_B[], GS_FR_C[], GS_FR_W[];
/* geometric_nonlinearity: the design's stretching terms (models/geometric_nonlinearity.py:
 * K1, K3, ... of the drive torque, t_j and b_j of the tilt and bounce stiffening, their range)
 * and the Gauss-Legendre nodes and weights on [-1, 1] of the orbit's quadratures */
extern const double GS_NL_THETA_MAX;
extern const int GS_NL_N_TORQUE, GS_NL_N_TILT, GS_NL_N_BOUNCE, GS_GL_N;
extern const double GS_NL_TORQUE[], GS_NL_TILT[], GS_NL_BOUNCE[], GS_GL_X[], GS_GL_W[];

/* the coefficients p_k, in the order of gyrosensor_data.COEFFICIENTS */
enum {
    P_ONE, P_CARRIER, P_C_DRIVE, P_C_TILT_22, P_C_TILT_23, P_C_TILT_33, P_C_BOUNCE,
    P_C_DRIVE_TILT_2, P_C_DRIVE_TILT_3, P_CORIOLIS,
    P_AGC_KP, P_AGC_KI, P_AGC_KP_A, P_AGC_KI_A, P_DRIVE_LPF_W, P_LPF_W, P_FR_KP, P_FR_KI,
    P_INV_SF, P_FR_KP_K, P_INV_K, P_KT_C_DRIVE, P_KT_C_TILT_22, P_KT_C_TILT_23, P_KT_C_TILT_33,
    P_KT_C_BOUNCE, P_KT_C_DRIVE_TILT_2, P_KT_C_DRIVE_TILT_3, P_READOUT_DRIVE, P_READOUT_SENSE,
    P_STIFF_DRIVE, P_STIFF_TILT, P_STIFF_BOUNCE, P_MOD_TILT, P_MOD_BOUNCE,
    N_COEFFICIENTS
};
#define N_DAMPING 7 /* damping entries c_drive ... c_drive_tilt_3 */
/* their positions in the 4 x 4 damping matrix (row-major) */
static const int DAMPING_POS[N_DAMPING] = {0, 5, 6, 10, 15, 1, 2};

#define GS_PI 3.141592653589793
#define GS_TWO_PI (2.0 * GS_PI)
#define GS_OUTPUTS 7
#define GS_INPUTS 4          /* rate_1..3 and the constant drive */
#define GS_NU 13             /* step inputs: rates 3, 1, ramp 3, inertial 6 */
#define GS_MECH 16           /* mechanical envelope states (re, im) x (q, q') x 4 */
#define GS_MEMO 8            /* step sizes kept */
#define GS_QR_ITERATIONS 60  /* QR iterations per eigenvalue */
#define GS_MAX_DOUBLINGS 160 /* stationary covariance: up to 2^160 times the first step */
#define GS_PIVOT_FLOOR 1e-10 /* covariance factor: models/covariance.py PIVOT_FLOOR */
#define GS_MAX_FLICKER 16    /* 1/f processes per channel at most */
#define GS_ENTRY 6           /* a baked entry: (k, row, col, value, power of e, power of s) */
#define GS_GL_MAX 64         /* Gauss-Legendre nodes at most */
#define GS_PEAK_TOLERANCE 1e-15 /* the orbit's peak: operating_point._PEAK_TOLERANCE ... */
#define GS_PEAK_ITERATIONS 100  /* ... and _PEAK_ITERATIONS */
/* the dynamic state after x (n): the previous rate sample (3), whether there is one, the
 * temperature of the model in use [K] and the drive phase at t = 0 of that model [rad] */
#define DYN_BEFORE 0
#define DYN_TEMPERATURE 4
#define DYN_PHASE 5
#define N_DYN_EXTRA 6

static const char *const INPUT_NAMES[3] = {"rate_1", "rate_2", "rate_3"};
static const char *const OUTPUT_NAMES[GS_OUTPUTS] = {
    "rate_2_est", "rate_3_est", "quadrature_2_est", "quadrature_3_est", "drive_amplitude",
    "angle_2_increment", "angle_3_increment"};

/* the operating point of the tethers' stretching at the setpoint (models/operating_point.py):
 * what depends on the terms and the amplitude only, not on the device's temperature */
typedef struct {
    double amplitude;     /* a: the fundamental of theta_1 [rad] */
    double peak;          /* A: the orbit's peak [rad] */
    double ratio;         /* f_D(A) / f_D(0) [1] */
    double t_mean, t_2;   /* tilt: mean stiffening and -cos(2 phi) amplitude [1] */
    double b_mean, b_2;   /* bounce likewise [1] */
} OperatingPoint;

/* one sense mode's baked model */
typedef struct {
    int nc;                  /* dynamic core states (all but the 1/f processes and angles) */
    const double *drive;     /* nc flags: the drive loop's states */
    const double *sp[4];     /* A, B_u, C, W: (k, row, col, value) quadruples */
    int nnz[4];
} Variant;

/* the map of one step size, x <- [Phi G F] [x; v; z], its nonzero entries by rows */
typedef struct {
    double h;    /* [s]; 0: an empty slot */
    int rank;    /* noise columns (unit normals per step) */
    int *start;  /* n + 1 row starts */
    int *col;    /* columns in [x (n), v (GS_NU), z (rank)] */
    double *val;
} Step;

typedef struct {
    int n, nc, nf, fr, kick, noisy;
    double temperature;  /* the die temperature of the model [K] (NaN: none built) */
    NtScaling sc;        /* its material ratios */
    double dev_m[16], dev_k[16], dev_c[16]; /* the device's M, K, C at it [SI] */
    double lock_w0;      /* its drive natural frequency [rad/s] */
    double c_ref[16];    /* the damping matrix at the reference temperature [SI] */
    double carrier;      /* [rad/s] */
    double p[N_COEFFICIENTS];
    double poles[GS_MAX_FLICKER], flicker_b2[GS_MAX_FLICKER];
    double *A, *B, *C, *W;  /* SI: n x n, n x 4, 7 x n, n x n */
    double *As, *Bs, *Ws;   /* the same in balanced states (x = d x_s) */
    double *d;              /* n powers of two */
    double *inertial;       /* n x 6: J on the envelope, in balanced states */
    double rho;             /* spectral radius of A [1/s] */
    int *frozen;            /* n flags: the dynamic states that do not move */
    double *work;
    int *iwork;
    size_t n_work;
    double *phi, *gm, *f;   /* the dense maps of a step size being formed */
    double *xn, *u, *v;     /* u = [x, v, z] */
    Step memo[GS_MEMO];
    int next;
    int vr_in[3], vr_out[GS_OUTPUTS], vr_temperature;
    Variant variant;
    int nonlinear;        /* geometric_nonlinearity */
    OperatingPoint op;    /* its operating point (nonlinear) */
} Model;

/* ---------------------------------------------------------------- small helpers --------- */

static double sign_of(double a, double b) { return b >= 0.0 ? fabs(a) : -fabs(a); }

/* C (n x n) = A B^T, A and B n x n */
static void mul_abt(int n, const double *A, const double *B, double *C) {
    for (int i = 0; i < n; i++)
        for (int j = 0; j < n; j++) {
            double acc = 0.0;
            for (int k = 0; k < n; k++) acc += A[(size_t)i * n + k] * B[(size_t)j * n + k];
            C[(size_t)i * n + j] = acc;
        }
}

static int finite_all(size_t count, const double *x) {
    for (size_t i = 0; i < count; i++)
        if (!(fabs(x[i]) <= DBL_MAX)) return 0;
    return 1;
}

static void variant(int fr, Variant *v) {
    v->nc = fr ? GS_FR_NC : GS_OL_NC;
    v->drive = fr ? GS_FR_DRIVE_LOOP : GS_OL_DRIVE_LOOP;
    v->sp[0] = fr ? GS_FR_A : GS_OL_A;
    v->sp[1] = fr ? GS_FR_B : GS_OL_B;
    v->sp[2] = fr ? GS_FR_C : GS_OL_C;
    v->sp[3] = fr ? GS_FR_W : GS_OL_W;
    v->nnz[0] = fr ? GS_FR_A_NNZ : GS_OL_A_NNZ;
    v->nnz[1] = fr ? GS_FR_B_NNZ : GS_OL_B_NNZ;
    v->nnz[2] = fr ? GS_FR_C_NNZ : GS_OL_C_NNZ;
    v->nnz[3] = fr ? GS_FR_W_NNZ : GS_OL_W_NNZ;
}

/* ---------------------------------------------------------------- eigenvalues ----------- */
/* Numerical Recipes' balanc, elmhes and hqr (EISPACK), 1-based on an m x m row-major a */
#define H(i, j) a[((size_t)(i) - 1) * (size_t)m + (size_t)(j) - 1]

/* a <- D^-1 a D with D = diag(f) (scale *= f), powers of two f that equalise row and column
 * norms; a state with a zero row or column keeps its scale */
static void balance(int m, double *a, double *scale) {
    int done = 0;
    for (int sweep = 0; !done && sweep < 200; sweep++) {
        done = 1;
        for (int i = 0; i < m; i++) {
            double r = 0.0, c = 0.0, g, f = 1.0, s;
            for (int j = 0; j < m; j++)
                if (j != i) {
                    c += fabs(a[(size_t)j * m + i]);
                    r += fabs(a[(size_t)i * m + j]);
                }
            if (c == 0.0 || r == 0.0) continue;
            g = r / 2.0;
            s = c + r;
            while (c < g) { f *= 2.0; c *= 4.0; }
            g = r * 2.0;
            while (c > g) { f /= 2.0; c /= 4.0; }
            if ((c + r) / f < 0.95 * s) {
                done = 0;
                scale[i] *= f;
                for (int j = 0; j < m; j++) a[(size_t)i * m + j] /= f;
                for (int j = 0; j < m; j++) a[(size_t)j * m + i] *= f;
            }
        }
    }
}

/* reduce a to upper Hessenberg form by stabilised elementary similarities */
static void hessenberg(int m, double *a) {
    for (int mm = 2; mm < m; mm++) {
        double x = 0.0;
        int i = mm;
        for (int j = mm; j <= m; j++)
            if (fabs(H(j, mm - 1)) > fabs(x)) { x = H(j, mm - 1); i = j; }
        if (i != mm) {
            for (int j = mm - 1; j <= m; j++) { double t = H(i, j); H(i, j) = H(mm, j); H(mm, j) = t; }
            for (int j = 1; j <= m; j++) { double t = H(j, i); H(j, i) = H(j, mm); H(j, mm) = t; }
        }
        if (x == 0.0) continue;
        for (i = mm + 1; i <= m; i++) {
            double y = H(i, mm - 1);
            if (y == 0.0) continue;
            y /= x;
            H(i, mm - 1) = y;
            for (int j = mm; j <= m; j++) H(i, j) -= y * H(mm, j);
            for (int j = 1; j <= m; j++) H(j, mm) += y * H(j, i);
        }
    }
    for (int i = 3; i <= m; i++)
        for (int j = 1; j <= i - 2; j++) H(i, j) = 0.0;
}

/* one Francis double-shift QR sweep on rows / columns l..nn, shift from (x, y, w) */
static void qr_sweep(int m, double *a, int l, int nn, double x, double y, double w) {
    double p = 0.0, q = 0.0, r = 0.0, s, z, u, v;
    int mm;
    for (mm = nn - 2; mm >= l; mm--) {
        z = H(mm, mm);
        r = x - z;
        s = y - z;
        p = (r * s - w) / H(mm + 1, mm) + H(mm, mm + 1);
        q = H(mm + 1, mm + 1) - z - r - s;
        r = H(mm + 2, mm + 1);
        s = fabs(p) + fabs(q) + fabs(r);
        p /= s;
        q /= s;
        r /= s;
        if (mm == l) break;
        u = fabs(H(mm, mm - 1)) * (fabs(q) + fabs(r));
        v = fabs(p) * (fabs(H(mm - 1, mm - 1)) + fabs(z) + fabs(H(mm + 1, mm + 1)));
        if (u + v == v) break;
    }
    for (int i = mm + 2; i <= nn; i++) {
        H(i, i - 2) = 0.0;
        if (i != mm + 2) H(i, i - 3) = 0.0;
    }
    for (int k = mm; k <= nn - 1; k++) {
        if (k != mm) {
            p = H(k, k - 1);
            q = H(k + 1, k - 1);
            r = k != nn - 1 ? H(k + 2, k - 1) : 0.0;
            x = fabs(p) + fabs(q) + fabs(r);
            if (x != 0.0) { p /= x; q /= x; r /= x; }
        }
        s = sign_of(sqrt(p * p + q * q + r * r), p);
        if (s == 0.0) continue;
        if (k == mm) {
            if (l != mm) H(k, k - 1) = -H(k, k - 1);
        } else {
            H(k, k - 1) = -s * x;
        }
        p += s;
        x = p / s;
        y = q / s;
        z = r / s;
        q /= p;
        r /= p;
        for (int j = k; j <= nn; j++) {
            p = H(k, j) + q * H(k + 1, j);
            if (k != nn - 1) { p += r * H(k + 2, j); H(k + 2, j) -= p * z; }
            H(k + 1, j) -= p * y;
            H(k, j) -= p * x;
        }
        for (int i = l, top = nn < k + 3 ? nn : k + 3; i <= top; i++) {
            p = x * H(i, k) + y * H(i, k + 1);
            if (k != nn - 1) { p += z * H(i, k + 2); H(i, k + 2) -= p * r; }
            H(i, k + 1) -= p * q;
            H(i, k) -= p;
        }
    }
}

/* eigenvalues (wr, wi) of the upper Hessenberg a (destroyed); 0, or -1 without convergence */
static int hqr(int m, double *a, double *wr, double *wi) {
    double anorm = 0.0, t = 0.0;
    int nn = m;
    for (int i = 1; i <= m; i++)
        for (int j = i > 1 ? i - 1 : 1; j <= m; j++) anorm += fabs(H(i, j));
    while (nn >= 1) {
        int its = 0, l;
        do {
            double x, y, w;
            for (l = nn; l >= 2; l--) {
                double s = fabs(H(l - 1, l - 1)) + fabs(H(l, l));
                if (s == 0.0) s = anorm;
                if (fabs(H(l, l - 1)) + s == s) { H(l, l - 1) = 0.0; break; }
            }
            x = H(nn, nn);
            if (l == nn) { /* one root */
                wr[nn - 1] = x + t;
                wi[nn - 1] = 0.0;
                nn--;
                continue;
            }
            y = H(nn - 1, nn - 1);
            w = H(nn, nn - 1) * H(nn - 1, nn);
            if (l == nn - 1) { /* two roots */
                double p = 0.5 * (y - x), q = p * p + w, z = sqrt(fabs(q));
                x += t;
                if (q >= 0.0) {
                    z = p + sign_of(z, p);
                    wr[nn - 2] = wr[nn - 1] = x + z;
                    if (z != 0.0) wr[nn - 1] = x - w / z;
                    wi[nn - 2] = wi[nn - 1] = 0.0;
                } else {
                    wr[nn - 2] = wr[nn - 1] = x + p;
                    wi[nn - 1] = z;
                    wi[nn - 2] = -z;
                }
                nn -= 2;
                continue;
            }
            if (its == GS_QR_ITERATIONS) return -1;
            if (its == 10 || its == 20) { /* exceptional shift */
                double s;
                t += x;
                for (int i = 1; i <= nn; i++) H(i, i) -= x;
                s = fabs(H(nn, nn - 1)) + fabs(H(nn - 1, nn - 2));
                y = x = 0.75 * s;
                w = -0.4375 * s * s;
            }
            ++its;
            qr_sweep(m, a, l, nn, x, y, w);
        } while (nn >= 1 && l < nn - 1);
    }
    return 0;
}
#undef H

/* the largest real part and modulus of the eigenvalues of the m x m matrix a (destroyed);
 * work: 3 m doubles. 0, or -1 if the QR iteration does not converge */
static int eig_extremes(int m, double *a, double *re_max, double *abs_max, double *work) {
    double *wr = work, *wi = work + m, *scale = work + 2 * m;
    *re_max = -HUGE_VAL;
    *abs_max = 0.0;
    if (m == 0) return 0;
    for (int i = 0; i < m; i++) scale[i] = 1.0;
    balance(m, a, scale);
    hessenberg(m, a);
    if (hqr(m, a, wr, wi) != 0) return -1;
    for (int i = 0; i < m; i++) {
        double r = hypot(wr[i], wi[i]);
        if (wr[i] > *re_max || wr[i] != wr[i]) *re_max = wr[i];
        if (r > *abs_max) *abs_max = r;
    }
    return 0;
}

/* ---------------------------------------------------------------- the carrier ----------- */

/* Re of the drive's dynamic stiffness Schur complement Z_11 - Z_1f Z_ff^-1 Z_f1 at w [rad/s]
 * over the free modes (lock_frequency): Z = K - w^2 M + j w C, complex as (re, im) pairs */
static double re_schur(const Model *g, double w) {
    const double *cd = g->dev_c;
    const int fr = g->fr;
    static const int OPEN[3] = {1, 2, 3}, HELD[1] = {3};
    const int *fm = fr ? HELD : OPEN;
    const int nfree = fr ? 1 : 3;
    double zr[4][4], zi[4][4], mr[3][4], mi[3][4], sr = 0.0, si = 0.0;
    for (int i = 0; i < 4; i++)
        for (int j = 0; j < 4; j++) {
            zr[i][j] = g->dev_k[4 * i + j] - w * w * g->dev_m[4 * i + j];
            zi[i][j] = w * cd[4 * i + j];
        }
    /* [Z_ff | Z_f1] by Gaussian elimination, pivots by |re| + |im| (LAPACK's cabs1) */
    for (int i = 0; i < nfree; i++) {
        for (int j = 0; j < nfree; j++) { mr[i][j] = zr[fm[i]][fm[j]]; mi[i][j] = zi[fm[i]][fm[j]]; }
        mr[i][3] = zr[fm[i]][0];
        mi[i][3] = zi[fm[i]][0];
    }
    for (int k = 0; k < nfree; k++) {
        int p = k;
        for (int i = k + 1; i < nfree; i++)
            if (fabs(mr[i][k]) + fabs(mi[i][k]) > fabs(mr[p][k]) + fabs(mi[p][k])) p = i;
        for (int j = 0; j < 4; j++) {
            double t = mr[k][j]; mr[k][j] = mr[p][j]; mr[p][j] = t;
            t = mi[k][j]; mi[k][j] = mi[p][j]; mi[p][j] = t;
        }
        for (int i = k + 1; i < nfree; i++) {
            double den = mr[k][k] * mr[k][k] + mi[k][k] * mi[k][k];
            double lr = (mr[i][k] * mr[k][k] + mi[i][k] * mi[k][k]) / den;
            double li = (mi[i][k] * mr[k][k] - mr[i][k] * mi[k][k]) / den;
            for (int j = k; j < 4; j++) {
                if (j >= nfree && j != 3) continue;
                mr[i][j] -= lr * mr[k][j] - li * mi[k][j];
                mi[i][j] -= lr * mi[k][j] + li * mr[k][j];
            }
        }
    }
    for (int i = nfree - 1; i >= 0; i--) { /* back substitution into column 3 */
        double br = mr[i][3], bi = mi[i][3], den;
        for (int j = i + 1; j < nfree; j++) {
            br -= mr[i][j] * mr[j][3] - mi[i][j] * mi[j][3];
            bi -= mr[i][j] * mi[j][3] + mi[i][j] * mr[j][3];
        }
        den = mr[i][i] * mr[i][i] + mi[i][i] * mi[i][i];
        mr[i][3] = (br * mr[i][i] + bi * mi[i][i]) / den;
        mi[i][3] = (bi * mr[i][i] - br * mi[i][i]) / den;
    }
    for (int i = 0; i < nfree; i++) {
        sr += zr[0][fm[i]] * mr[i][3] - zi[0][fm[i]] * mi[i][3];
        si += zr[0][fm[i]] * mi[i][3] + zi[0][fm[i]] * mr[i][3];
    }
    (void)si;
    return zr[0][0] - sr;
}

/* scipy.optimize.brentq (scipy/optimize/Zeros/brentq.c) on re_schur in [xa, xb] */
static double brent(const Model *g, double xa, double xb, double xtol, double rtol) {
    double xpre = xa, xcur = xb, xblk = 0.0, fblk = 0.0, spre = 0.0, scur = 0.0;
    double fpre = re_schur(g, xpre), fcur = re_schur(g, xcur);
    if (fpre == 0.0) return xpre;
    if (fcur == 0.0) return xcur;
    for (int i = 0; i < 100; i++) {
        double delta, sbis;
        if (fpre != 0.0 && fcur != 0.0 && (signbit(fpre) != signbit(fcur))) {
            xblk = xpre;
            fblk = fpre;
            spre = scur = xcur - xpre;
        }
        if (fabs(fblk) < fabs(fcur)) {
            xpre = xcur; xcur = xblk; xblk = xpre;
            fpre = fcur; fcur = fblk; fblk = fpre;
        }
        delta = (xtol + rtol * fabs(xcur)) / 2.0;
        sbis = (xblk - xcur) / 2.0;
        if (fcur == 0.0 || fabs(sbis) < delta) return xcur;
        if (fabs(spre) > delta && fabs(fcur) < fabs(fpre)) {
            double stry;
            if (xpre == xblk) { /* interpolate */
                stry = -fcur * (xcur - xpre) / (fcur - fpre);
            } else { /* extrapolate */
                double dpre = (fpre - fcur) / (xpre - xcur), dblk = (fblk - fcur) / (xblk - xcur);
                stry = -fcur * (fblk * dblk - fpre * dpre) / (dblk * dpre * (fblk - fpre));
            }
            if (2.0 * fabs(stry) < fmin(fabs(spre), 3.0 * fabs(sbis) - delta)) {
                spre = scur;
                scur = stry;
            } else {
                spre = sbis;
                scur = sbis;
            }
        } else {
            spre = sbis;
            scur = sbis;
        }
        xpre = xcur;
        fpre = fcur;
        xcur += fabs(scur) > delta ? scur : (sbis > 0.0 ? delta : -delta);
        fcur = re_schur(g, xcur);
    }
    return xcur;
}

/* lock_frequency: the carrier [rad/s], or a negative number if no root is bracketed */
static double lock_frequency(const Model *g) {
    const double w0 = g->lock_w0;
    double span = 1e-3 * w0;
    int found = 0;
    for (int i = 0; i < 60 && !found; i++) {
        if (re_schur(g, w0 - span) * re_schur(g, w0 + span) < 0.0) found = 1;
        else span *= 1.5;
    }
    if (!found) return -1.0;
    return brent(g, w0 - span, w0 + span, 1e-13 * w0, 4.0 * DBL_EPSILON);
}

/* ---------------------------------------------------------------- operating point ------- */
/* models/operating_point.py, the same quadratures in the same order: the drive orbit
 * theta = A sin(psi) of the terms' torque polynomial, its time t(psi) by Gauss-Legendre, the
 * fundamental a, the peak A of a given a (fixed point), the exact period's ratio
 * f_D(A) / f_D(0) (DriveCurve.frequency_ratio) and the cycle mean and 2 f_D parts of the tilt
 * and bounce stiffening over the orbit. */

/* numpy's sum of n <= 128 doubles (its pairwise summation: eight partial sums) */
static double np_sum(int n, const double *a) {
    double r[8], res = 0.0;
    int i;
    if (n < 8) {
        for (i = 0; i < n; i++) res += a[i];
        return res;
    }
    for (i = 0; i < 8; i++) r[i] = a[i];
    for (i = 8; i < n - n % 8; i += 8)
        for (int j = 0; j < 8; j++) r[j] += a[i + j];
    res = ((r[0] + r[1]) + (r[2] + r[3])) + ((r[4] + r[5]) + (r[6] + r[7]));
    for (; i < n; i++) res += a[i];
    return res;
}

/* s(psi) of the orbit of peak A at sin(psi)^2 = s2: dt = dpsi / (w_D(0) sqrt(s))
 * (_energy_integrand) */
static double energy_integrand(double peak, double s2) {
    double acc = 0.0, partial = 0.0;
    for (int j = 0; j < GS_NL_N_TORQUE; j++) {
        const double kj = GS_NL_TORQUE[j] / GS_NL_TORQUE[0];
        partial = partial + pow(s2, (double)j); /* sum_(i<=j) sin^(2i) */
        acc = acc + (kj * 2.0 / (double)(2 * j + 2)) * pow(peak, (double)(2 * j)) * partial;
    }
    return acc;
}

/* the quarter orbit of peak A at the nodes (_orbit): theta_1, the drive phase phi and the
 * weights of the time average; *quarter the quarter period times w_D(0) [1]; -1 if the
 * restoring torque is not monotone up to A */
static int orbit(double peak, double *theta, double *phi, double *weights, double *quarter) {
    const int n = GS_GL_N;
    double psi[GS_GL_MAX] = {0.0}, dt[GS_GL_MAX] = {0.0}, t[GS_GL_MAX] = {0.0};
    double row[GS_GL_MAX] = {0.0};
    for (int k = 0; k < n; k++) {
        const double sn = sin(0.25 * GS_PI * (GS_GL_X[k] + 1.0));
        const double s = energy_integrand(peak, sn * sn);
        if (!(s > 0.0)) return -1;
        psi[k] = 0.25 * GS_PI * (GS_GL_X[k] + 1.0);
        dt[k] = 0.25 * GS_PI * GS_GL_W[k] / sqrt(s);
    }
    for (int k = 0; k < n; k++) { /* t(psi_k) = int_0^psi_k: Gauss-Legendre on [0, psi_k] */
        const double half = 0.5 * psi[k];
        for (int l = 0; l < n; l++) {
            const double sn = sin(half * (GS_GL_X[l] + 1.0));
            const double s = energy_integrand(peak, sn * sn);
            if (!(s > 0.0)) return -1;
            row[l] = half * GS_GL_W[l] / sqrt(s);
        }
        t[k] = np_sum(n, row);
    }
    *quarter = np_sum(n, dt);
    for (int k = 0; k < n; k++) {
        theta[k] = peak * sin(psi[k]);
        phi[k] = 0.5 * GS_PI * t[k] / *quarter;
        weights[k] = dt[k] / *quarter;
    }
    return 0;
}

/* the fundamental 2 <theta_1 sin(phi)> of an orbit */
static double fundamental(const double *theta, const double *phi, const double *weights) {
    double f[GS_GL_MAX];
    for (int k = 0; k < GS_GL_N; k++) f[k] = weights[k] * theta[k] * sin(phi[k]);
    return 2.0 * np_sum(GS_GL_N, f);
}

/* sum_j c_j x^j, j = 1 ... n (GeometricNonlinearity.stiffening's polynomial in x = theta^2) */
static double stiffening(int n, const double *c, double x) {
    double acc = 0.0;
    for (int j = 0; j < n; j++) acc += c[j] * pow(x, (double)(j + 1));
    return acc;
}

/* the mean and the -cos(2 phi) amplitude of the stiffening polynomial over the orbit
 * (_cycle) */
static void cycle(int n, const double *c, const double *theta, const double *phi,
                  const double *weights, double *mean, double *second) {
    double m[GS_GL_MAX], q[GS_GL_MAX];
    for (int k = 0; k < GS_GL_N; k++) {
        const double v = stiffening(n, c, theta[k] * theta[k]);
        m[k] = weights[k] * v;
        q[k] = weights[k] * v * cos(2.0 * phi[k]);
    }
    *mean = np_sum(GS_GL_N, m);
    *second = -2.0 * np_sum(GS_GL_N, q);
}

/* operating_point's terms part at the drive amplitude a (the fundamental) [rad]; -1, with an
 * error naming drive_amplitude_setpoint, outside the terms' range */
static int operating_point(NativeInstance *inst, double a, OperatingPoint *op) {
    double theta[GS_GL_MAX], phi[GS_GL_MAX], weights[GS_GL_MAX], quarter, peak = a;
    int k, found = 0;
    if (GS_GL_N > GS_GL_MAX) return native_error(inst, "too many quadrature nodes"), -1;
    if (GS_NL_THETA_MAX == 0.0) /* no stretching terms baked: an elastic rotor */
        return native_error(inst, "%s", RIGID_ROTOR_STRETCHING), -1;
    if (!(isfinite(a) && a > 0.0 && a <= GS_NL_THETA_MAX)) {
        native_error(inst, "geometric_nonlinearity: drive_amplitude_setpoint = %g rad must lie "
                     "in (0, %g] rad, the range of the geometric-nonlinearity fits", a,
                     GS_NL_THETA_MAX);
        return -1;
    }
    for (k = 0; k < GS_PEAK_ITERATIONS && !found; k++) { /* _peak: A of the fundamental a */
        double next;
        if (orbit(peak, theta, phi, weights, &quarter) != 0) goto not_monotone;
        next = peak * a / fundamental(theta, phi, weights);
        found = fabs(next - peak) <= GS_PEAK_TOLERANCE * peak;
        peak = next;
    }
    if (!found) {
        native_error(inst, "geometric_nonlinearity: no drive orbit of fundamental amplitude "
                     "drive_amplitude_setpoint = %g rad found", a);
        return -1;
    }
    if (!(peak <= GS_NL_THETA_MAX * (1.0 + 1e-12))) {
        native_error(inst, "geometric_nonlinearity: at drive_amplitude_setpoint = %g rad the "
                     "drive orbit's peak %.6g rad leaves the range of the "
                     "geometric-nonlinearity fits (0, %g] rad", a, peak, GS_NL_THETA_MAX);
        return -1;
    }
    if (orbit(peak, theta, phi, weights, &quarter) != 0) goto not_monotone;
    op->amplitude = a;
    op->peak = peak;
    op->ratio = 0.5 * GS_PI / quarter;
    cycle(GS_NL_N_TILT, GS_NL_TILT, theta, phi, weights, &op->t_mean, &op->t_2);
    cycle(GS_NL_N_BOUNCE, GS_NL_BOUNCE, theta, phi, weights, &op->b_mean, &op->b_2);
    return 0;
not_monotone:
    native_error(inst, "geometric_nonlinearity: at drive_amplitude_setpoint = %g rad the fitted "
                 "restoring torque is not monotone up to the amplitude", a);
    return -1;
}

/* the relative 2 f_D depth K_2 / K(0) of the tilt and of the bounce
 * (OperatingPoint.modulation) */
static double tilt_modulation(const OperatingPoint *op) {
    return op->t_2 / (1.0 + op->t_mean) * (1.0 + op->t_mean);
}
static double bounce_modulation(const OperatingPoint *op) {
    return op->b_2 / (1.0 + op->b_mean) * (1.0 + op->b_mean);
}

/* the determinant and the in-phase numerator of harmonic_balance_scale_factor for a tilt of
 * mass m, damping c and stiffness k (before the stiffening) at the drive w [rad/s] */
static double harmonic_balance(const OperatingPoint *op, double m, double c, double k, double w,
                               double *ds) {
    const double mean = k * (1.0 + op->t_mean), k2 = k * op->t_2;
    const double dc = mean - 0.5 * k2 - m * w * w, cw = c * w;
    *ds = mean + 0.5 * k2 - m * w * w;
    return dc * *ds + cw * cw;
}

/* the error of a tilt in the parametric resonance of its 2 f_D modulation */
static void parametric_resonance(NativeInstance *inst, const OperatingPoint *op,
                                 const char *device, double w) {
    native_error(inst, "geometric_nonlinearity: at drive_amplitude_setpoint = %g rad the tilt "
                 "of the %s is in the parametric resonance of its 2 f_D stiffness modulation "
                 "(drive at %.6g Hz, tilt stiffening %.3g, modulation %.3g, Q_tilt = %g): it has "
                 "no steady scale factor", op->amplitude, device, w / GS_TWO_PI, op->t_mean,
                 tilt_modulation(op), native_value(inst, "Q_tilt"));
}

/* ---------------------------------------------------------------- coefficients ---------- */

/* the damping matrix at the reference temperature (native_damping.h) in g->c_ref; -1 if the
 * tilt quality factors break their relation or the couplings make it indefinite */
static int reference_damping(NativeInstance *inst, Model *g) {
    double q2, q3, tilt[4], *c = g->c_ref;
    if (nd_tilt_quality_factors(inst, &q2, &q3) != 0) return -1;
    nd_tilt_block(GS_CRITICAL[1], q2, q3, native_value(inst, "damping_axis_angle"), tilt);
    memset(c, 0, sizeof(double) * 16);
    c[0] = GS_CRITICAL[0] / native_value(inst, "Q_drive");
    c[5] = tilt[0];
    c[6] = c[9] = tilt[1];
    c[10] = tilt[3];
    c[15] = GS_CRITICAL[3] / native_value(inst, "Q_bounce");
    return nd_drive_tilt_coupling(inst, c);
}

/* the device at the die temperature t [K]: the material ratios, M, K, C scaled by similarity
 * and the drive natural frequency; -1 outside the material model */
static int device_at(NativeInstance *inst, Model *g, double t) {
    if (nt_device_scaling(inst, t, &g->sc) != 0) return -1;
    nt_scale_matrix(&g->sc, 1.0, GS_DEVICE_M, g->dev_m);
    nt_scale_matrix(&g->sc, g->sc.e * g->sc.s, GS_DEVICE_K, g->dev_k);
    nt_scale_matrix(&g->sc, nt_frequency_ratio(&g->sc) / g->sc.q, g->c_ref, g->dev_c);
    g->lock_w0 = GS_LOCK_W0 * nt_frequency_ratio(&g->sc);
    if (g->nonlinear) {
        /* sensor_model with the terms: the tilt of the device at t outside the parametric
         * resonance, then operating_model (the diagonal stiffened by the operating point) */
        const OperatingPoint *op = &g->op;
        const double w = GS_TWO_PI * (sqrt(g->dev_k[0] / g->dev_m[0]) / GS_TWO_PI) * op->ratio;
        const double stiff[4] = {op->ratio * op->ratio - 1.0, op->t_mean, op->t_mean, op->b_mean};
        double ds;
        if (!(harmonic_balance(op, g->dev_m[10], g->dev_c[10], g->dev_k[10], w, &ds) > 0.0)) {
            parametric_resonance(inst, op, "device at the die temperature", w);
            return -1;
        }
        for (int i = 0; i < 4; i++) g->dev_k[5 * i] = g->dev_k[5 * i] + g->dev_k[5 * i] * stiff[i];
        g->lock_w0 = GS_TWO_PI * (sqrt(g->dev_k[0] / g->dev_m[0]) / GS_TWO_PI);
    }
    return 0;
}

/* p of gyrosensor_data.coefficients at the model's die temperature, the carrier w [rad/s]
 * given: the damping at the die temperature, the calibration at the reference */
static void coefficients(NativeInstance *inst, const Model *g, double w, double *p) {
    const double a = native_value(inst, "drive_amplitude_setpoint");
    const double kp = native_value(inst, "agc_kp"), ki = native_value(inst, "agc_ki"), fr_kp = native_value(inst, "fr_kp");
    const double wd = GS_TWO_PI * native_value(inst, "drive_lpf_cutoff");
    const double ws = GS_TWO_PI * native_value(inst, "lpf_cutoff");
    /* nominal_calibration: Re(g a w / (K33 - M33 w^2 + j w c33)) and g a w at w = GS_CAL_W */
    const double x = GS_CAL_K33 - GS_CAL_M33 * GS_CAL_W * GS_CAL_W, y = GS_CAL_W * g->c_ref[10];
    double k0 = GS_G * a * GS_CAL_W, sf0 = k0 * x / (x * x + y * y);
    double sf, k;
    if (g->nonlinear) { /* operating_calibration: the harmonic balance at w_D(a) */
        const double w = GS_CAL_W * g->op.ratio;
        double ds, det = harmonic_balance(&g->op, GS_CAL_M33, g->c_ref[10], GS_CAL_K33, w, &ds);
        k0 = GS_G * a * w;
        sf0 = k0 * ds / det; /* det > 0: checked by build */
    }
    sf = native_value(inst, "scale_factor") != 0.0 ? native_value(inst, "scale_factor") : sf0;
    k = native_value(inst, "rebalance_scale_factor") != 0.0
            ? native_value(inst, "rebalance_scale_factor") : k0;
    const double kt = GS_BOLTZMANN * g->temperature;
    const double pick = native_value(inst, "pickoff_noise"), lsb = native_value(inst, "adc_lsb");
    const double r2 = pick * pick + lsb * lsb * GS_H_ADC / 6.0;
    memset(p, 0, sizeof(double) * N_COEFFICIENTS);
    p[P_ONE] = 1.0;
    p[P_CARRIER] = w;
    for (int j = 0; j < N_DAMPING; j++) {
        p[P_C_DRIVE + j] = g->dev_c[DAMPING_POS[j]];
        p[P_KT_C_DRIVE + j] = kt * g->dev_c[DAMPING_POS[j]];
    }
    p[P_CORIOLIS] = a * w;
    p[P_AGC_KP] = kp;
    p[P_AGC_KI] = ki;
    p[P_AGC_KP_A] = kp * a;
    p[P_AGC_KI_A] = ki * a;
    p[P_DRIVE_LPF_W] = wd;
    p[P_LPF_W] = ws;
    p[P_FR_KP] = fr_kp;
    p[P_FR_KI] = native_value(inst, "fr_ki");
    p[P_INV_SF] = 1.0 / sf;
    p[P_FR_KP_K] = fr_kp / k;
    p[P_INV_K] = 1.0 / k;
    p[P_READOUT_DRIVE] = r2 * wd * wd;
    p[P_READOUT_SENSE] = r2 * ws * ws;
    if (g->nonlinear) { /* the operating point's stiffening and 2 f_D modulation */
        p[P_STIFF_DRIVE] = g->op.ratio * g->op.ratio - 1.0;
        p[P_STIFF_TILT] = g->op.t_mean;
        p[P_STIFF_BOUNCE] = g->op.b_mean;
        p[P_MOD_TILT] = tilt_modulation(&g->op);
        p[P_MOD_BOUNCE] = bounce_modulation(&g->op);
    }
}

/* the 1/f processes of models/flicker.py: poles [rad/s] and intensities b^2 [rad^2/s] */
static int flicker(NativeInstance *inst, int noisy, double *poles, double *b2) {
    const double fc = native_value(inst, "flicker_corner"), pick = native_value(inst, "pickoff_noise");
    double lo, hi;
    int nf;
    if (!noisy || !(fc > 0.0) || !(pick > 0.0)) return 0;
    lo = log10(GS_FLICKER_LO_HZ);
    hi = log10(fmin(GS_FLICKER_HI_HZ, 100.0 * fc));
    nf = (int)ceil(fmax(hi, lo) + 1e-9 - lo); /* numpy.arange(lo, max(hi, lo) + 1e-9) */
    if (nf > GS_MAX_FLICKER) nf = GS_MAX_FLICKER;
    for (int k = 0; k < nf; k++) {
        poles[k] = GS_TWO_PI * pow(10.0, lo + (double)k);
        b2[k] = 4.0 * (pick * pick) * fc * log(10.0) * poles[k];
    }
    return nf;
}

/* ---------------------------------------------------------------- assembly -------------- */

/* the full state index of a core index (the delta angles follow the 1/f processes) */
static int full_index(const Model *g, int i) { return i < g->nc ? i : i + 4 * g->nf; }

/* M += sum_k p_k M_k over one baked sparse matrix, each entry at the die temperature (times
 * e^a s^b); rows / cols map to the full states */
static void add_sparse(const Model *g, const double *sp, int nnz, double *M, int cols,
                       int map_rows, int map_cols) {
    for (int e = 0; e < nnz; e++) {
        const double *q = sp + GS_ENTRY * e;
        int r = (int)q[1], c = (int)q[2];
        double v = q[3];
        if (q[4] != 0.0 || q[5] != 0.0) v *= pow(g->sc.e, q[4]) * pow(g->sc.s, q[5]);
        if (map_rows) r = full_index(g, r);
        if (map_cols) c = full_index(g, c);
        M[(size_t)r * cols + c] += g->p[(int)q[0]] * v;
    }
}

static void assemble(Model *g, const Variant *v) {
    const int n = g->n, ns = GS_LPF_ORDER;
    memset(g->A, 0, sizeof(double) * (size_t)n * n);
    memset(g->W, 0, sizeof(double) * (size_t)n * n);
    memset(g->B, 0, sizeof(double) * (size_t)n * GS_INPUTS);
    memset(g->C, 0, sizeof(double) * (size_t)GS_OUTPUTS * n);
    add_sparse(g, v->sp[0], v->nnz[0], g->A, n, 1, 1);
    add_sparse(g, v->sp[1], v->nnz[1], g->B, GS_INPUTS, 1, 0);
    add_sparse(g, v->sp[2], v->nnz[2], g->C, n, 0, 1);
    add_sparse(g, v->sp[3], v->nnz[3], g->W, n, 1, 1);
    for (int ch = 0; ch < 4; ch++) { /* the 1/f processes of each sense channel */
        const int sl = GS_SENSE_LPF_START + ch * ns;
        for (int k = 0; k < g->nf; k++) {
            const int i = g->nc + ch * g->nf + k;
            g->A[(size_t)i * n + i] = -g->poles[k];
            for (int r = 0; r < ns; r++)
                g->A[(size_t)(sl + r) * n + i] = g->p[P_LPF_W] * GS_SENSE_B[r];
            g->W[(size_t)i * n + i] = g->flicker_b2[k];
        }
    }
}

/* a dynamic state that moves: its row of A or of B_u is not zero (SensorModel.live_states) */
static int is_live(const Model *g, int i) {
    for (int j = 0; j < g->n; j++)
        if (g->A[(size_t)i * g->n + j] != 0.0) return 1;
    for (int j = 0; j < GS_INPUTS; j++)
        if (g->B[(size_t)i * GS_INPUTS + j] != 0.0) return 1;
    return 0;
}

/* a frozen state (an integrator of zero gain: zero rows of A and B_u) keeps its value; the
 * balancing cannot size it (its row is zero), so its column, which other states' rows see,
 * is scaled to the largest column sum of the moving states */
static void size_frozen(const Model *g, int N, double *M, double *scale) {
    double most = 0.0;
    for (int j = 0; j < g->n; j++) {
        double c = 0.0;
        if (g->frozen[j]) continue;
        for (int i = 0; i < N; i++) c += fabs(M[(size_t)i * N + j]);
        most = fmax(most, c);
    }
    for (int j = 0; j < g->n; j++) {
        double c = 0.0, f;
        if (!g->frozen[j]) continue;
        for (int i = 0; i < N; i++) c += fabs(M[(size_t)i * N + j]);
        if (!(c > 0.0) || !(most > 0.0)) continue;
        f = ldexp(1.0, (int)lround(log2(most / c)));
        scale[j] *= f;
        for (int i = 0; i < N; i++) M[(size_t)i * N + j] *= f;
    }
}

/* the balancing scale d of [[A, B_u], [0, 0]] (powers of two) and the model in balanced
 * states */
static void balance_model(Model *g) {
    const int n = g->n, N = n + GS_INPUTS;
    double *M = g->work, *scale = g->work + (size_t)N * N;
    memset(M, 0, sizeof(double) * (size_t)N * N);
    for (int i = 0; i < n; i++) {
        memcpy(M + (size_t)i * N, g->A + (size_t)i * n, sizeof(double) * n);
        memcpy(M + (size_t)i * N + n, g->B + (size_t)i * GS_INPUTS, sizeof(double) * GS_INPUTS);
    }
    for (int i = 0; i < N; i++) scale[i] = 1.0;
    for (int pass = 0; pass < 3; pass++) {
        balance(N, M, scale);
        size_frozen(g, N, M, scale);
    }
    balance(N, M, scale);
    for (int i = 0; i < n; i++) g->d[i] = scale[i];
    for (int i = 0; i < n; i++) {
        for (int j = 0; j < n; j++) {
            const size_t q = (size_t)i * n + j;
            g->As[q] = g->A[q] / g->d[i] * g->d[j];
            g->Ws[q] = g->W[q] / g->d[i] / g->d[j];
        }
        for (int j = 0; j < GS_INPUTS; j++)
            g->Bs[(size_t)i * GS_INPUTS + j] = g->B[(size_t)i * GS_INPUTS + j] / g->d[i];
    }
    for (int r = 0; r < 8; r++) /* cos phi on Re, -sin phi on Im; 2 J at the die temperature */
        for (int j = 0; j < 3; j++) {
            const double kick = GS_KICK[3 * r + j] * pow(g->sc.s, GS_KICK_S_POWER[3 * r + j]);
            g->inertial[(size_t)r * 6 + j] = kick / g->d[r];
            g->inertial[(size_t)(r + 8) * 6 + 3 + j] = -kick / g->d[r + 8];
        }
}

/* ---------------------------------------------------------------- loops ----------------- */

/* the largest real part and modulus of the eigenvalues of A on the core states with
 * keep[i] (the 1/f processes and the delta angles are decoupled: -poles and 0) */
static int core_eigen(Model *g, const int *keep, double *re, double *mod) {
    int m = 0, idx[256];
    double *a = g->work;
    for (int i = 0; i < g->nc && m < 256; i++)
        if (keep[i]) idx[m++] = i;
    for (int i = 0; i < m; i++)
        for (int j = 0; j < m; j++) a[(size_t)i * m + j] = g->As[(size_t)idx[i] * g->n + idx[j]];
    return eig_extremes(m, a, re, mod, g->work + (size_t)m * m);
}

static void unstable(NativeInstance *inst, const Model *g, const char *loop, double re,
                     const char *const *names) {
    native_error(inst, "the %s loop is unstable for this device at %g K (it grows at %.3g 1/s, "
                 "beyond %g 1/s): its parameters (%s = %g, %s = %g, %s = %g, %s = %g) must suit "
                 "the device's design parameters", loop, g->temperature, re, GS_GROWTH_LIMIT,
                 names[0],
                 native_value(inst, names[0]), names[1], native_value(inst, names[1]), names[2],
                 native_value(inst, names[2]), names[3], native_value(inst, names[3]));
}

/* SensorModel.unstable_loop(SENSOR_GROWTH_LIMIT), and rho = the spectral radius of A */
static int check_loops(NativeInstance *inst, Model *g, const Variant *v) {
    static const char *const DRIVE[4] = {"agc_kp", "agc_ki", "drive_lpf_cutoff",
                                         "drive_lpf_order"};
    static const char *const FR[4] = {"fr_kp", "fr_ki", "lpf_cutoff", "lpf_order"};
    int keep[256];
    double re, mod;
    if (g->nc > 256) return native_error(inst, "too many states (%d)", g->nc), -1;
    for (int i = 0; i < g->nc; i++) keep[i] = is_live(g, i) && v->drive[i] != 0.0;
    if (core_eigen(g, keep, &re, &mod) != 0) goto no_convergence;
    if (!(re <= GS_GROWTH_LIMIT)) return unstable(inst, g, "drive", re, DRIVE), -1;
    for (int i = 0; i < g->nc; i++) keep[i] = is_live(g, i);
    if (core_eigen(g, keep, &re, &mod) != 0) goto no_convergence;
    if (!(re <= GS_GROWTH_LIMIT)) return unstable(inst, g, "force-rebalance", re, FR), -1;
    g->rho = mod;
    for (int k = 0; k < g->nf; k++) g->rho = fmax(g->rho, g->poles[k]);
    return 0;
no_convergence:
    native_error(inst, "the eigenvalues of the sensor model did not converge");
    return -1;
}

/* ---------------------------------------------------------------- covariances ----------- */

/* Q (m x m) = int_0^h e^{A s} W e^{A^T s} ds (A, W balanced): Van Loan over h / 2^k with
 * h / 2^k rho <= 1 (the block exponential holds e^{-A h}), then k exact doublings
 * Q(2 s) = Q(s) + Phi(s) Q(s) Phi(s)^T (sensor._doubled_covariance); with until_stationary,
 * doublings until Q no longer changes (the stationary covariance). work: 36 m^2 doubles. */
static int doubled_covariance(int m, const double *A, const double *W, double h, double rho,
                              int until_stationary, double *Q, double *work) {
    const size_t mm = (size_t)m * m;
    double *Phi = work, *T = Phi + mm, *T2 = T + mm, *w = T2 + mm;
    int k = 0, limit;
    if (m == 0) return 0;
    if (until_stationary) h = rho > 0.0 ? 1.0 / rho : 1.0;
    if (h * rho > 1.0) k = (int)ceil(log2(h * rho));
    h = ldexp(h, -k);
    if (nl_step_covariance(m, A, W, h, Q, w) != 0) return -1;
    for (size_t q = 0; q < mm; q++) T[q] = A[q] * h;
    if (nl_expm(m, T, Phi, w) != 0) return -1;
    limit = until_stationary ? GS_MAX_DOUBLINGS : k;
    for (int it = 0; it < limit; it++) {
        int settled = 1;
        nl_matmul(m, m, m, Phi, Q, T);
        mul_abt(m, T, Phi, T2);
        for (int i = 0; i < m; i++)
            if (!(T2[(size_t)i * m + i] <= 1e-17 * Q[(size_t)i * m + i])) settled = 0;
        for (size_t q = 0; q < mm; q++) Q[q] += T2[q];
        if (!finite_all(mm, Q)) return -1;
        if (until_stationary && settled) break;
        if (until_stationary && it == limit - 1) return -1;
        nl_matmul(m, m, m, Phi, Phi, T);
        memcpy(Phi, T, sizeof(double) * mm);
    }
    for (int i = 0; i < m; i++)
        for (int j = i + 1; j < m; j++) {
            const double s = 0.5 * (Q[(size_t)i * m + j] + Q[(size_t)j * m + i]);
            Q[(size_t)i * m + j] = Q[(size_t)j * m + i] = s;
        }
    return 0;
}

/* F (m x m, row stride ld) with F F^T = Q: the pivoted Cholesky factor in states scaled to
 * unit variance (powers of two), so that the pivot floor is relative to each state's variance
 * as in models/covariance.py; Q is overwritten. Returns the rank, or -1. work: m^2 + 2 m
 * doubles, iwork: m ints */
static int covariance_root(int m, double *Q, double *F, int ld, double *work, int *iwork) {
    double *e = work, *Fs = work + m, *w = Fs + (size_t)m * m;
    int rank;
    for (int i = 0; i < m; i++) {
        const double v = Q[(size_t)i * m + i];
        e[i] = v > 0.0 ? ldexp(1.0, (int)lround(0.5 * log2(v))) : 1.0;
    }
    for (int i = 0; i < m; i++)
        for (int j = 0; j < m; j++) Q[(size_t)i * m + j] /= e[i] * e[j];
    rank = nl_psd_factor(m, Q, Fs, GS_PIVOT_FLOOR, w, iwork);
    if (rank < 0) return -1;
    for (int i = 0; i < m; i++)
        for (int j = 0; j < m; j++)
            F[(size_t)i * ld + j] = j < rank ? e[i] * Fs[(size_t)i * m + j] : 0.0;
    return rank;
}

/* ---------------------------------------------------------------- initial state --------- */

/* the locked sensor at zero rate: A x = -B_u[:, 3] on the live dynamic states (balanced) */
static int steady_state(Model *g, double *x) {
    const int n = g->n;
    int m = 0, *idx = g->iwork, *piv = g->iwork + n;
    double *a = g->work, *b;
    memset(x, 0, sizeof(double) * n);
    for (int i = 0; i < n - 2; i++)
        if (is_live(g, i)) idx[m++] = i;
    b = a + (size_t)m * m;
    for (int i = 0; i < m; i++) {
        for (int j = 0; j < m; j++) a[(size_t)i * m + j] = g->As[(size_t)idx[i] * n + idx[j]];
        b[i] = -g->Bs[(size_t)idx[i] * GS_INPUTS + 3];
    }
    if (m > 0 && nl_solve(m, 1, a, b, piv) != 0) return -1;
    for (int i = 0; i < m; i++) x[idx[i]] = g->d[idx[i]] * b[i];
    return 0;
}

/* the dynamic states the noise reaches (covariance.noise_support on the pattern of A, W) */
static int noise_support(const Model *g, int *on, int *idx) {
    const int n = g->n, nd = n - 2;
    int m = 0, grew = 1;
    for (int i = 0; i < nd; i++) on[i] = g->W[(size_t)i * n + i] > 0.0;
    while (grew) {
        grew = 0;
        for (int i = 0; i < nd; i++) {
            if (on[i]) continue;
            for (int j = 0; j < nd && !on[i]; j++)
                if (on[j] && g->A[(size_t)i * n + j] != 0.0) on[i] = grew = 1;
        }
    }
    for (int i = 0; i < nd; i++)
        if (on[i]) idx[m++] = i;
    return m;
}

/* SensorStepper.initial_state: the steady state plus a draw from the stationary covariance
 * of the states the noise reaches (stream 0) */
static int initial_state(NativeInstance *inst, Model *g, double *x) {
    const int n = g->n;
    int *on = g->iwork, *idx = g->iwork + n, m, rank;
    double *As, *Ws, *P, *F, *w;
    if (steady_state(g, x) != 0) {
        native_error(inst, "the locked state of the sensor model is singular");
        return -1;
    }
    if (!g->noisy) return 0;
    m = noise_support(g, on, idx);
    if (m == 0) return 0;
    As = g->work;
    Ws = As + (size_t)m * m;
    P = Ws + (size_t)m * m;
    F = P + (size_t)m * m;
    w = F + (size_t)m * m;
    for (int i = 0; i < m; i++)
        for (int j = 0; j < m; j++) {
            As[(size_t)i * m + j] = g->As[(size_t)idx[i] * n + idx[j]];
            Ws[(size_t)i * m + j] = g->Ws[(size_t)idx[i] * n + idx[j]];
        }
    if (doubled_covariance(m, As, Ws, 0.0, g->rho, 1, P, w) != 0) {
        native_warning(inst, "the sensor model has no stationary noise (a mode the noise "
                       "reaches does not decay): its noise states start at zero");
        return 0;
    }
    rank = covariance_root(m, P, F, m, w, on);
    if (rank < 0) return native_error(inst, "the stationary covariance is not finite"), -1;
    for (int i = 0; i < rank; i++) g->u[i] = native_normal(inst, 0);
    for (int i = 0; i < m; i++) {
        double acc = 0.0;
        for (int j = 0; j < rank; j++) acc += F[(size_t)i * m + j] * g->u[j];
        x[idx[i]] += g->d[idx[i]] * acc;
    }
    return 0;
}

/* ---------------------------------------------------------------- step matrices --------- */

/* SensorStepper.matrix: Phi, G = [Gamma (rates, 1), Gamma_1 (ramp), K (inertial)] from one
 * exponential of the generator of (x, rates, 1, ramp, W' cos phi, W' sin phi), time in
 * units of h, in balanced states */
static int step_maps(Model *g, double h) {
    const int n = g->n, N = n + GS_NU;
    const double wh = g->carrier * h;
    double *M = g->work, *E = M + (size_t)N * N, *w = E + (size_t)N * N;
    memset(M, 0, sizeof(double) * (size_t)N * N);
    for (int i = 0; i < n; i++) {
        double *row = M + (size_t)i * N;
        for (int j = 0; j < n; j++) row[j] = g->As[(size_t)i * n + j] * h;
        for (int j = 0; j < GS_INPUTS; j++) row[n + j] = g->Bs[(size_t)i * GS_INPUTS + j] * h;
        for (int j = 0; j < 6; j++) row[n + 7 + j] = g->inertial[(size_t)i * 6 + j] * h;
    }
    for (int j = 0; j < 3; j++) {
        M[(size_t)(n + j) * N + n + 4 + j] = h;         /* rates' = ramp */
        M[(size_t)(n + 7 + j) * N + n + 10 + j] = -wh;  /* the drive phase turns */
        M[(size_t)(n + 10 + j) * N + n + 7 + j] = wh;
    }
    if (nl_expm(N, M, E, w) != 0) return -1;
    for (int i = 0; i < n; i++) {
        for (int j = 0; j < n; j++)
            g->phi[(size_t)i * n + j] = E[(size_t)i * N + j] * g->d[i] / g->d[j];
        for (int j = 0; j < GS_NU; j++) g->gm[(size_t)i * GS_NU + j] = E[(size_t)i * N + n + j] * g->d[i];
    }
    if (g->kick) { /* a rate step: the envelope jumps by 2 J dW e^{-j phi} at the step start */
        for (int i = 0; i < n; i++)
            for (int j = 0; j < 6; j++) {
                double acc = 0.0;
                for (int r = 0; r < GS_MECH; r++)
                    acc += g->phi[(size_t)i * n + r] * g->inertial[(size_t)r * 6 + j] * g->d[r];
                g->gm[(size_t)i * GS_NU + 7 + j] = acc;
            }
    }
    for (int i = 0; i < n; i++) { /* a frozen state keeps its value (exactly) */
        if (!g->frozen[i]) continue;
        for (int j = 0; j < n; j++) g->phi[(size_t)i * n + j] = i == j ? 1.0 : 0.0;
        for (int j = 0; j < GS_NU; j++) g->gm[(size_t)i * GS_NU + j] = 0.0;
    }
    for (int i = 0; i < n; i++) /* the delta angles restart at each step */
        g->phi[(size_t)i * n + n - 2] = g->phi[(size_t)i * n + n - 1] = 0.0;
    return 0;
}

/* the noise of the step: F with F F^T = Q(h) (SI states), its rank */
static int step_noise(Model *g, Step *s, double h) {
    const int n = g->n;
    double *Q = g->work, *w = Q + (size_t)n * n;
    s->rank = 0;
    if (!g->noisy) return 0;
    if (doubled_covariance(n, g->As, g->Ws, h, g->rho, 0, Q, w) != 0) return -1;
    s->rank = covariance_root(n, Q, g->f, n, w, g->iwork);
    if (s->rank < 0) return -1;
    for (int i = 0; i < n; i++)
        for (int j = 0; j < s->rank; j++) g->f[(size_t)i * n + j] *= g->d[i];
    return 0;
}

/* the nonzero entries of [Phi G F] by rows */
static void compress(const Model *g, Step *s) {
    const int n = g->n;
    int e = 0;
    for (int i = 0; i < n; i++) {
        s->start[i] = e;
        for (int j = 0; j < n; j++) {
            const double a = g->phi[(size_t)i * n + j];
            if (a != 0.0) { s->col[e] = j; s->val[e++] = a; }
        }
        for (int j = 0; j < GS_NU; j++) {
            const double a = g->gm[(size_t)i * GS_NU + j];
            if (a != 0.0) { s->col[e] = n + j; s->val[e++] = a; }
        }
        for (int j = 0; j < s->rank; j++) {
            const double a = g->f[(size_t)i * n + j];
            if (a != 0.0) { s->col[e] = n + GS_NU + j; s->val[e++] = a; }
        }
    }
    s->start[n] = e;
}

/* the memo of step size h: found, or computed into the next slot (allocated once) */
static Step *step_for(NativeInstance *inst, Model *g, double h) {
    Step *s;
    for (int i = 0; i < GS_MEMO; i++)
        if (g->memo[i].h == h) return &g->memo[i];
    s = &g->memo[g->next];
    if (s->start == NULL) {
        const size_t most = (size_t)g->n * ((size_t)g->n + GS_NU + (g->noisy ? (size_t)g->n : 0));
        s->start = native_alloc(inst, (size_t)g->n + 1, sizeof(int));
        s->col = native_alloc(inst, most, sizeof(int));
        s->val = native_alloc(inst, most, sizeof(double));
        if (!s->start || !s->col || !s->val) {
            native_error(inst, "out of memory for the step matrices");
            return NULL;
        }
    }
    s->h = 0.0;
    if (step_maps(g, h) != 0 || step_noise(g, s, h) != 0) {
        native_error(inst, "the step matrices of h = %g s are not finite", h);
        return NULL;
    }
    compress(g, s);
    native_info(inst, "GyroSensor: the map of h = %g s has %d nonzero entries (%d noise columns)",
                h, s->start[g->n], s->rank);
    s->h = h;
    g->next = (g->next + 1) % GS_MEMO;
    return s;
}

/* ---------------------------------------------------------------- life cycle ------------ */

static void release(NativeInstance *inst) {
    Model *g = native_model_data(inst);
    if (g == NULL) return;
    for (int i = 0; i < GS_MEMO; i++) {
        native_free(inst, g->memo[i].start);
        native_free(inst, g->memo[i].col);
        native_free(inst, g->memo[i].val);
    }
    native_free(inst, g->A);
    native_free(inst, g->work);
    native_free(inst, g->iwork);
    native_free(inst, g->frozen);
    native_free(inst, g);
    native_set_model_data(inst, NULL);
}

/* the matrices of an n-state model in one block, and the work space of every computation
 * (the largest: the stationary covariance, 40 n^2; the step's exponential, 8 (n + 13)^2) */
static int allocate(NativeInstance *inst, Model *g) {
    const size_t n = (size_t)g->n, nn = n * n, N = n + GS_NU, nb = n + GS_INPUTS;
    /* A, W, As, Ws, phi, f; B, Bs; C; d, inertial, xn, u, v; gm */
    const size_t mats = 6 * nn + 2 * n * GS_INPUTS + GS_OUTPUTS * n
                        + (n + 6 * n + n + (2 * n + GS_NU) + GS_NU) + n * GS_NU;
    double *b = native_alloc(inst, mats, sizeof(double));
    g->n_work = 40 * nn + 2 * n;
    if (g->n_work < 8 * N * N) g->n_work = 8 * N * N;
    if (g->n_work < nb * nb + nb) g->n_work = nb * nb + nb;
    g->work = native_alloc(inst, g->n_work, sizeof(double));
    g->iwork = native_alloc(inst, 2 * n + 8, sizeof(int));
    g->frozen = native_alloc(inst, n, sizeof(int));
    g->A = b;
    if (!b || !g->work || !g->iwork || !g->frozen) return -1;
    g->W = b + nn;
    g->As = b + 2 * nn;
    g->Ws = b + 3 * nn;
    g->B = b + 4 * nn;
    g->Bs = g->B + n * GS_INPUTS;
    g->C = g->Bs + n * GS_INPUTS;
    g->d = g->C + GS_OUTPUTS * n;
    g->inertial = g->d + n;
    g->xn = g->inertial + 6 * n;
    g->u = g->xn + n;             /* 2 n + GS_NU */
    g->v = g->u + 2 * n + GS_NU;  /* GS_NU */
    g->phi = g->v + GS_NU;        /* n x n */
    g->f = g->phi + nn;           /* n x n */
    g->gm = g->f + nn;            /* n x GS_NU */
    return 0;
}

/* the baked data fit this file (the tilt quality factors' relation is checked with the
 * damping) */
static int check_parameters(NativeInstance *inst) {
    if (GS_N_COEFFICIENTS != N_COEFFICIENTS) {
        native_error(inst, "the baked data have %d coefficients, the model %d",
                     GS_N_COEFFICIENTS, N_COEFFICIENTS);
        return -1;
    }
    return 0;
}

/* the model at the die temperature t [K] (the layout allocated): the device, the carrier, the
 * coefficients, the assembled and balanced matrices, the loops; the step maps forgotten. On
 * failure the model is marked as none (NaN temperature). */
static int model_at(NativeInstance *inst, Model *g, double t) {
    g->temperature = NAN;
    for (int i = 0; i < GS_MEMO; i++) g->memo[i].h = 0.0;
    g->next = 0;
    if (device_at(inst, g, t) != 0) return -1;
    g->carrier = lock_frequency(g);
    if (!(g->carrier > 0.0)) {
        native_error(inst, "the drive loop finds no lock frequency near the drive natural "
                     "frequency %g rad/s", g->lock_w0);
        return -1;
    }
    g->temperature = t;
    coefficients(inst, g, g->carrier, g->p);
    assemble(g, &g->variant);
    for (int i = 0; i < g->n - 2; i++) g->frozen[i] = !is_live(g, i);
    balance_model(g);
    if (check_loops(inst, g, &g->variant) != 0) {
        g->temperature = NAN;
        return -1;
    }
    return 0;
}

/* the model of the parameters at the die temperature t [K]: the structure (sense mode, 1/f
 * processes), the damping at the reference, the allocation, then model_at */
static int build(NativeInstance *inst, Model *g, double t) {
    g->fr = native_value(inst, "force_rebalance") != 0.0;
    g->kick = native_value(inst, "rate_step_kick") != 0.0;
    g->noisy = native_value(inst, "noise_enabled") != 0.0;
    variant(g->fr, &g->variant);
    if (reference_damping(inst, g) != 0) return -1;
    g->nonlinear = native_value(inst, "geometric_nonlinearity") != 0.0;
    if (g->nonlinear) { /* the operating point, and the nominal device's calibration there */
        double ds;
        if (operating_point(inst, native_value(inst, "drive_amplitude_setpoint"), &g->op) != 0)
            return -1;
        if (!(harmonic_balance(&g->op, GS_CAL_M33, g->c_ref[10], GS_CAL_K33,
                               GS_CAL_W * g->op.ratio, &ds) > 0.0)) {
            parametric_resonance(inst, &g->op, "nominal device", GS_CAL_W * g->op.ratio);
            return -1;
        }
        native_info(inst, "GyroSensor: operating point at the drive amplitude %.17g rad: peak "
                    "%.17g rad, drive frequency ratio %.17g, tilt stiffening %.17g and 2 f_D depth "
                    "%.17g, bounce stiffening %.17g and 2 f_D depth %.17g", g->op.amplitude,
                    g->op.peak, g->op.ratio, g->op.t_mean, tilt_modulation(&g->op),
                    g->op.b_mean, bounce_modulation(&g->op));
    }
    g->nf = flicker(inst, g->noisy, g->poles, g->flicker_b2);
    g->nc = g->variant.nc;
    g->n = g->variant.nc + 4 * g->nf + 2;
    if (allocate(inst, g) != 0) return native_error(inst, "out of memory"), -1;
    return model_at(inst, g, t);
}

static void outputs(NativeInstance *inst, const Model *g, const double *x) {
    double *values = native_values(inst);
    for (int r = 0; r < GS_OUTPUTS; r++) {
        double acc = 0.0;
        for (int j = 0; j < g->n; j++) acc += g->C[(size_t)r * g->n + j] * x[j];
        if (g->vr_out[r] >= 0) values[g->vr_out[r]] = acc;
    }
}

static int initialize(NativeInstance *inst) {
    Model *g;
    double *x;
    if (check_parameters(inst) != 0) return -1;
    g = native_alloc(inst, 1, sizeof(Model));
    if (g == NULL) return native_error(inst, "out of memory"), -1;
    native_set_model_data(inst, g);
    for (int i = 0; i < 3; i++) g->vr_in[i] = native_vr(INPUT_NAMES[i]);
    for (int i = 0; i < GS_OUTPUTS; i++) g->vr_out[i] = native_vr(OUTPUT_NAMES[i]);
    if ((g->vr_temperature = native_require(inst, "die_temperature")) < 0) return -1;
    if (build(inst, g, native_values(inst)[g->vr_temperature]) != 0) return -1;
    native_seed(inst, 0, (uint64_t)native_value(inst, "noise_seed"));
    /* dynamic state: x (n), then the previous rate sample, the model's temperature and phase */
    x = native_dynamic(inst, g->n + N_DYN_EXTRA);
    if (x == NULL) return native_error(inst, "out of memory"), -1;
    memset(x, 0, sizeof(double) * (size_t)(g->n + N_DYN_EXTRA));
    x[g->n + DYN_TEMPERATURE] = g->temperature;
    x[g->n + DYN_PHASE] = native_value(inst, "drive_phase");
    if (initial_state(inst, g, x) != 0) return -1;
    outputs(inst, g, x);
    native_info(inst, "GyroSensor: %d states (%d 1/f), carrier %.17g rad/s, spectral radius "
                "%g 1/s", g->n, 4 * g->nf, g->carrier, g->rho);
    return 0;
}

/* RateSampling.step: v = [rates, 1, ramp, inertial (W' or dW times cos phi, sin phi)];
 * before: the dynamic state after x (DYN_BEFORE ...) */
static void step_inputs(NativeInstance *inst, Model *g, double *before, double t, double h) {
    const double *values = native_values(inst);
    double now[3], ramp[3] = {0.0, 0.0, 0.0}, in[3] = {0.0, 0.0, 0.0};
    int derived = 0, changed = 0;
    for (int i = 0; i < 3; i++) {
        now[i] = values[g->vr_in[i]];
        if (native_derivative(inst, g->vr_in[i]) != 0.0) derived = 1;
        if (before[3] != 0.0 && now[i] != before[i]) changed = 1;
    }
    if (!g->kick && derived) { /* the rate is linear over the step */
        for (int i = 0; i < 3; i++) ramp[i] = in[i] = native_derivative(inst, g->vr_in[i]);
    } else if (changed) { /* a rate step (kick) or the change over the step */
        for (int i = 0; i < 3; i++) in[i] = g->kick ? now[i] - before[i] : (now[i] - before[i]) / h;
    }
    {
        const double phi = g->carrier * t + before[DYN_PHASE], c = cos(phi), s = sin(phi);
        const int any = in[0] != 0.0 || in[1] != 0.0 || in[2] != 0.0;
        for (int i = 0; i < 3; i++) {
            g->v[i] = now[i];
            g->v[4 + i] = ramp[i];
            g->v[7 + i] = any ? c * in[i] : 0.0;
            g->v[10 + i] = any ? s * in[i] : 0.0;
            before[i] = now[i];
        }
        g->v[3] = 1.0;
        before[3] = 1.0;
    }
}

/* the model of the step from t [s]: the one of the dynamic state's temperature (rebuilt if a
 * restored state or a rejected step changed it), rebuilt at the die temperature input when
 * that differs from it by more than GS_TEMPERATURE_STEP, the drive phase at t = 0 moved to
 * keep the phase at t; 0, or -1 if a model cannot be built */
static int follow_temperature(NativeInstance *inst, Model *g, double *extra, double t) {
    const double wanted = native_values(inst)[g->vr_temperature];
    double before;
    if (!(g->temperature == extra[DYN_TEMPERATURE])
        && model_at(inst, g, extra[DYN_TEMPERATURE]) != 0)
        return -1;
    if (!(fabs(wanted - extra[DYN_TEMPERATURE]) > GS_TEMPERATURE_STEP)) return 0;
    before = g->carrier;
    if (model_at(inst, g, wanted) != 0) return -1;
    native_info(inst, "GyroSensor: the model rebuilt at %.17g K (carrier %.17g rad/s)", wanted,
                g->carrier);
    extra[DYN_PHASE] += (before - g->carrier) * t;
    extra[DYN_TEMPERATURE] = wanted;
    return 0;
}

static int step(NativeInstance *inst, double t, double h) {
    Model *g = native_model_data(inst);
    double *x = native_dynamic(inst, g->n + N_DYN_EXTRA), *u = g->u;
    const int n = g->n;
    Step *s;
    if (follow_temperature(inst, g, x + n, t) != 0) {
        native_warning(inst, "GyroSensor: no model at the die temperature %g K: step rejected",
                       native_values(inst)[g->vr_temperature]);
        return 1;
    }
    s = step_for(inst, g, h);
    if (s == NULL) return 1;
    step_inputs(inst, g, x + n, t, h);
    memcpy(u, x, sizeof(double) * (size_t)n);
    memcpy(u + n, g->v, sizeof(double) * GS_NU);
    for (int j = 0; j < s->rank; j++) u[n + GS_NU + j] = native_normal(inst, 0);
    for (int i = 0; i < n; i++) { /* x <- Phi x + G v + F z */
        double acc = 0.0;
        for (int e = s->start[i]; e < s->start[i + 1]; e++) acc += s->val[e] * u[s->col[e]];
        g->xn[i] = acc;
    }
    memcpy(x, g->xn, sizeof(double) * (size_t)n);
    outputs(inst, g, x);
    return 0;
}

const NativeModel NATIVE_MODEL = {initialize, step, release};
