/* What the native electronics models share: the demodulator low-pass (a Butterworth cascade
 * state space discretised exactly per step size), the readout in front of the algorithm
 * (white pickoff noise, 1/f flicker as a sum of Gauss-Markov processes, the ADC) and the float
 * helpers whose results must equal CPython's bit for bit (the floored modulo of `x % y`,
 * `math.hypot`).
 *
 * The C port of reduced_order/models/electronics.py (butterworth_ss, ZohFilter, _zoh_gain),
 * reduced_order/models/readout.py (Readout) and reduced_order/models/flicker.py (FlickerNoise):
 * the same formulae in the same order of operations, so that a noise-free native step agrees
 * with the Python one at rounding level. The noise has the statistics of the Python readout but
 * comes from the core's seeded streams (native_seed / native_normal), one stream per source:
 * stream k is the pickoff noise of the k-th angle input, stream n_angles + k the flicker of its
 * two demodulated channels; stream s is seeded with noise_seed + s 2^32.
 *
 * No allocation after initialisation: the step matrices of the last NR_MEMO step sizes are kept
 * in the filter (replaced round robin).
 */
#ifndef NATIVE_READOUT_H
#define NATIVE_READOUT_H

#include <stdint.h>

#include "native_model.h"

#define NR_PI 3.141592653589793
#define NR_TWO_PI (2.0 * NR_PI)
/* the largest Butterworth order (signals.LPF_ORDER_RANGE) */
#define NR_MAX_ORDER 8
/* flicker processes per channel: one per decade from 1e-5 Hz to at most 1e3 Hz */
#define NR_MAX_POLES 16
/* angle inputs a readout acts on (the streams: two per angle) */
#define NR_MAX_ANGLES (NATIVE_STREAMS / 2)
/* step sizes whose matrices a filter keeps */
#define NR_MEMO 8

/* ---- float helpers equal to CPython's ---- */
/* Python's float `x % y` (floored: the result has the sign of y) */
double nr_py_mod(double x, double y);
/* Python's math.hypot(x, y) (CPython's vector_norm: faithfully, usually correctly rounded) */
double nr_py_hypot(double x, double y);
/* electronics._zoh_gain: (w h / 2) / sin(w h / 2), 1 near 0 and beyond the Nyquist limit */
double nr_zoh_gain(double half);
/* min(max(v, -lim), lim) as Python evaluates it */
double nr_clamp(double v, double lim);

/* ---- the Butterworth low-pass ---- */
/* electronics.butterworth_ss: A (order x order, row-major), B (order) of the unit-DC-gain
 * cascade of second-order sections (states (y, y'/w)), with the output y = x[out]; returns
 * out, or -1 if order is not in 1..NR_MAX_ORDER or the cut-off is not finite and > 0. */
int nr_butterworth(int order, double cutoff_hz, double *A, double *B);

/* ---- the readout ---- */
typedef struct {
    int n_angles;                /* the angle inputs (unit rad) */
    int angle[NR_MAX_ANGLES];    /* their indices in the model's input vector */
    int ref_cos, ref_sin;        /* indices of the references in it (-1: none, no flicker) */
    int noisy;                   /* noise_enabled */
    uint64_t seed;               /* noise_seed */
    double density;              /* pickoff_noise [rad/sqrt(Hz)] */
    double lsb;                  /* adc_lsb when noisy, else 0 */
    int flicker;                 /* flicker on: noisy, flicker_corner > 0, pickoff_noise > 0 */
    int n_poles;                 /* Gauss-Markov processes per demodulated channel */
    double poles[NR_MAX_POLES];  /* flicker.flicker_poles [rad/s] */
    double gains[NR_MAX_POLES];  /* flicker.flicker_gains [rad/sqrt(s)] */
} NrReadout;

/* Read the noise parameters (noise_enabled, noise_seed, pickoff_noise, flicker_corner,
 * adc_lsb; a parameter the FMU does not have counts as 0) and set up the readout of the
 * n_angles inputs angle[] (indices into the model's input vector), with the references at
 * ref_cos / ref_sin (-1: none). Returns 0, or non-zero after native_error. */
int nr_readout_setup(NativeInstance *inst, NrReadout *r, int n_angles, const int *angle,
                     int ref_cos, int ref_sin);
/* doubles of dynamic state the readout needs (the flicker processes) */
int nr_readout_dynamic_size(const NrReadout *r);
/* Seed the streams and draw the stationary flicker processes into flicker[] (called at
 * initialisation, after native_dynamic). */
void nr_readout_start(NativeInstance *inst, const NrReadout *r, double *flicker);

/* ---- the filter of a model's demodulated channels and its per-step-size matrices ---- */
typedef struct {
    double h;
    double phi[NR_MAX_ORDER * NR_MAX_ORDER]; /* Phi, row-major */
    double gamma[NR_MAX_ORDER];              /* Gamma */
    double decay[NR_MAX_POLES];              /* exp(-w_k h) of the flicker processes */
    double spread[NR_MAX_POLES];             /* b_k sqrt((1 - exp(-2 w_k h)) / (2 w_k)) */
} NrStepMatrices;

typedef struct {
    int order;                               /* n */
    int out;                                 /* the output state: y = x[out] */
    double A[NR_MAX_ORDER * NR_MAX_ORDER];
    double B[NR_MAX_ORDER];
    NrStepMatrices memo[NR_MEMO];
    int n_memo, next_memo;
    double *work;                            /* nl_zoh's work space */
} NrFilter;

/* Build the filter (the work space through native_alloc). Returns 0, or non-zero after
 * native_error. */
int nr_filter_init(NativeInstance *inst, NrFilter *f, int order, double cutoff_hz);
void nr_filter_release(NativeInstance *inst, NrFilter *f);
/* The matrices for the step h (and the flicker's of r, may be NULL): memoised, computed with
 * nl_zoh the first time. NULL if the discretisation fails. */
const NrStepMatrices *nr_step_matrices(NrFilter *f, const NrReadout *r, double h);
/* One channel: x <- Phi x + Gamma p; returns the output x[out] after the step. */
double nr_filter_channel(const NrFilter *f, const NrStepMatrices *m, double *x, double p);

/* ---- one step of the readout ---- */
/* The inputs the algorithm sees: u (the model's input vector, a copy of the held inputs) with
 * the pickoff noise, the flicker (stepped over h; m from nr_step_matrices with this readout)
 * and the ADC applied in place, as Readout.step. */
void nr_readout_apply(NativeInstance *inst, const NrReadout *r, const NrStepMatrices *m,
                      double h, double *u, double *flicker);

#endif
