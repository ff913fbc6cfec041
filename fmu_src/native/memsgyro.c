/* MemsGyro: the linear reduced-order dual-axis gyroscope, the C port of the Python MemsGyro
 * slave's linear step (fmu_src/mems_gyro_slave.py, reduced_order/models/plant.py).
 *
 * Equations (ModalModel, SI): M q'' + (C + G(W)) q' + K q = B u - b W' (+ Brownian forces),
 * q = (theta_1, theta_2, theta_3 [rad], x_1 [m]), u = (torque_1..3 [N m], force_1 [N],
 * accel_1 [m/s^2]); M, K, g, g23, b, m_B* baked at build time at the design's reference
 * temperature (memsgyro_data.py), the damping C = diag(omega M / Q) with the tilt anisodamping
 * and the drive-tilt damping coupling built here from the run-time quality factors,
 * damping_axis_angle and damping_coupling_2/3 (native_damping.h); then the whole model is
 * scaled by similarity to the material at the run-time `temperature` (native_temperature.h),
 * the calculated parameters and the output bounds with it.
 *
 * Buffer coordinates (reduced_order.models.stepper.BUFFER): z = (theta_1..3, theta_1..3_dot,
 * x_1, x_1_dot, torque_1..3, force_1, accel_1), 13 entries; the rates W = (rate_1..3) [rad/s].
 * The generator [[A(W), B], [0, 0]] (13 x 13) is affine in W: A(W) = A0 + sum_i W_i A_i.
 *
 * One step h: the exact zero-order-hold map [Phi, Gamma] = top 8 rows of expm(h G(W)), by one
 * of two exact paths (as ExactStepper; reduced_order/models/stepper.py):
 *
 * Dyson path (a step size used repeatedly): the Dyson expansion to second order about an anchor
 * W* on a grid of spacing D(h), Phi(W* + d) = sum over the monomials 1, d_i, d_i d_j of
 * coefficients from Van Loan's block-triangular exponentials; the grid spacing keeps the
 * neglected third-order term below 1e-13 of the state, the rounding of expm itself. The
 * coefficients (and the noise factor) of each (h, anchor) are memoised in a bounded cache, so a
 * step of a known (h, anchor) costs the combination of the coefficients (rates changing) or one
 * matrix-vector product (rates constant).
 *
 * Direct path (any other step): the map at the actual (h, W) from one small matrix exponential
 * per block (drive-tilt 9 x 9 with its inputs and bounce 4 x 4, or the coupled 13 x 13 of an
 * imperfect device) in the power-of-two scaled coordinates, and with noise the covariance of
 * that step (Van Loan, per block); no 3n x 3n exponential, no allocation (work in the memo).
 *
 * Which path (the decision state, stepper.py's rule): a step size gets Dyson anchors once it was
 * used in ANCHOR_AFTER (32) consecutive steps; until then, and for step sizes that vary, the
 * direct path is taken. The anchored step sizes (the last MAX_ANCHORED, oldest first) and the
 * current run's step size and count are part of the dynamic state (the FMU state), with the
 * previous rate sample. Every memo (the anchors, the last map of each path) is a pure memo: a
 * step is a function of (h, values, dynamic state) only, so an FMU state restored into a fresh
 * instance repeats the trajectory bit for bit.
 *
 * The rates (reduced_order.models.rate_sampling): by default samples of a smooth motion (the
 * inertial torques -b (W_k - W_{k-1}) / h over the step, Coriolis at the held sample); with
 * input derivatives the rate is linear over the step (acceleration W', Coriolis at the mean);
 * with rate_step_kick a change dW is a rate step, the velocities jump by -M^-1 b dW. The
 * previous sample is the dynamic state (none before the first step).
 *
 * Noise: the exact Brownian increment of the damping (fluctuation-dissipation, intensity
 * 2 k_B T M^-1 C M^-1 on the velocities) with the covariance of (h, anchor) on the Dyson path,
 * of (h, W) on the direct path; one normal stream.
 */
#include <math.h>
#include <string.h>

#include "native_damping.h"
#include "native_linalg.h"
#include "native_model.h"
#include "native_temperature.h"

/* ---- baked at build time (memsgyro_data.py): the device at its reference temperature ---- */
extern const double MG_MASS[16];        /* M [kg m^2 ... kg], row-major, coordinates q */
extern const double MG_STIFFNESS[16];   /* K [N m/rad ... N/m] */
extern const double MG_G;               /* drive-tilt gyroscopic coupling g [kg m^2] */
extern const double MG_G23;             /* tilt-tilt gyroscopic coupling g23 [kg m^2] */
extern const double MG_CRITICAL[3];     /* omega M of drive, tilt, bounce [N m s/rad, N s/m] */
extern const double MG_INERTIAL[3];     /* inertial participations b_D, b_T, b_T [kg m^2] */
extern const double MG_BOUNCE_PARTICIPATION; /* m_B* [kg] */
extern const double MG_F_DRIVE, MG_F_TILT, MG_F_BOUNCE; /* [Hz] */
extern const double MG_ANGULAR_GAIN;    /* g / M_T [1] */
extern const double MG_TILT_SPLIT;      /* [Hz] */
extern const double MG_OUTPUT_BOUNDS[8]; /* |output| bounds, buffer order [rad, rad/s, m, m/s] */

#define NQ 4          /* coordinates */
#define NS 8          /* states */
#define NU 5          /* held inputs */
#define NZ 13         /* states and inputs: the buffer's first 13 entries */
#define NMONO 10      /* 1, d1, d2, d3, d1^2, d1 d2, d1 d3, d2^2, d2 d3, d3^2 */
#define CACHE_SIZE 64 /* memoised (h, anchor) entries */
#define ANCHOR_AFTER 32 /* consecutive steps of one size after which it gets Dyson anchors */
#define MAX_ANCHORED 8  /* anchored step sizes remembered (the oldest dropped first) */
/* the dynamic state: whether there is a previous rate sample, the previous rates, and the
 * decision state (the current run's step size and length, capped at ANCHOR_AFTER, the number
 * of anchored step sizes and those, oldest first; the unused slots 0) */
#define DYN_HAS_PREVIOUS 0
#define DYN_RATES 1
#define DYN_RUN_STEP 4
#define DYN_RUN_COUNT 5
#define DYN_N_ANCHORED 6
#define DYN_ANCHORED 7
#define NDYN (DYN_ANCHORED + MAX_ANCHORED)
#define BIG (3 * NZ)  /* largest Van Loan matrix */
#define BOLTZMANN 1.380649e-23       /* [J/K] */
#define REMAINDER_TOLERANCE 1e-13    /* relative third-order Dyson term (stepper.py) */
#define PIVOT_TOLERANCE 1e-10        /* relative pivot of a noise-free direction */
#define SQRT_HALF 0.70710678118654752440

/* buffer position of each ModalModel state (theta_1..3, x_1, their rates) */
static const int STATE_POS[NS] = {0, 1, 2, 6, 3, 4, 5, 7};
/* buffer positions of the velocities q' */
static const int VELOCITY_POS[NQ] = {3, 4, 5, 7};
/* the pairs (i, j), i <= j, of the second-order monomials */
static const int PAIR_I[6] = {0, 0, 0, 1, 1, 2}, PAIR_J[6] = {0, 1, 2, 1, 2, 2};
static const char *const STATE_NAMES[NS] = {"theta_1", "theta_2", "theta_3", "theta_1_dot",
                                            "theta_2_dot", "theta_3_dot", "x_1", "x_1_dot"};
static const char *const INPUT_NAMES[NU] = {"torque_1", "torque_2", "torque_3", "force_1",
                                            "accel_1"};
static const char *const RATE_NAMES[3] = {"rate_1", "rate_2", "rate_3"};
static const char *const INITIAL_NAMES[NQ] = {"initial_theta_1", "initial_theta_2",
                                              "initial_theta_3", "initial_x_1"};

enum { MAP_NONE, MAP_DYSON, MAP_DIRECT };

/* a block of the generator: its state rows and its z columns (states first) */
typedef struct {
    int n, ncols;       /* states, columns (states and inputs) */
    int cols[NZ];       /* buffer positions; the first n are the block's states */
    int rate_dependent; /* the rates couple its velocities */
} Block;

/* the device at the run-time temperature (modal_model_at_temperature of the baked one) */
typedef struct {
    double mass[NQ * NQ];      /* D M D [kg m^2 ... kg] */
    double stiffness[NQ * NQ]; /* e s D K D [N m/rad ... N/m] */
    double damping[NQ * NQ];   /* sqrt(e s) / q D C D [N m s/rad ... N s/m] */
    double g, g23;             /* s^2 g, s^2 g23 [kg m^2] */
    double inertial[3];        /* s^2 b [kg m^2] */
    double frequency_ratio;    /* sqrt(e s) [1] */
} Device;

/* the memoised data of one (h, anchor) */
typedef struct {
    int used;
    double h, k[3];                /* step [s] and anchor grid indices */
    double stack[NMONO][NS * NZ];  /* Dyson coefficients acting on z, buffer coordinates */
    double noise[NS * NS];         /* F with F F^T = step covariance at the anchor */
} Anchor;

typedef struct {
    Device dev;
    int vr_state[NS], vr_input[NU], vr_rate[3];
    int kick, noisy;
    double gen[NZ * NZ];         /* [[A0, B], [0, 0]], buffer coordinates */
    double dgen[3][NZ * NZ];     /* A_i: d gen / d W_i [1] */
    double jump[NQ * 3];         /* velocity jump per unit rate step, rows VELOCITY_POS */
    double scale[NZ];            /* power-of-two scale of each z entry */
    double intensity[NS * NS];   /* noise intensity L L^T [state^2 / s] */
    double reach;                /* (6 tol)^(1/3) / max |A_i| [1] */
    Block blocks[2];
    int n_blocks;
    int n_dependent;             /* entries of the map that depend on the rates */
    int dependent[NS * NZ];      /* their positions (row * NZ + column) */
    Anchor *cache;
    int next_slot, last;         /* round-robin replacement; the last entry used */
    int map_kind;                /* the map below is that of (map_h, map_rates) by: */
    double map_h, map_rates[3];  /*   MAP_NONE (none), MAP_DYSON or MAP_DIRECT */
    double map[NS * NZ];
    double direct_noise[NS * NS]; /* the noise factor at (map_h, map_rates) of MAP_DIRECT */
    int noise_blocks;            /* 2: the noise separates as the blocks; 1: one 8 x 8 */
    double *work;                /* expm work space */
    double *big, *big_exp;       /* BIG x BIG matrices */
} Memo;

/* ============================================================ small matrix helpers ====== */

/* power of two nearest x > 0 (1 for x not positive or not finite) */
static double nearest_power_of_two(double x) {
    int e;
    double m;
    if (!(x > 0.0) || !isfinite(x)) return 1.0;
    m = frexp(x, &e); /* x = m 2^e, m in [0.5, 1) */
    return ldexp(1.0, m < SQRT_HALF ? e - 1 : e);
}

/* max |a_k| over n entries */
static double max_abs(int n, const double *a) {
    double v = 0.0;
    for (int k = 0; k < n; k++) v = fmax(v, fabs(a[k]));
    return v;
}

/* M^-1 (4 x 4) of the device's mass matrix; 0 or -1 if singular */
static int inverse_mass(const Device *dev, double *Minv) {
    double M[NQ * NQ];
    int piv[NQ];
    memcpy(M, dev->mass, sizeof M);
    memset(Minv, 0, sizeof(double) * NQ * NQ);
    for (int i = 0; i < NQ; i++) Minv[i * NQ + i] = 1.0;
    return nl_solve(NQ, NQ, M, Minv, piv);
}

/* ============================================================ the equations ============= */

/* C (4 x 4) at the reference temperature [N m s/rad, N s/m]: diag(omega M / Q) with the tilt
 * pair's block of its own principal axes (native_damping.h; the drive-tilt coupling is added
 * by the caller) */
static void damping_matrix(double q_drive, double q2, double q3, double q_bounce,
                           double angle, double *C) {
    double tilt[4];
    nd_tilt_block(MG_CRITICAL[1], q2, q3, angle, tilt);
    memset(C, 0, sizeof(double) * NQ * NQ);
    C[0] = MG_CRITICAL[0] / q_drive;
    C[1 * NQ + 1] = tilt[0];
    C[1 * NQ + 2] = tilt[1];
    C[2 * NQ + 1] = tilt[2];
    C[2 * NQ + 2] = tilt[3];
    C[3 * NQ + 3] = MG_CRITICAL[2] / q_bounce;
}

/* G_i (4 x 4): the gyroscopic matrix per unit rate about E(i+1) [kg m^2] */
static void gyroscopic_unit(const Device *dev, int i, double *G) {
    memset(G, 0, sizeof(double) * NQ * NQ);
    if (i == 0) {
        G[1 * NQ + 2] = -dev->g23;
        G[2 * NQ + 1] = dev->g23;
    } else if (i == 1) {
        G[0 * NQ + 2] = dev->g;
        G[2 * NQ + 0] = -dev->g;
    } else {
        G[0 * NQ + 1] = -dev->g;
        G[1 * NQ + 0] = dev->g;
    }
}

/* the generator [[A0, B], [0, 0]] in buffer coordinates:
 * A0 = [[0, I], [-M^-1 K, -M^-1 C]], B = [0; M^-1 Bq], Bq = [I4 | (0, 0, 0, -m_B*)] */
static void build_generator(const Device *dev, const double *Minv, double *gen) {
    double MK[NQ * NQ], MC[NQ * NQ], Bq[NQ * NU], MB[NQ * NU];
    const double *C = dev->damping;
    nl_matmul(NQ, NQ, NQ, Minv, dev->stiffness, MK);
    nl_matmul(NQ, NQ, NQ, Minv, C, MC);
    memset(Bq, 0, sizeof Bq);
    for (int a = 0; a < NQ; a++) Bq[a * NU + a] = 1.0;
    Bq[3 * NU + 4] = -MG_BOUNCE_PARTICIPATION;
    nl_matmul(NQ, NQ, NU, Minv, Bq, MB);
    memset(gen, 0, sizeof(double) * NZ * NZ);
    for (int a = 0; a < NQ; a++) {
        int qa = STATE_POS[a], va = STATE_POS[NQ + a];
        gen[qa * NZ + va] = 1.0;
        for (int b = 0; b < NQ; b++) {
            gen[va * NZ + STATE_POS[b]] = -MK[a * NQ + b];
            gen[va * NZ + STATE_POS[NQ + b]] = -MC[a * NQ + b];
        }
        for (int j = 0; j < NU; j++) gen[va * NZ + NS + j] = MB[a * NU + j];
    }
}

/* A_i = d A / d W_i = [[0, 0], [0, -M^-1 G_i]] in buffer coordinates */
static void build_rate_generators(const Device *dev, const double *Minv,
                                  double dgen[3][NZ * NZ]) {
    double G[NQ * NQ], MG[NQ * NQ];
    for (int i = 0; i < 3; i++) {
        gyroscopic_unit(dev, i, G);
        nl_matmul(NQ, NQ, NQ, Minv, G, MG);
        memset(dgen[i], 0, sizeof(double) * NZ * NZ);
        for (int a = 0; a < NQ; a++)
            for (int b = 0; b < NQ; b++)
                dgen[i][VELOCITY_POS[a] * NZ + VELOCITY_POS[b]] = -MG[a * NQ + b];
    }
}

/* the velocity jump per unit rate step, -M^-1 diag(b) (rows: the velocities q') [1, m/rad] */
static void build_jump(const Device *dev, const double *Minv, double *jump) {
    for (int a = 0; a < NQ; a++)
        for (int i = 0; i < 3; i++) jump[a * 3 + i] = Minv[a * NQ + i] * -dev->inertial[i];
}

/* noise intensity L L^T = 2 k_B T M^-1 C M^-1 on the velocities [state^2 / s] */
static void build_intensity(const double *Minv, const double *C, double temperature,
                            double *W) {
    double MC[NQ * NQ], MCM[NQ * NQ];
    nl_matmul(NQ, NQ, NQ, Minv, C, MC);
    nl_matmul(NQ, NQ, NQ, MC, Minv, MCM);
    memset(W, 0, sizeof(double) * NS * NS);
    for (int a = 0; a < NQ; a++)
        for (int b = 0; b < NQ; b++)
            W[VELOCITY_POS[a] * NS + VELOCITY_POS[b]] =
                2.0 * BOLTZMANN * temperature * 0.5 * (MCM[a * NQ + b] + MCM[b * NQ + a]);
}

/* power-of-two scales of z: a coordinate 1 / sqrt(K_ii), its velocity 1 / sqrt(M_ii) (the
 * states at equal energy: A is balanced, rad, rad/s ~ 1e5 rad and metres on one footing),
 * an input such that its column of the scaled generator is as large as the scaled A */
static void build_scales(const Device *dev, const double *gen, double *scale) {
    double a_max = 0.0;
    for (int a = 0; a < NQ; a++) {
        scale[STATE_POS[a]] = nearest_power_of_two(1.0 / sqrt(dev->stiffness[a * NQ + a]));
        scale[STATE_POS[NQ + a]] = nearest_power_of_two(1.0 / sqrt(dev->mass[a * NQ + a]));
    }
    for (int r = 0; r < NS; r++)
        for (int c = 0; c < NS; c++)
            a_max = fmax(a_max, fabs(gen[r * NZ + c]) * scale[c] / scale[r]);
    for (int j = NS; j < NZ; j++) {
        double col = 0.0;
        for (int r = 0; r < NS; r++) col = fmax(col, fabs(gen[r * NZ + j]) / scale[r]);
        scale[j] = col > 0.0 ? nearest_power_of_two(a_max / col) : 1.0;
    }
}

/* non-zero when an entry of the rows x cols submatrix of the NZ x NZ matrix a is non-zero */
static int any_nonzero(const double *a, const int *rows, int n_rows, const int *cols,
                       int n_cols) {
    for (int r = 0; r < n_rows; r++)
        for (int c = 0; c < n_cols; c++)
            if (a[rows[r] * NZ + cols[c]] != 0.0) return 1;
    return 0;
}

/* the positions of the map entries of the rate-dependent blocks */
static void list_dependent_entries(Memo *m) {
    m->n_dependent = 0;
    for (int b = 0; b < m->n_blocks; b++) {
        const Block *blk = &m->blocks[b];
        if (!blk->rate_dependent) continue;
        for (int a = 0; a < blk->n; a++)
            for (int c = 0; c < blk->ncols; c++)
                m->dependent[m->n_dependent++] = blk->cols[a] * NZ + blk->cols[c];
    }
}

/* the blocks: drive-tilt (rate dependent) and bounce, or one block when an imperfect device
 * couples them (as ExactStepper) */
static void build_blocks(Memo *m) {
    static const int DT_Z[9] = {0, 1, 2, 3, 4, 5, 8, 9, 10}, BO_Z[4] = {6, 7, 11, 12};
    static const int ALL_Z[NZ] = {0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11, 12};
    int coupled = any_nonzero(m->gen, DT_Z, 6, BO_Z, 4) || any_nonzero(m->gen, BO_Z, 2, DT_Z, 9);
    for (int i = 0; i < 3; i++) coupled = coupled || any_nonzero(m->dgen[i], BO_Z, 2, ALL_Z, NZ);
    if (coupled) {
        m->n_blocks = 1;
        m->blocks[0] = (Block){NS, NZ, {0}, 1};
        memcpy(m->blocks[0].cols, ALL_Z, sizeof ALL_Z);
        list_dependent_entries(m);
        return;
    }
    m->n_blocks = 2;
    m->blocks[0] = (Block){6, 9, {0}, 1};
    memcpy(m->blocks[0].cols, DT_Z, sizeof DT_Z);
    m->blocks[1] = (Block){2, 4, {0}, 0};
    memcpy(m->blocks[1].cols, BO_Z, sizeof BO_Z);
    list_dependent_entries(m);
}

/* ============================================================ the Dyson anchors ========= */

/* grid spacing D(h) of the anchor rates [rad/s]: within half a spacing on each axis,
 * |d|_1 <= 1.5 D, the remainder (h a |d|_1)^3 / 6 stays below REMAINDER_TOLERANCE */
static double rate_grid(const Memo *m, double h) { return m->reach / (1.5 * fabs(h)); }

/* power-of-two unit [rad/s] in which the Dyson coefficients are computed, about the grid
 * spacing: the offsets from an anchor are of order one in it, so the rounding of the Van Loan
 * exponentials reaches the map unamplified, and no coefficient under- or overflows for any h */
static double rate_unit(const Memo *m, double h) {
    return nearest_power_of_two(rate_grid(m, h));
}

/* the block's scaled h G(W) restricted to its columns, ncols x ncols */
static void block_generator(const Memo *m, const Block *blk, double h, const double *w,
                            double *X) {
    int N = blk->ncols;
    for (int a = 0; a < N; a++)
        for (int b = 0; b < N; b++) {
            int r = blk->cols[a], c = blk->cols[b], k = r * NZ + c;
            double g = m->gen[k] + w[0] * m->dgen[0][k] + w[1] * m->dgen[1][k]
                       + w[2] * m->dgen[2][k];
            X[a * N + b] = h * g * m->scale[c] / m->scale[r];
        }
}

/* the block's scaled h sum_i e_i A_i, the generator's change for the rate change e [rad/s] */
static void block_rate_generator(const Memo *m, const Block *blk, double h, const double *e,
                                 double *E) {
    int N = blk->ncols;
    for (int a = 0; a < N; a++)
        for (int b = 0; b < N; b++) {
            int r = blk->cols[a], c = blk->cols[b], k = r * NZ + c;
            double g = e[0] * m->dgen[0][k] + e[1] * m->dgen[1][k] + e[2] * m->dgen[2][k];
            E[a * N + b] = h * g * m->scale[c] / m->scale[r];
        }
}

/* expm of the block upper-bidiagonal [[X, E, 0], [0, X, E], [0, 0, X]] of n_diag (1 to 3)
 * diagonal blocks N x N into m->big_exp (leading dimension n_diag N): its block (0, 1) is the
 * first-order Dyson term L(E), its block (0, 2) the second-order Q(E) (Van Loan); E is not
 * read for n_diag = 1 */
static int van_loan(Memo *m, int N, int n_diag, const double *X, const double *E) {
    int L = n_diag * N;
    memset(m->big, 0, sizeof(double) * (size_t)L * (size_t)L);
    for (int k = 0; k < n_diag; k++)
        for (int a = 0; a < N; a++)
            for (int b = 0; b < N; b++) {
                m->big[(k * N + a) * L + k * N + b] = X[a * N + b];
                if (k + 1 < n_diag) m->big[(k * N + a) * L + (k + 1) * N + b] = E[a * N + b];
            }
    return nl_expm(L, m->big, m->big_exp, m->work);
}

/* out (buffer coordinates, 8 x 13) = factor times the block's rows of block column blk_col
 * of the matrix src (leading dimension ld, the block's scaled coordinates), scaled back to
 * physical units; the other entries of out untouched */
static void store_block(const Memo *m, const Block *blk, const double *src, int ld, int blk_col,
                        double factor, double *out) {
    int N = blk->ncols;
    for (int a = 0; a < blk->n; a++)
        for (int b = 0; b < N; b++) {
            int r = blk->cols[a], c = blk->cols[b];
            double v = src[a * ld + blk_col * N + b] * factor;
            out[r * NZ + c] = v * m->scale[r] / m->scale[c];
        }
}

/* store_block from m->big_exp, the Van Loan exponential of n_diag diagonal blocks */
static void store_coefficient(const Memo *m, const Block *blk, int n_diag, int blk_col,
                              double factor, double *out) {
    store_block(m, blk, m->big_exp, n_diag * blk->ncols, blk_col, factor, out);
}

/* the block's d_i d_j coefficient Q(E_i + E_j) - Q_ii - Q_jj (polarisation), i < j, from
 * the Q(E_i + E_j) in out */
static void subtract_squares(const Block *blk, const double *qii, const double *qjj,
                             double *out) {
    for (int a = 0; a < blk->n; a++)
        for (int b = 0; b < blk->ncols; b++) {
            int k = blk->cols[a] * NZ + blk->cols[b];
            out[k] = out[k] - qii[k] - qjj[k];
        }
}

/* index of the monomial d_i d_j (i <= j) in the stack */
static int pair_monomial(int i, int j) {
    for (int p = 0; p < 6; p++)
        if (PAIR_I[p] == i && PAIR_J[p] == j) return 4 + p;
    return -1;
}

/* the Dyson coefficients of one block at the anchor w [rad/s]: 0 or -1 */
static int block_dyson(Memo *m, const Block *blk, double h, const double *w, Anchor *e) {
    double X[NZ * NZ], E[NZ * NZ], dir[3];
    double unit = rate_unit(m, h), per_unit = 1.0 / unit, per_unit2 = per_unit * per_unit;
    block_generator(m, blk, h, w, X);
    if (van_loan(m, blk->ncols, 1, X, NULL) != 0) return -1;
    store_coefficient(m, blk, 1, 0, 1.0, e->stack[0]);
    if (!blk->rate_dependent) return 0;
    for (int i = 0; i < 3; i++) { /* L_i and Q_ii */
        dir[0] = dir[1] = dir[2] = 0.0;
        dir[i] = unit;
        block_rate_generator(m, blk, h, dir, E);
        if (van_loan(m, blk->ncols, 3, X, E) != 0) return -1;
        store_coefficient(m, blk, 3, 1, per_unit, e->stack[1 + i]);
        store_coefficient(m, blk, 3, 2, per_unit2, e->stack[pair_monomial(i, i)]);
    }
    for (int p = 0; p < 6; p++) { /* d_i d_j, i < j */
        int i = PAIR_I[p], j = PAIR_J[p];
        if (i == j) continue;
        dir[0] = dir[1] = dir[2] = 0.0;
        dir[i] = dir[j] = unit;
        block_rate_generator(m, blk, h, dir, E);
        if (van_loan(m, blk->ncols, 3, X, E) != 0) return -1;
        store_coefficient(m, blk, 3, 2, per_unit2, e->stack[4 + p]);
        subtract_squares(blk, e->stack[pair_monomial(i, i)], e->stack[pair_monomial(j, j)],
                         e->stack[4 + p]);
    }
    return 0;
}

/* the state matrix A(w) (8 x 8) in the scaled buffer coordinates */
static void scaled_state_matrix(const Memo *m, const double *w, double *As) {
    for (int r = 0; r < NS; r++)
        for (int c = 0; c < NS; c++) {
            int k = r * NZ + c;
            double a = m->gen[k] + w[0] * m->dgen[0][k] + w[1] * m->dgen[1][k]
                       + w[2] * m->dgen[2][k];
            As[r * NS + c] = a * m->scale[c] / m->scale[r];
        }
}

/* F (8 x 8) with F F^T = the covariance of the Brownian increment over h at the rates w
 * (Van Loan's integral in the scaled states, per block when the noise separates as the
 * blocks, factored there): 0 or -1 */
static int noise_factor(Memo *m, double h, const double *w, double *F) {
    double As[NS * NS], Ws[NS * NS], Qs[NS * NS], Fs[NS * NS];
    double Ab[NS * NS], Wb[NS * NS], Qb[NS * NS];
    int iwork[NS];
    scaled_state_matrix(m, w, As);
    for (int r = 0; r < NS; r++)
        for (int c = 0; c < NS; c++)
            Ws[r * NS + c] = m->intensity[r * NS + c] / m->scale[r] / m->scale[c];
    if (m->noise_blocks == 1) {
        if (nl_step_covariance(NS, As, Ws, h, Qs, m->work) != 0) return -1;
    } else {
        memset(Qs, 0, sizeof Qs);
        for (int b = 0; b < m->n_blocks; b++) {
            const Block *blk = &m->blocks[b];
            int n = blk->n;
            for (int i = 0; i < n; i++)
                for (int j = 0; j < n; j++) {
                    Ab[i * n + j] = As[blk->cols[i] * NS + blk->cols[j]];
                    Wb[i * n + j] = Ws[blk->cols[i] * NS + blk->cols[j]];
                }
            if (nl_step_covariance(n, Ab, Wb, h, Qb, m->work) != 0) return -1;
            for (int i = 0; i < n; i++)
                for (int j = 0; j < n; j++) Qs[blk->cols[i] * NS + blk->cols[j]] = Qb[i * n + j];
        }
    }
    nl_psd_factor(NS, Qs, Fs, PIVOT_TOLERANCE, m->work, iwork);
    for (int r = 0; r < NS; r++)
        for (int c = 0; c < NS; c++) F[r * NS + c] = Fs[r * NS + c] * m->scale[r];
    for (int k = 0; k < NS * NS; k++)
        if (!isfinite(F[k])) return -1;
    return 0;
}

/* the anchor rates [rad/s] of the grid indices k for step h */
static void anchor_rates(const Memo *m, double h, const double *k, double *w) {
    double D = rate_grid(m, h);
    for (int i = 0; i < 3; i++) w[i] = k[i] == 0.0 ? 0.0 : k[i] * D;
}

/* fill the entry e for (h, k): the Dyson coefficients of every block and the noise factor */
static int compute_anchor(Memo *m, double h, const double *k, Anchor *e) {
    double w[3];
    anchor_rates(m, h, k, w);
    memset(e->stack, 0, sizeof e->stack);
    for (int b = 0; b < m->n_blocks; b++)
        if (block_dyson(m, &m->blocks[b], h, w, e) != 0) return -1;
    if (m->noisy && noise_factor(m, h, w, e->noise) != 0) return -1;
    e->h = h;
    memcpy(e->k, k, sizeof e->k);
    e->used = 1;
    return 0;
}

/* whether m->map is that of (h, w) by the path kind */
static int map_is(const Memo *m, int kind, double h, const double *w) {
    return m->map_kind == kind && m->map_h == h && m->map_rates[0] == w[0]
           && m->map_rates[1] == w[1] && m->map_rates[2] == w[2];
}

static void set_map_key(Memo *m, int kind, double h, const double *w) {
    m->map_kind = kind;
    m->map_h = h;
    memcpy(m->map_rates, w, sizeof m->map_rates);
}

static int all_finite(int n, const double *a) {
    for (int k = 0; k < n; k++)
        if (!isfinite(a[k])) return 0;
    return 1;
}

static int anchor_is(const Anchor *e, double h, const double *k) {
    return e->used && e->h == h && e->k[0] == k[0] && e->k[1] == k[1] && e->k[2] == k[2];
}

/* the memoised entry of (h, k), computed into the next slot if new; NULL on failure */
static Anchor *find_anchor(Memo *m, double h, const double *k) {
    Anchor *e;
    if (m->last >= 0 && anchor_is(&m->cache[m->last], h, k)) return &m->cache[m->last];
    for (int s = 0; s < CACHE_SIZE; s++)
        if (anchor_is(&m->cache[s], h, k)) {
            m->last = s;
            return &m->cache[s];
        }
    e = &m->cache[m->next_slot];
    e->used = 0;
    if (m->map_kind == MAP_DYSON) m->map_kind = MAP_NONE; /* may be the replaced entry's */
    if (compute_anchor(m, h, k, e) != 0) {
        e->used = 0;
        return NULL;
    }
    m->last = m->next_slot;
    m->next_slot = (m->next_slot + 1) % CACHE_SIZE;
    return e;
}

/* the exact map [Phi, Gamma] (8 x 13) at the anchor offset d [rad/s] from the anchor's Dyson
 * coefficients (the higher monomials only where the map depends on the rates) */
static void combine_map(const Memo *m, const Anchor *e, const double *d, double *map) {
    double mono[NMONO] = {1.0, d[0], d[1], d[2], d[0] * d[0], d[0] * d[1], d[0] * d[2],
                          d[1] * d[1], d[1] * d[2], d[2] * d[2]};
    memcpy(map, e->stack[0], sizeof(double) * NS * NZ);
    for (int q = 0; q < m->n_dependent; q++) {
        int k = m->dependent[q];
        double s = 0.0;
        for (int p = 1; p < NMONO; p++) s += mono[p] * e->stack[p][k];
        map[k] += s;
    }
}

/* the anchor of (h, w) and the map in m->map (memoised for the last (h, w)); NULL on failure */
static Anchor *step_map(Memo *m, double h, const double *w) {
    double D = rate_grid(m, h), k[3], d[3];
    Anchor *e;
    for (int i = 0; i < 3; i++) {
        k[i] = isfinite(D) ? nearbyint(w[i] / D) : 0.0; /* ties to even, as Python's round */
        if (!isfinite(k[i])) return NULL;
    }
    e = find_anchor(m, h, k);
    if (e == NULL) return NULL;
    if (map_is(m, MAP_DYSON, h, w)) return e;
    anchor_rates(m, h, k, d);
    for (int i = 0; i < 3; i++) d[i] = w[i] - d[i];
    combine_map(m, e, d, m->map);
    set_map_key(m, MAP_DYSON, h, w);
    return e;
}

/* the direct path: the exact map at (h, w) in m->map from one matrix exponential per block
 * (its scaled h G(w), states and inputs), and with noise the step's factor in
 * m->direct_noise (memoised for the last (h, w)): 0, or -1 if not finite */
static int direct_map(Memo *m, double h, const double *w) {
    double X[NZ * NZ], E[NZ * NZ];
    if (map_is(m, MAP_DIRECT, h, w)) return 0;
    m->map_kind = MAP_NONE;
    memset(m->map, 0, sizeof m->map);
    for (int b = 0; b < m->n_blocks; b++) {
        const Block *blk = &m->blocks[b];
        block_generator(m, blk, h, w, X);
        if (nl_expm(blk->ncols, X, E, m->work) != 0) return -1;
        store_block(m, blk, E, blk->ncols, 0, 1.0, m->map);
    }
    if (!all_finite(NS * NZ, m->map)) return -1;
    if (m->noisy && noise_factor(m, h, w, m->direct_noise) != 0) return -1;
    set_map_key(m, MAP_DIRECT, h, w);
    return 0;
}

/* ============================================================ the rate semantics ======= */

/* the die's motion over the step from the held rate sample (rate_sampling.RateSampling):
 * Coriolis rates w [rad/s], angular acceleration acc [rad/s^2] and rate jump [rad/s]; the
 * sample becomes the previous one in the dynamic state (DYN_HAS_PREVIOUS, DYN_RATES) */
static void rate_motion(const Memo *m, NativeInstance *inst, double *dyn, const double *rates,
                        double h, double *w, double *acc, double *jump) {
    int derivatives = 0;
    for (int i = 0; i < 3; i++) {
        w[i] = rates[i];
        acc[i] = jump[i] = 0.0;
    }
    if (!m->kick && native_has_derivatives(inst))
        for (int i = 0; i < 3; i++) {
            acc[i] = native_derivative(inst, m->vr_rate[i]);
            derivatives = derivatives || acc[i] != 0.0;
        }
    if (derivatives) { /* linear rate over the step: Coriolis at its mean */
        for (int i = 0; i < 3; i++) w[i] = rates[i] + 0.5 * h * acc[i];
    } else {
        const double *before = dyn + DYN_RATES;
        int changed = dyn[DYN_HAS_PREVIOUS] != 0.0 && (rates[0] != before[0]
                                                       || rates[1] != before[1]
                                                       || rates[2] != before[2]);
        for (int i = 0; i < 3; i++) {
            double change = changed ? rates[i] - before[i] : 0.0;
            acc[i] = m->kick ? 0.0 : change / h;
            jump[i] = m->kick ? change : 0.0;
        }
    }
    dyn[DYN_HAS_PREVIOUS] = 1.0;
    for (int i = 0; i < 3; i++) dyn[DYN_RATES + i] = rates[i];
}

/* z: the states (after the velocity jump -M^-1 b dW) and the inputs with the inertial
 * torques -b W' added to the held torques */
static void step_vector(const Memo *m, const double *v, const double *acc, const double *jump,
                        double *z) {
    for (int r = 0; r < NS; r++) z[r] = v[m->vr_state[r]];
    for (int j = 0; j < NU; j++) z[NS + j] = v[m->vr_input[j]];
    if (jump[0] != 0.0 || jump[1] != 0.0 || jump[2] != 0.0)
        for (int a = 0; a < NQ; a++)
            z[VELOCITY_POS[a]] += m->jump[a * 3] * jump[0] + m->jump[a * 3 + 1] * jump[1]
                                  + m->jump[a * 3 + 2] * jump[2];
    if (acc[0] != 0.0 || acc[1] != 0.0 || acc[2] != 0.0)
        for (int i = 0; i < 3; i++) z[NS + i] += -m->dev.inertial[i] * acc[i];
}

/* ============================================================ which path ============== */

/* the number of anchored step sizes in the dynamic state (clamped to [0, MAX_ANCHORED]) */
static int anchored_count(const double *dyn) {
    double n = dyn[DYN_N_ANCHORED];
    return n >= 1.0 ? (n <= MAX_ANCHORED ? (int)n : MAX_ANCHORED) : 0;
}

/* the decision for a step h (ExactStepper.advance): the run of equal steps extended or a new
 * run begun; non-zero for the Dyson path, when h is anchored or its run has just reached
 * ANCHOR_AFTER steps (h is then anchored, the oldest anchored step size dropped if there are
 * MAX_ANCHORED) */
static int dyson_path(double *dyn, double h) {
    int n = anchored_count(dyn);
    double *anchored = dyn + DYN_ANCHORED;
    if (h == dyn[DYN_RUN_STEP]) {
        if (dyn[DYN_RUN_COUNT] < ANCHOR_AFTER) dyn[DYN_RUN_COUNT] += 1.0;
    } else {
        dyn[DYN_RUN_STEP] = h;
        dyn[DYN_RUN_COUNT] = 1.0;
    }
    for (int k = 0; k < n; k++)
        if (anchored[k] == h) return 1;
    if (dyn[DYN_RUN_COUNT] < ANCHOR_AFTER) return 0;
    if (n == MAX_ANCHORED) {
        memmove(anchored, anchored + 1, sizeof(double) * (MAX_ANCHORED - 1));
        n--;
    }
    anchored[n] = h;
    dyn[DYN_N_ANCHORED] = n + 1;
    return 1;
}

/* x += F zeta, zeta unit normals of stream 0: the Brownian increment of the step */
static void add_noise(NativeInstance *inst, const double *F, double *x) {
    double zeta[NS], dx[NS];
    for (int k = 0; k < NS; k++) zeta[k] = native_normal(inst, 0);
    nl_matvec(NS, NS, F, zeta, dx);
    for (int r = 0; r < NS; r++) x[r] += dx[r];
}

static int step(NativeInstance *inst, double t, double h) {
    Memo *m = native_model_data(inst);
    double *v = native_values(inst), *dyn = native_dynamic(inst, NDYN);
    double rates[3], w[3], acc[3], jump[3], z[NZ], x[NS];
    const double *noise;
    (void)t;
    for (int i = 0; i < 3; i++) rates[i] = v[m->vr_rate[i]];
    rate_motion(m, inst, dyn, rates, h, w, acc, jump);
    if (!all_finite(3, w) || !all_finite(3, acc)) return 1;
    step_vector(m, v, acc, jump, z);
    if (dyson_path(dyn, h)) {
        const Anchor *e = step_map(m, h, w);
        noise = e != NULL ? e->noise : NULL;
    } else {
        noise = direct_map(m, h, w) == 0 ? m->direct_noise : NULL;
    }
    if (noise == NULL) {
        native_warning(inst, "MemsGyro: no exact map for the step %g s at the rates "
                             "(%g, %g, %g) rad/s: step rejected", h, w[0], w[1], w[2]);
        return 1;
    }
    nl_matvec(NS, NZ, m->map, z, x);
    if (m->noisy) add_noise(inst, noise, x);
    for (int r = 0; r < NS; r++) v[m->vr_state[r]] = x[r];
    return 0;
}

/* ============================================================ initialisation ============ */

static int resolve_references(NativeInstance *inst, Memo *m) {
    int bad = 0;
    for (int r = 0; r < NS; r++)
        bad |= (m->vr_state[r] = native_require(inst, STATE_NAMES[r])) < 0;
    for (int j = 0; j < NU; j++)
        bad |= (m->vr_input[j] = native_require(inst, INPUT_NAMES[j])) < 0;
    for (int i = 0; i < 3; i++)
        bad |= (m->vr_rate[i] = native_require(inst, RATE_NAMES[i])) < 0;
    return bad ? -1 : 0;
}

/* the damping matrix C at the reference temperature [N m s/rad, N s/m] from the run-time
 * quality factors, damping axis and drive-tilt couplings */
static int run_time_damping(NativeInstance *inst, double *C) {
    double q2, q3;
    if (nd_tilt_quality_factors(inst, &q2, &q3) != 0) return -1;
    damping_matrix(native_value(inst, "Q_drive"), q2, q3, native_value(inst, "Q_bounce"),
                   native_value(inst, "damping_axis_angle"), C);
    if (nd_drive_tilt_coupling(inst, C) != 0) return -1;
    return all_finite(NQ * NQ, C) ? 0 : -1;
}

/* the device at the run-time temperature: the baked matrices and the run-time damping scaled
 * by similarity (modal_model_at_temperature) */
static int device_at_temperature(NativeInstance *inst, Device *dev) {
    NtScaling sc;
    double C[NQ * NQ], s2;
    if (run_time_damping(inst, C) != 0
        || nt_device_scaling(inst, native_value(inst, "temperature"), &sc) != 0)
        return -1;
    s2 = sc.s * sc.s;
    dev->frequency_ratio = nt_frequency_ratio(&sc);
    nt_scale_matrix(&sc, 1.0, MG_MASS, dev->mass);
    nt_scale_matrix(&sc, sc.e * sc.s, MG_STIFFNESS, dev->stiffness);
    nt_scale_matrix(&sc, dev->frequency_ratio / sc.q, C, dev->damping);
    dev->g = MG_G * s2;
    dev->g23 = MG_G23 * s2;
    for (int i = 0; i < 3; i++) dev->inertial[i] = MG_INERTIAL[i] * s2;
    return 0;
}

/* the largest rate gain max |A_i| [1] and the Dyson reach (6 tol)^(1/3) / it */
static void build_reach(Memo *m) {
    double gain = 0.0;
    for (int i = 0; i < 3; i++) gain = fmax(gain, max_abs(NZ * NZ, m->dgen[i]));
    m->reach = pow(6.0 * REMAINDER_TOLERANCE, 1.0 / 3.0) / fmax(gain, 1e-300);
}

/* whether the noise intensity separates as the blocks (no entry between their states): the
 * step covariance is then computed per block */
static void build_noise_blocks(Memo *m) {
    m->noise_blocks = m->n_blocks;
    if (m->n_blocks < 2) return;
    for (int a = 0; a < m->blocks[0].n; a++)
        for (int b = 0; b < m->blocks[1].n; b++) {
            int r = m->blocks[0].cols[a], c = m->blocks[1].cols[b];
            if (m->intensity[r * NS + c] != 0.0 || m->intensity[c * NS + r] != 0.0)
                m->noise_blocks = 1;
        }
}

/* the equations, the scales, the blocks and the noise intensity: 0 or -1 */
static int build_equations(NativeInstance *inst, Memo *m) {
    double Minv[NQ * NQ];
    if (device_at_temperature(inst, &m->dev) != 0) return -1;
    if (inverse_mass(&m->dev, Minv) != 0) {
        native_error(inst, "MemsGyro: the baked mass matrix is singular");
        return -1;
    }
    build_generator(&m->dev, Minv, m->gen);
    build_rate_generators(&m->dev, Minv, m->dgen);
    build_jump(&m->dev, Minv, m->jump);
    build_scales(&m->dev, m->gen, m->scale);
    build_blocks(m);
    build_reach(m);
    build_intensity(Minv, m->dev.damping, native_value(inst, "temperature"), m->intensity);
    build_noise_blocks(m);
    return 0;
}

/* the options and the noise: seeds stream 0 */
static int read_options(NativeInstance *inst, Memo *m) {
    double kick = native_value(inst, "rate_step_kick"), on = native_value(inst, "noise_enabled");
    double temperature = native_value(inst, "temperature"), seed = native_value(inst, "noise_seed");
    if (!isfinite(kick) || !isfinite(on) || !isfinite(temperature) || !isfinite(seed))
        return -1;
    m->kick = kick != 0.0;
    m->noisy = on != 0.0 && temperature > 0.0;
    native_seed(inst, 0, (uint64_t)seed);
    return 0;
}

static int allocate_memos(NativeInstance *inst, Memo *m) {
    int cov = nl_expm_work(2 * NS) + 8 * NS * NS;
    int n_work = nl_expm_work(BIG);
    n_work = (n_work > cov ? n_work : cov) + NS;
    m->cache = native_alloc(inst, CACHE_SIZE, sizeof(Anchor));
    m->work = native_alloc(inst, (size_t)n_work, sizeof(double));
    m->big = native_alloc(inst, (size_t)BIG * BIG, sizeof(double));
    m->big_exp = native_alloc(inst, (size_t)BIG * BIG, sizeof(double));
    m->last = -1;
    if (m->cache && m->work && m->big && m->big_exp) return 0;
    native_error(inst, "MemsGyro: out of memory");
    return -1;
}

/* the outputs at the start: zero, the coordinates at their initial conditions; their bounds */
static int initial_outputs(NativeInstance *inst, const Memo *m) {
    static const int COORDINATE_POS[NQ] = {0, 1, 2, 6};
    double *v = native_values(inst);
    for (int r = 0; r < NS; r++) {
        v[m->vr_state[r]] = 0.0;
        /* a rate of change's bound is that of its displacement times the highest modal
         * angular frequency: it scales with the frequencies */
        double bound = MG_OUTPUT_BOUNDS[r] * (strstr(STATE_NAMES[r], "_dot") != NULL
                                              ? m->dev.frequency_ratio : 1.0);
        native_set_bounds(inst, m->vr_state[r], -bound, bound);
    }
    for (int a = 0; a < NQ; a++) {
        double x0 = native_value(inst, INITIAL_NAMES[a]);
        if (!isfinite(x0)) return -1;
        v[m->vr_state[COORDINATE_POS[a]]] = x0;
    }
    return 0;
}

/* the calculated parameters, as the Python slave computes them: the baked ones at the
 * reference temperature, the frequencies times sqrt(e s) (g / M_T keeps its value) */
static void calculated_parameters(NativeInstance *inst, const Memo *m) {
    static const char *const names[5] = {"f_drive", "f_tilt", "f_bounce", "angular_gain",
                                         "tilt_split"};
    const double r = m->dev.frequency_ratio;
    const double values[5] = {MG_F_DRIVE * r, MG_F_TILT * r, MG_F_BOUNCE * r, MG_ANGULAR_GAIN,
                              MG_TILT_SPLIT * r};
    for (int k = 0; k < 5; k++) {
        int vr = native_vr(names[k]);
        if (vr >= 0) native_values(inst)[vr] = values[k];
    }
}

static void release(NativeInstance *inst) {
    Memo *m = native_model_data(inst);
    if (m == NULL) return;
    native_free(inst, m->cache);
    native_free(inst, m->work);
    native_free(inst, m->big);
    native_free(inst, m->big_exp);
    native_free(inst, m);
    native_set_model_data(inst, NULL);
}

static int initialize(NativeInstance *inst) {
    Memo *m;
    double *dyn;
    release(inst);
    m = native_alloc(inst, 1, sizeof(Memo));
    if (m == NULL) {
        native_error(inst, "MemsGyro: out of memory");
        return -1;
    }
    native_set_model_data(inst, m);
    if (resolve_references(inst, m) != 0 || read_options(inst, m) != 0
        || build_equations(inst, m) != 0 || allocate_memos(inst, m) != 0
        || initial_outputs(inst, m) != 0)
        return -1;
    dyn = native_dynamic(inst, NDYN);
    if (dyn == NULL) {
        native_error(inst, "MemsGyro: out of memory");
        return -1;
    }
    memset(dyn, 0, sizeof(double) * NDYN);
    calculated_parameters(inst, m);
    return 0;
}

const NativeModel NATIVE_MODEL = {initialize, step, release};
