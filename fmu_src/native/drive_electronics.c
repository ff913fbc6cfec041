/* The native DriveElectronics: the drive loop (PLL + AGC) of the gyroscope, the C port of
 * reduced_order.models.electronics.DriveElectronics behind the readout of
 * reduced_order.models.readout.Readout (fmu_src/drive_electronics_slave.py).
 *
 * Per step, with theta_1 at t_k (through the readout: pickoff noise, ADC):
 *   demodulation with the NCO references, I = LPF[2 theta_1 cos phi], Q = LPF[2 theta_1 sin phi]
 *   (Butterworth, order lpf_order, cut-off lpf_cutoff, exact ZOH discretisation per step size);
 *   phase detector e = atan2(I, Q), amplitude A = hypot(I, Q); PLL loop filter and NCO with the
 *   clamps at +- 2 pi pll_range; AGC (PI, clamp at torque_limit, conditional integration);
 *   the drive torque u cos(phi) ZOH-compensated (phase lead w h / 2, gain 1 / sinc(w h / 2)).
 * Every parameter is a run-time parameter; the same arithmetic as the Python step, in the same
 * order, so that without noise the outputs agree at rounding level.
 *
 * geometric_nonlinearity (fmu_src/electronics_options.py): when true, an f_center left at its
 * start value takes the drive frequency f_D(a) of the operating point of the tethers'
 * stretching at the default setpoint (DE_OP_F_CENTER, baked from the defaults), which the
 * parameter then reads back; an explicit value wins.
 *
 * Dynamic state: [phi, pll_integrator, agc_integrator, lpf_I (n), lpf_Q (n)]; the previous NCO
 * frequency is the output f_est (a value of the FMU, saved by the core like the state).
 */
#include <math.h>
#include <string.h>

#include "native_model.h"
#include "native_readout.h"

enum {
    OUT_TORQUE_1,
    OUT_REF_COS,
    OUT_REF_SIN,
    OUT_F_EST,
    OUT_AMPLITUDE_EST,
    OUT_PHASE_ERROR,
    OUT_TORQUE_AMPLITUDE,
    N_OUTPUTS
};
static const char *const OUTPUT_NAMES[N_OUTPUTS] = {
    "torque_1", "ref_cos", "ref_sin", "f_est", "amplitude_est", "phase_error",
    "torque_amplitude"};

/* electronics.DriveElectronics.PARAMETERS */
enum {
    P_F_CENTER,
    P_AMPLITUDE_SETPOINT,
    P_PLL_KP,
    P_PLL_KI,
    P_PLL_RANGE,
    P_AGC_KP,
    P_AGC_KI,
    P_TORQUE_LIMIT,
    P_LPF_CUTOFF,
    P_LPF_ORDER,
    N_PARAMETERS
};
static const char *const PARAMETER_NAMES[N_PARAMETERS] = {
    "f_center", "amplitude_setpoint", "pll_kp", "pll_ki", "pll_range", "agc_kp", "agc_ki",
    "torque_limit", "lpf_cutoff", "lpf_order"};

/* DriveElectronics_data.c: the operating point's drive frequency [Hz]; 0 for none */
extern const double DE_OP_F_CENTER;


typedef struct {
    int vr_theta_1;
    int vr_out[N_OUTPUTS];
    double f_center, amplitude_setpoint, pll_kp, pll_ki, pll_range, agc_kp, agc_ki;
    double torque_limit;
    int n_dynamic, flicker_offset;
    NrReadout readout;
    NrFilter filter;
} Drive;

static void release(NativeInstance *inst)
{
    Drive *m = (Drive *)native_model_data(inst);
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
    double p[N_PARAMETERS], *v, *x, u, lim;
    int k, vr, order, n, option;
    Drive *m;
    static const int angle[1] = {0}; /* the input vector is (theta_1) */

    release(inst); /* a second initialisation (a state restored into this instance) */
    m = (Drive *)native_alloc(inst, 1, sizeof *m);
    if (!m) {
        native_error(inst, "DriveElectronics: out of memory");
        return 1;
    }
    native_set_model_data(inst, m);
    v = native_values(inst);
    if (find(inst, "geometric_nonlinearity", &vr))
        goto fail;
    option = v[vr] != 0.0;
    if (option && DE_OP_F_CENTER == 0.0) { /* no operating point baked: an elastic rotor */
        native_error(inst, "%s", RIGID_ROTOR_STRETCHING);
        goto fail;
    }
    for (k = 0; k < N_PARAMETERS; k++) {
        if (find(inst, PARAMETER_NAMES[k], &vr))
            goto fail;
        /* the operating point's value for a calibration left at its start value */
        if (option && k == P_F_CENTER && v[vr] == NATIVE_VARIABLES[vr].start)
            v[vr] = DE_OP_F_CENTER;
        p[k] = v[vr];
    }
    if (find(inst, "theta_1", &m->vr_theta_1))
        goto fail;
    for (k = 0; k < N_OUTPUTS; k++)
        if (find(inst, OUTPUT_NAMES[k], &m->vr_out[k]))
            goto fail;
    m->f_center = p[P_F_CENTER];
    m->amplitude_setpoint = p[P_AMPLITUDE_SETPOINT];
    m->pll_kp = p[P_PLL_KP];
    m->pll_ki = p[P_PLL_KI];
    m->pll_range = p[P_PLL_RANGE];
    m->agc_kp = p[P_AGC_KP];
    m->agc_ki = p[P_AGC_KI];
    m->torque_limit = p[P_TORQUE_LIMIT];
    order = (int)p[P_LPF_ORDER];
    if ((double)order != p[P_LPF_ORDER]) {
        native_error(inst, "parameter 'lpf_order' must be an integer (got %g)", p[P_LPF_ORDER]);
        goto fail;
    }
    if (nr_filter_init(inst, &m->filter, order, p[P_LPF_CUTOFF]))
        goto fail;
    if (nr_readout_setup(inst, &m->readout, 1, angle, -1, -1))
        goto fail;
    n = m->filter.order;
    m->flicker_offset = 3 + 2 * n;
    m->n_dynamic = m->flicker_offset + nr_readout_dynamic_size(&m->readout);
    x = native_dynamic(inst, m->n_dynamic);
    if (!x) {
        native_error(inst, "DriveElectronics: out of memory (dynamic state)");
        goto fail;
    }
    memset(x, 0, sizeof(double) * (size_t)m->n_dynamic); /* NCO at phase 0, loops empty */
    nr_readout_start(inst, &m->readout, x + m->flicker_offset);
    /* DriveElectronics.reset: the AGC at zero amplitude, no ZOH compensation yet */
    lim = m->torque_limit;
    u = nr_clamp(m->agc_kp * m->amplitude_setpoint, lim);
    v[m->vr_out[OUT_TORQUE_1]] = u;
    v[m->vr_out[OUT_REF_COS]] = 1.0;
    v[m->vr_out[OUT_REF_SIN]] = 0.0;
    v[m->vr_out[OUT_F_EST]] = NR_TWO_PI * m->f_center / NR_TWO_PI;
    v[m->vr_out[OUT_AMPLITUDE_EST]] = 0.0;
    v[m->vr_out[OUT_PHASE_ERROR]] = 0.0;
    v[m->vr_out[OUT_TORQUE_AMPLITUDE]] = u;
    return 0;
fail:
    release(inst);
    return 1;
}

static int step(NativeInstance *inst, double t, double h)
{
    Drive *m = (Drive *)native_model_data(inst);
    double *v = native_values(inst), *x = native_dynamic(inst, m->n_dynamic);
    const NrStepMatrices *mat = nr_step_matrices(&m->filter, &m->readout, h);
    double u_in[1], phi, xi, eta, w, two, i_ch, q_ch, e, amp, wr, dw, err, kp, eta_new, u, lim;
    double lead, gain;
    int n = m->filter.order;
    (void)t;
    if (!mat) {
        native_warning(inst, "DriveElectronics: the low-pass filter cannot be discretised for "
                       "the step h = %g s; step rejected", h);
        return 1;
    }
    u_in[0] = v[m->vr_theta_1];
    nr_readout_apply(inst, &m->readout, mat, h, u_in, x + m->flicker_offset);
    phi = x[0];
    xi = x[1];
    eta = x[2];
    w = NR_TWO_PI * v[m->vr_out[OUT_F_EST]];
    two = 2.0 * u_in[0];
    i_ch = nr_filter_channel(&m->filter, mat, x + 3, two * cos(phi));
    q_ch = nr_filter_channel(&m->filter, mat, x + 3 + n, two * sin(phi));
    e = atan2(i_ch, q_ch);
    amp = nr_py_hypot(i_ch, q_ch);
    /* NCO: integrate the frequency of this step, then update the loop filter */
    phi = nr_py_mod(phi + w * h, NR_TWO_PI);
    wr = NR_TWO_PI * m->pll_range; /* clamps of the integral and of the total correction */
    xi += m->pll_ki * e * h;
    xi = xi < -wr ? -wr : xi > wr ? wr : xi;
    dw = m->pll_kp * e + xi;
    w = NR_TWO_PI * m->f_center + (dw < -wr ? -wr : dw > wr ? wr : dw);
    /* AGC with conditional integration (anti-windup) */
    err = m->amplitude_setpoint - amp;
    kp = m->agc_kp;
    eta_new = eta + m->agc_ki * err * h;
    u = kp * err + eta_new;
    lim = m->torque_limit;
    if (u > lim || u < -lim) { /* saturated: do not integrate further into the limit */
        if ((u > lim && err > 0.0) || (u < -lim && err < 0.0))
            eta_new = eta;
        u = nr_clamp(kp * err + eta_new, lim);
    }
    x[0] = phi;
    x[1] = xi;
    x[2] = eta_new;
    /* ZOH compensation of the held torque: phase lead w h / 2, gain 1 / sinc(w h / 2) */
    lead = 0.5 * (w * h);
    gain = nr_zoh_gain(lead);
    v[m->vr_out[OUT_TORQUE_1]] = gain * u * cos(phi + lead);
    v[m->vr_out[OUT_REF_COS]] = cos(phi);
    v[m->vr_out[OUT_REF_SIN]] = sin(phi);
    v[m->vr_out[OUT_F_EST]] = w / NR_TWO_PI;
    v[m->vr_out[OUT_AMPLITUDE_EST]] = amp;
    v[m->vr_out[OUT_PHASE_ERROR]] = e;
    v[m->vr_out[OUT_TORQUE_AMPLITUDE]] = u;
    return 0;
}

const NativeModel NATIVE_MODEL = {initialize, step, release};
