/* The native SenseElectronics: synchronous demodulation of the tilt pickoffs, low-pass, the
 * calibrated rate estimates, optional force rebalance or quadrature control; the C port of
 * reduced_order.models.electronics.SenseElectronics behind the readout of
 * reduced_order.models.readout.Readout (fmu_src/sense_electronics_slave.py).
 *
 * Per step, with theta_2, theta_3 (through the readout: pickoff noise, flicker on the
 * demodulated channels, ADC), ref_cos, ref_sin and f_est at t_k:
 *   theta_j_I = LPF[2 theta_j ref_cos], theta_j_Q = LPF[2 theta_j ref_sin] (Butterworth, exact
 *   ZOH discretisation per step size);
 *   open loop: rate_2_est = theta_3_I / scale_factor, rate_3_est = -theta_2_I / scale_factor,
 *   the quadrature estimates likewise, and with quadrature_control the integral control of the
 *   Q channels (torque in sin phi, clamp qc_torque_limit, anti-windup);
 *   force rebalance: PI per channel (clamp torque_limit, conditional integration), the torques
 *   u_I cos + u_Q sin at the middle of the step they are held over (ZOH-compensated), the rates
 *   from the rebalance torques / rebalance_scale_factor.
 * Every parameter is a run-time parameter; the same arithmetic as the Python step, in the same
 * order, so that without noise the outputs agree at rounding level.
 *
 * geometric_nonlinearity (fmu_src/electronics_options.py): when true, a scale_factor or
 * rebalance_scale_factor left at its start value takes the operating point's calibration with
 * the tethers' stretching at the default setpoint (SE_OP_SCALE_FACTOR,
 * SE_OP_REBALANCE_SCALE_FACTOR, baked from the defaults), which the parameter then reads back;
 * an explicit value wins.
 *
 * Dynamic state: [lpf (4 channels x n: theta_2_I, theta_2_Q, theta_3_I, theta_3_Q),
 * integrators (4), flicker processes (2 angles x 2 channels x poles)].
 */
#include <math.h>
#include <string.h>

#include "native_model.h"
#include "native_readout.h"

enum { IN_THETA_2, IN_THETA_3, IN_REF_COS, IN_REF_SIN, IN_F_EST, N_INPUTS };
static const char *const INPUT_NAMES[N_INPUTS] = {"theta_2", "theta_3", "ref_cos", "ref_sin",
                                                  "f_est"};

enum {
    OUT_RATE_2,
    OUT_RATE_3,
    OUT_QUADRATURE_2,
    OUT_QUADRATURE_3,
    OUT_TORQUE_2,
    OUT_TORQUE_3,
    OUT_THETA_2_I,
    OUT_THETA_2_Q,
    OUT_THETA_3_I,
    OUT_THETA_3_Q,
    N_OUTPUTS
};
static const char *const OUTPUT_NAMES[N_OUTPUTS] = {
    "rate_2_est", "rate_3_est", "quadrature_2_est", "quadrature_3_est", "torque_2", "torque_3",
    "theta_2_I", "theta_2_Q", "theta_3_I", "theta_3_Q"};

/* electronics.SenseElectronics.PARAMETERS */
enum {
    P_SCALE_FACTOR,
    P_REBALANCE_SCALE_FACTOR,
    P_FORCE_REBALANCE,
    P_FR_KP,
    P_FR_KI,
    P_TORQUE_LIMIT,
    P_QUADRATURE_CONTROL,
    P_QC_KI,
    P_QC_TORQUE_LIMIT,
    P_LPF_CUTOFF,
    P_LPF_ORDER,
    N_PARAMETERS
};
static const char *const PARAMETER_NAMES[N_PARAMETERS] = {
    "scale_factor", "rebalance_scale_factor", "force_rebalance", "fr_kp", "fr_ki",
    "torque_limit", "quadrature_control", "qc_ki", "qc_torque_limit", "lpf_cutoff",
    "lpf_order"};

/* SenseElectronics_data.c: the operating point's calibration [s], [N m s/rad]; 0 for none */
extern const double SE_OP_SCALE_FACTOR, SE_OP_REBALANCE_SCALE_FACTOR;


typedef struct {
    int vr_in[N_INPUTS];
    int vr_out[N_OUTPUTS];
    double scale_factor, rebalance_scale_factor, fr_kp, fr_ki, torque_limit, qc_ki;
    double qc_torque_limit;
    int force_rebalance, quadrature_control;
    int n_filter, n_dynamic, flicker_offset; /* n_filter: the 4 n filter states */
    NrReadout readout;
    NrFilter filter;
} Sense;

static void release(NativeInstance *inst)
{
    Sense *m = (Sense *)native_model_data(inst);
    if (!m)
        return;
    nr_filter_release(inst, &m->filter);
    native_free(inst, m);
    native_set_model_data(inst, NULL);
}

/* the value reference of a variable into *vr: 0, or 1 (logged) if the FMU has none */
static int find(NativeInstance *inst, const char *name, int *vr)
{
    return (*vr = native_require(inst, name)) < 0;
}

static int initialize(NativeInstance *inst)
{
    double p[N_PARAMETERS], *v, *x;
    int k, vr, order, option;
    Sense *m;
    static const int angles[2] = {IN_THETA_2, IN_THETA_3};

    release(inst); /* a second initialisation (a state restored into this instance) */
    m = (Sense *)native_alloc(inst, 1, sizeof *m);
    if (!m) {
        native_error(inst, "SenseElectronics: out of memory");
        return 1;
    }
    native_set_model_data(inst, m);
    v = native_values(inst);
    if (find(inst, "geometric_nonlinearity", &vr))
        goto fail;
    option = v[vr] != 0.0;
    if (option && SE_OP_SCALE_FACTOR == 0.0) { /* no operating point baked: an elastic rotor */
        native_error(inst, "%s", RIGID_ROTOR_STRETCHING);
        goto fail;
    }
    for (k = 0; k < N_PARAMETERS; k++) {
        if (find(inst, PARAMETER_NAMES[k], &vr))
            goto fail;
        /* the operating point's value for a calibration left at its start value */
        if (option && v[vr] == NATIVE_VARIABLES[vr].start) {
            if (k == P_SCALE_FACTOR)
                v[vr] = SE_OP_SCALE_FACTOR;
            else if (k == P_REBALANCE_SCALE_FACTOR)
                v[vr] = SE_OP_REBALANCE_SCALE_FACTOR;
        }
        p[k] = v[vr];
    }
    for (k = 0; k < N_INPUTS; k++)
        if (find(inst, INPUT_NAMES[k], &m->vr_in[k]))
            goto fail;
    for (k = 0; k < N_OUTPUTS; k++)
        if (find(inst, OUTPUT_NAMES[k], &m->vr_out[k]))
            goto fail;
    m->scale_factor = p[P_SCALE_FACTOR];
    m->rebalance_scale_factor = p[P_REBALANCE_SCALE_FACTOR];
    m->force_rebalance = p[P_FORCE_REBALANCE] != 0.0;
    m->fr_kp = p[P_FR_KP];
    m->fr_ki = p[P_FR_KI];
    m->torque_limit = p[P_TORQUE_LIMIT];
    m->quadrature_control = p[P_QUADRATURE_CONTROL] != 0.0;
    m->qc_ki = p[P_QC_KI];
    m->qc_torque_limit = p[P_QC_TORQUE_LIMIT];
    /* SenseElectronics.validate: the rate estimates divide by the calibrations */
    if (m->scale_factor == 0.0) {
        native_error(inst, "parameter 'scale_factor' must not be 0: the rate estimates divide "
                     "by it (got 0.0)");
        goto fail;
    }
    if (m->rebalance_scale_factor == 0.0) {
        native_error(inst, "parameter 'rebalance_scale_factor' must not be 0: the rate "
                     "estimates divide by it (got 0.0)");
        goto fail;
    }
    order = (int)p[P_LPF_ORDER];
    if ((double)order != p[P_LPF_ORDER]) {
        native_error(inst, "parameter 'lpf_order' must be an integer (got %g)", p[P_LPF_ORDER]);
        goto fail;
    }
    if (nr_filter_init(inst, &m->filter, order, p[P_LPF_CUTOFF]))
        goto fail;
    if (nr_readout_setup(inst, &m->readout, 2, angles, IN_REF_COS, IN_REF_SIN))
        goto fail;
    m->n_filter = 4 * m->filter.order;
    m->flicker_offset = m->n_filter + 4;
    m->n_dynamic = m->flicker_offset + nr_readout_dynamic_size(&m->readout);
    x = native_dynamic(inst, m->n_dynamic);
    if (!x) {
        native_error(inst, "SenseElectronics: out of memory (dynamic state)");
        goto fail;
    }
    memset(x, 0, sizeof(double) * (size_t)m->n_dynamic); /* filters and integrators empty */
    nr_readout_start(inst, &m->readout, x + m->flicker_offset);
    for (k = 0; k < N_OUTPUTS; k++) /* SenseElectronics.reset: all outputs zero */
        v[m->vr_out[k]] = 0.0;
    return 0;
fail:
    release(inst);
    return 1;
}

/* electronics._anti_windup: one channel when some channel is past the limit */
static void anti_windup(double integ, double *new_, double ch, double *u, double kp, double lim)
{
    if (*u > lim || *u < -lim) {
        if ((*u > 0.0 && ch < 0.0) || (*u < 0.0 && ch > 0.0))
            *new_ = integ;
        *u = nr_clamp(-(kp * ch + *new_), lim);
    }
}

/* SenseElectronics._held_references: cos and sin of the drive phase at t_{k+1} + h/2 and the
 * ZOH gain of the held torque */
static void held_references(double ref_cos, double ref_sin, double f_est, double h, double *c,
                            double *s, double *g)
{
    double w = NR_TWO_PI * f_est;
    double psi = 1.5 * w * h;
    double cp = cos(psi), sp = sin(psi);
    *c = ref_cos * cp - ref_sin * sp;
    *s = ref_sin * cp + ref_cos * sp;
    *g = nr_zoh_gain(0.5 * (w * h));
}

static int step(NativeInstance *inst, double t, double h)
{
    Sense *m = (Sense *)native_model_data(inst);
    double *v = native_values(inst), *x = native_dynamic(inst, m->n_dynamic);
    const NrStepMatrices *mat = nr_step_matrices(&m->filter, &m->readout, h);
    const NrFilter *f = &m->filter;
    double u_in[N_INPUTS], two_2, two_3, ref_cos, ref_sin, c0, c1, c2, c3, i0, i1, i2, i3;
    double n0, n1, n2, n3, u0, u1, u2, u3, k, kp, kih, lim, c, s, g;
    double *integ;
    const int *out = m->vr_out;
    int j, n = f->order;
    (void)t;
    if (!mat) {
        native_warning(inst, "SenseElectronics: the low-pass filter cannot be discretised for "
                       "the step h = %g s; step rejected", h);
        return 1;
    }
    for (j = 0; j < N_INPUTS; j++)
        u_in[j] = v[m->vr_in[j]];
    nr_readout_apply(inst, &m->readout, mat, h, u_in, x + m->flicker_offset);
    two_2 = 2.0 * u_in[IN_THETA_2];
    two_3 = 2.0 * u_in[IN_THETA_3];
    ref_cos = u_in[IN_REF_COS];
    ref_sin = u_in[IN_REF_SIN];
    /* theta_2_I, theta_2_Q, theta_3_I, theta_3_Q at t_{k+1} */
    c0 = nr_filter_channel(f, mat, x, two_2 * ref_cos);
    c1 = nr_filter_channel(f, mat, x + n, two_2 * ref_sin);
    c2 = nr_filter_channel(f, mat, x + 2 * n, two_3 * ref_cos);
    c3 = nr_filter_channel(f, mat, x + 3 * n, two_3 * ref_sin);
    integ = x + m->n_filter;
    i0 = integ[0];
    i1 = integ[1];
    i2 = integ[2];
    i3 = integ[3];
    v[out[OUT_THETA_2_I]] = c0;
    v[out[OUT_THETA_2_Q]] = c1;
    v[out[OUT_THETA_3_I]] = c2;
    v[out[OUT_THETA_3_Q]] = c3;
    if (!m->force_rebalance) {
        k = 1.0 / m->scale_factor;
        v[out[OUT_RATE_2]] = c2 * k;
        v[out[OUT_RATE_3]] = -c0 * k;
        v[out[OUT_QUADRATURE_2]] = c3 * k;
        v[out[OUT_QUADRATURE_3]] = -c1 * k;
        if (!m->quadrature_control) {
            v[out[OUT_TORQUE_2]] = 0.0;
            v[out[OUT_TORQUE_3]] = 0.0;
            return 0;
        }
        /* integral control of the quadrature channels (anti-windup), torque in sin(phi) */
        kih = m->qc_ki * h;
        n1 = i1 + kih * c1;
        n3 = i3 + kih * c3;
        u1 = -n1;
        u3 = -n3;
        lim = m->qc_torque_limit;
        if (fabs(u1) > lim || fabs(u3) > lim) {
            anti_windup(i1, &n1, c1, &u1, 0.0, lim);
            anti_windup(i3, &n3, c3, &u3, 0.0, lim);
        }
        integ[1] = n1;
        integ[3] = n3;
        held_references(ref_cos, ref_sin, u_in[IN_F_EST], h, &c, &s, &g);
        v[out[OUT_TORQUE_2]] = g * u1 * s;
        v[out[OUT_TORQUE_3]] = g * u3 * s;
        return 0;
    }
    /* PI per channel with conditional integration (anti-windup), then clamp */
    kp = m->fr_kp;
    kih = m->fr_ki * h;
    n0 = i0 + kih * c0;
    n1 = i1 + kih * c1;
    n2 = i2 + kih * c2;
    n3 = i3 + kih * c3;
    u0 = -(kp * c0 + n0);
    u1 = -(kp * c1 + n1);
    u2 = -(kp * c2 + n2);
    u3 = -(kp * c3 + n3);
    lim = m->torque_limit;
    if (fabs(u0) > lim || fabs(u1) > lim || fabs(u2) > lim || fabs(u3) > lim) {
        anti_windup(i0, &n0, c0, &u0, kp, lim);
        anti_windup(i1, &n1, c1, &u1, kp, lim);
        anti_windup(i2, &n2, c2, &u2, kp, lim);
        anti_windup(i3, &n3, c3, &u3, kp, lim);
    }
    integ[0] = n0;
    integ[1] = n1;
    integ[2] = n2;
    integ[3] = n3;
    held_references(ref_cos, ref_sin, u_in[IN_F_EST], h, &c, &s, &g);
    k = 1.0 / m->rebalance_scale_factor;
    v[out[OUT_RATE_2]] = -u2 * k;
    v[out[OUT_RATE_3]] = u0 * k;
    v[out[OUT_QUADRATURE_2]] = -u3 * k;
    v[out[OUT_QUADRATURE_3]] = u1 * k;
    v[out[OUT_TORQUE_2]] = g * (u0 * c + u1 * s);
    v[out[OUT_TORQUE_3]] = g * (u2 * c + u3 * s);
    return 0;
}

const NativeModel NATIVE_MODEL = {initialize, step, release};
