/* The readout, the demodulator low-pass and the CPython-equal float helpers of the native
 * electronics models (see native_readout.h). */
#include "native_readout.h"

#include <float.h>
#include <math.h>
#include <string.h>

#include "native_linalg.h"

/* ------------------------------------------------------------------ CPython's float helpers */
double nr_py_mod(double x, double y)
{
    /* CPython's float_rem */
    double mod = fmod(x, y);
    if (mod != 0.0) {
        if ((y < 0.0) != (mod < 0.0))
            mod += y;
    } else {
        mod = copysign(0.0, y);
    }
    return mod;
}

/* error-free transformations of CPython's mathmodule.c */
typedef struct {
    double hi, lo;
} DoubleLength;

static DoubleLength dl_fast_sum(double a, double b)
{
    double x = a + b;
    double y = (a - x) + b;
    DoubleLength r;
    r.hi = x;
    r.lo = y;
    return r;
}

static DoubleLength dl_split(double x)
{
    double t = x * 134217729.0; /* Veltkamp constant 2^27 + 1 */
    double hi = t - (t - x);
    DoubleLength r;
    r.hi = hi;
    r.lo = x - hi;
    return r;
}

static DoubleLength dl_mul(double x, double y)
{
    /* Dekker's mul12: x y = z + zz exactly (CPython uses this or the equal fma form) */
    DoubleLength xx = dl_split(x), yy = dl_split(y), r;
    double p = xx.hi * yy.hi;
    double q = xx.hi * yy.lo + xx.lo * yy.hi;
    double z = p + q;
    double zz = p - z + q + xx.lo * yy.lo;
    r.hi = z;
    r.lo = zz;
    return r;
}

/* CPython's vector_norm for the coordinates vec[0..n) (n <= 2), max = the largest fabs */
static double vector_norm(int n, double *vec, double max, int found_nan)
{
    double x, h, scale, csum = 1.0, frac1 = 0.0, frac2 = 0.0;
    DoubleLength pr, sm;
    int max_e, i;

    if (isinf(max))
        return max;
    if (found_nan)
        return NAN;
    if (max == 0.0 || n <= 1)
        return max;
    frexp(max, &max_e);
    if (max_e < -1023) {
        for (i = 0; i < n; i++)
            vec[i] /= DBL_MIN;
        return DBL_MIN * vector_norm(n, vec, max / DBL_MIN, found_nan);
    }
    scale = ldexp(1.0, -max_e);
    for (i = 0; i < n; i++) {
        x = vec[i];
        x *= scale;
        pr = dl_mul(x, x);
        sm = dl_fast_sum(csum, pr.hi);
        csum = sm.hi;
        frac1 += pr.lo;
        frac2 += sm.lo;
    }
    h = sqrt(csum - 1.0 + (frac1 + frac2));
    pr = dl_mul(-h, h);
    sm = dl_fast_sum(csum, pr.hi);
    csum = sm.hi;
    frac1 += pr.lo;
    frac2 += sm.lo;
    x = csum - 1.0 + (frac1 + frac2);
    h += x / (2.0 * h);
    return h / scale;
}

double nr_py_hypot(double x, double y)
{
    double vec[2], max = 0.0;
    int found_nan = 0, i;
    vec[0] = fabs(x);
    vec[1] = fabs(y);
    for (i = 0; i < 2; i++) {
        found_nan |= isnan(vec[i]) ? 1 : 0;
        if (vec[i] > max)
            max = vec[i];
    }
    return vector_norm(2, vec, max, found_nan);
}

double nr_zoh_gain(double half)
{
    if (fabs(half) < 1e-8)
        return 1.0;
    if (fabs(half) >= 0.5 * NR_PI)
        return 1.0;
    return half / sin(half);
}

double nr_clamp(double v, double lim)
{
    /* min(max(v, -lim), lim): max keeps v unless -lim > v, min keeps it unless lim < it */
    double t = v;
    if (-lim > t)
        t = -lim;
    if (lim < t)
        t = lim;
    return t;
}

/* ------------------------------------------------------------------ the Butterworth low-pass */
int nr_butterworth(int order, double cutoff_hz, double *A, double *B)
{
    int n = order, src = -1, i = 0, k;
    double w;
    if (n < 1 || n > NR_MAX_ORDER || !(isfinite(cutoff_hz) && cutoff_hz > 0.0))
        return -1;
    w = NR_TWO_PI * cutoff_hz;
    memset(A, 0, sizeof(double) * (size_t)(n * n));
    memset(B, 0, sizeof(double) * (size_t)n);
    if (n % 2) {
        A[0] = -w;
        B[0] = w;
        src = 0;
        i = 1;
    }
    for (k = 0; k < n / 2; k++) {
        /* poles at -zeta w +- j w sqrt(1 - zeta^2) */
        double zeta = sin(NR_PI * (double)(2 * k + 1) / (double)(2 * n));
        int a = i, b = i + 1;
        A[a * n + b] = w;                   /* y' = w v */
        A[b * n + a] = -w;                  /* v' = w (u - y - 2 zeta v) */
        A[b * n + b] = -2.0 * zeta * w;
        if (src < 0)
            B[b] = w;
        else
            A[b * n + src] += w;
        src = a;
        i += 2;
    }
    return src;
}

/* ------------------------------------------------------------------ the readout */
/* flicker.flicker_poles: 2 pi 10^k, k from log10(1e-5) up to log10(min(1e3, 100 f_c)) */
static int flicker_poles(double corner_hz, double *poles)
{
    double lo = log10(1e-5);
    double hi = log10(fmin(1e3, 100.0 * corner_hz));
    double stop = (hi > lo ? hi : lo) + 1e-9;
    int count = (int)ceil(stop - lo), k; /* numpy.arange(lo, stop): ceil((stop - lo) / 1) */
    if (count < 1)
        count = 1;
    if (count > NR_MAX_POLES)
        count = NR_MAX_POLES;
    for (k = 0; k < count; k++)
        poles[k] = NR_TWO_PI * pow(10.0, lo + (double)k);
    return count;
}

int nr_readout_setup(NativeInstance *inst, NrReadout *r, int n_angles, const int *angle,
                     int ref_cos, int ref_sin)
{
    double corner;
    int k;
    memset(r, 0, sizeof *r);
    if (n_angles < 0 || n_angles > NR_MAX_ANGLES) {
        native_error(inst, "the readout supports at most %d angle inputs (got %d)",
                     NR_MAX_ANGLES, n_angles);
        return 1;
    }
    r->n_angles = n_angles;
    for (k = 0; k < n_angles; k++)
        r->angle[k] = angle[k];
    r->ref_cos = ref_cos;
    r->ref_sin = ref_sin;
    r->noisy = native_value(inst, "noise_enabled") != 0.0;
    r->seed = (uint64_t)native_value(inst, "noise_seed");
    r->density = native_value(inst, "pickoff_noise");
    r->lsb = r->noisy ? native_value(inst, "adc_lsb") : 0.0;
    /* the drive readout has no 1/f part */
    corner = native_vr("flicker_corner") < 0 ? 0.0 : native_value(inst, "flicker_corner");
    r->flicker = r->noisy && corner > 0.0 && r->density > 0.0 && ref_cos >= 0 && ref_sin >= 0;
    if (r->flicker) {
        /* flicker.flicker_gains: sqrt(4 p^2 f_c ln(10) w_k), in Python's order */
        double scale = 4.0 * (r->density * r->density) * corner * log(10.0);
        r->n_poles = flicker_poles(corner, r->poles);
        for (k = 0; k < r->n_poles; k++)
            r->gains[k] = sqrt(scale * r->poles[k]);
    }
    return 0;
}

int nr_readout_dynamic_size(const NrReadout *r)
{
    return r->flicker ? 2 * r->n_angles * r->n_poles : 0;
}

static uint64_t stream_seed(const NrReadout *r, int stream)
{
    return r->seed + ((uint64_t)stream << 32);
}

void nr_readout_start(NativeInstance *inst, const NrReadout *r, double *flicker)
{
    int k, c, j, np = r->n_poles;
    if (!r->noisy)
        return;
    for (k = 0; k < r->n_angles; k++)
        native_seed(inst, k, stream_seed(r, k));
    if (!r->flicker)
        return;
    for (k = 0; k < r->n_angles; k++) {
        int stream = r->n_angles + k;
        native_seed(inst, stream, stream_seed(r, stream));
        for (c = 0; c < 2; c++) { /* the I and the Q channel of the angle */
            double *x = flicker + (2 * k + c) * np;
            for (j = 0; j < np; j++) /* stationary: b_k / sqrt(2 w_k) z */
                x[j] = (r->gains[j] / sqrt(2.0 * r->poles[j])) * native_normal(inst, stream);
        }
    }
}

void nr_readout_apply(NativeInstance *inst, const NrReadout *r, const NrStepMatrices *m,
                      double h, double *u, double *flicker)
{
    int k, c, j, np = r->n_poles;
    if (r->noisy && r->density > 0.0) { /* white noise sampled at 1/h: variance S / (2 h) */
        double sigma = r->density / sqrt(2.0 * h);
        for (k = 0; k < r->n_angles; k++)
            u[r->angle[k]] += sigma * native_normal(inst, k);
    }
    if (r->flicker) { /* f_I cos + f_Q sin: the demodulator returns f_I, f_Q */
        double cr = u[r->ref_cos], sr = u[r->ref_sin];
        for (k = 0; k < r->n_angles; k++) {
            int stream = r->n_angles + k;
            double f[2];
            for (c = 0; c < 2; c++) {
                double *x = flicker + (2 * k + c) * np, sum = 0.0;
                for (j = 0; j < np; j++) {
                    x[j] *= m->decay[j];
                    x[j] += m->spread[j] * native_normal(inst, stream);
                    sum += x[j];
                }
                f[c] = sum;
            }
            u[r->angle[k]] += f[0] * cr + f[1] * sr;
        }
    }
    if (r->lsb > 0.0) { /* the ADC: Python's round() rounds half to even, as nearbyint */
        for (k = 0; k < r->n_angles; k++)
            u[r->angle[k]] = r->lsb * nearbyint(u[r->angle[k]] / r->lsb);
    }
}

/* ------------------------------------------------------------------ the filter */
int nr_filter_init(NativeInstance *inst, NrFilter *f, int order, double cutoff_hz)
{
    int size;
    memset(f, 0, sizeof *f);
    f->out = nr_butterworth(order, cutoff_hz, f->A, f->B);
    if (f->out < 0) {
        native_error(inst, "filter order must be an integer in 1..%d and the cut-off a finite "
                     "frequency > 0 Hz (got lpf_order = %d, lpf_cutoff = %g)",
                     NR_MAX_ORDER, order, cutoff_hz);
        return 1;
    }
    f->order = order;
    size = nl_expm_work(order + 1) + 2 * (order + 1) * (order + 1);
    f->work = (double *)native_alloc(inst, (size_t)size, sizeof(double));
    if (!f->work) {
        native_error(inst, "out of memory (the low-pass filter's work space)");
        return 1;
    }
    return 0;
}

void nr_filter_release(NativeInstance *inst, NrFilter *f)
{
    native_free(inst, f->work);
    f->work = NULL;
}

const NrStepMatrices *nr_step_matrices(NrFilter *f, const NrReadout *r, double h)
{
    NrStepMatrices *m;
    int k;
    if (!(isfinite(h) && h > 0.0))
        return NULL;
    for (k = 0; k < f->n_memo; k++)
        if (f->memo[k].h == h)
            return &f->memo[k];
    m = &f->memo[f->next_memo];
    m->h = NAN; /* the entry is invalid until it is complete */
    /* [[Phi, Gamma], [0, 1]] = expm(h [[A, B], [0, 0]]) (ZohFilter.matrices) */
    if (nl_zoh(f->order, 1, f->A, f->B, h, m->phi, m->gamma, f->work) != 0)
        return NULL;
    for (k = 0; k < f->order * f->order; k++)
        if (!isfinite(m->phi[k]))
            return NULL;
    for (k = 0; k < f->order; k++)
        if (!isfinite(m->gamma[k]))
            return NULL;
    if (r && r->flicker) { /* FlickerNoise.step, in Python's order of operations */
        for (k = 0; k < r->n_poles; k++) {
            double w = r->poles[k];
            m->decay[k] = exp(-w * h);
            m->spread[k] = r->gains[k] * sqrt(-expm1(-2.0 * w * h) / (2.0 * w));
        }
    }
    m->h = h;
    if (f->n_memo < NR_MEMO)
        f->n_memo++;
    f->next_memo = (f->next_memo + 1) % NR_MEMO;
    return m;
}

double nr_filter_channel(const NrFilter *f, const NrStepMatrices *m, double *x, double p)
{
    double t[NR_MAX_ORDER];
    int n = f->order, i, k;
    for (i = 0; i < n; i++)
        t[i] = x[i];
    for (i = 0; i < n; i++) {
        const double *row = m->phi + i * n;
        double s = 0.0;
        for (k = 0; k < n; k++)
            s += row[k] * t[k];
        s += m->gamma[i] * p;
        x[i] = s;
    }
    return x[f->out];
}
