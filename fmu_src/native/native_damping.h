/* The modal damping from the quality factors, as the reductors build it
 * (reduced_order.models.reductors): C = diag(omega M / Q) with the critical constants omega M
 * of the nominal design, the tilt pair's block R(a) diag(omega_T M_T / Q_2, omega_T M_T / Q_3)
 * R(a)^T with its own principal axes (anisodamping, a = damping_axis_angle), then the
 * drive-tilt damping coupling C_1k = C_k1 = kappa_k sqrt(C_11 C_kk) (k = 2, 3:
 * damping_coupling_2, damping_coupling_3). For the native models that take these parameters at
 * run time. */
#ifndef NATIVE_DAMPING_H
#define NATIVE_DAMPING_H

#include <math.h>

#include "native_model.h"

/* Q_2 and Q_3 of the tilt pair (Design.tilt_quality_factors: Q_tilt_2 and Q_tilt_3, 0 meaning
 * Q_tilt); -1, with an error naming the parameter, if one is neither 0 nor at least Q_tilt's
 * minimum */
static inline int nd_tilt_quality_factors(NativeInstance *inst, double *q2, double *q3) {
    static const char *const names[2] = {"Q_tilt_2", "Q_tilt_3"};
    double q_tilt = native_value(inst, "Q_tilt"), q[2];
    int vr = native_vr("Q_tilt"), bad = 0;
    double q_min = vr >= 0 ? NATIVE_VARIABLES[vr].min : 0.1;
    for (int k = 0; k < 2; k++) {
        q[k] = native_value(inst, names[k]);
        if (q[k] != 0.0 && !(q[k] >= q_min)) {
            native_error(inst, "parameter %s must be 0 (= Q_tilt) or at least %g, got %.12g",
                         names[k], q_min, q[k]);
            bad = -1;
        }
    }
    *q2 = q[0] != 0.0 ? q[0] : q_tilt;
    *q3 = q[1] != 0.0 ? q[1] : q_tilt;
    return isfinite(*q2) && isfinite(*q3) ? bad : -1;
}

/* the tilt block c = [[c22, c23], [c32, c33]] [N m s/rad] of R(a) diag(critical / q2,
 * critical / q3) R(a)^T, each entry in the order of that product (tilt_damping) */
static inline void nd_tilt_block(double critical, double q2, double q3, double angle,
                                 double c[4]) {
    double co = cos(angle), si = sin(angle), a = critical / q2, b = critical / q3;
    c[0] = (co * a) * co + (-si * b) * (-si);
    c[1] = (co * a) * si + (-si * b) * co;
    c[2] = (si * a) * co + (co * b) * (-si);
    c[3] = (si * a) * si + (co * b) * co;
}

/* the drive-tilt damping coupling on the 4 x 4 damping matrix C (row-major, coordinates
 * theta_1..3, x_1) [N m s/rad, N s/m]: C_1k = C_k1 = kappa_k sqrt(C_11 C_kk) for k = 2, 3
 * (drive_tilt_damping; C unchanged when both kappa are 0); -1, with the error of the Python
 * model, if C is then not positive definite (an active damper: its Cholesky factorisation
 * fails) */
static inline int nd_drive_tilt_coupling(NativeInstance *inst, double C[16]) {
    double kappa[2], L[16] = {0.0};
    kappa[0] = native_value(inst, "damping_coupling_2");
    kappa[1] = native_value(inst, "damping_coupling_3");
    if (!isfinite(kappa[0]) || !isfinite(kappa[1])) return -1;
    if (kappa[0] == 0.0 && kappa[1] == 0.0) return 0;
    for (int k = 1; k <= 2; k++) C[k] = C[4 * k] = kappa[k - 1] * sqrt(C[0] * C[5 * k]);
    for (int j = 0; j < 4; j++) { /* C = L L^T */
        double d = C[5 * j];
        for (int m = 0; m < j; m++) d -= L[4 * j + m] * L[4 * j + m];
        if (!(d > 0.0)) {
            native_error(inst, "damping_coupling_2 = %g and damping_coupling_3 = %g make the "
                         "damping matrix indefinite (an active damper) with this tilt damping",
                         kappa[0], kappa[1]);
            return -1;
        }
        L[5 * j] = sqrt(d);
        for (int i = j + 1; i < 4; i++) {
            double a = C[4 * i + j];
            for (int m = 0; m < j; m++) a -= L[4 * i + m] * L[4 * j + m];
            L[4 * i + j] = a / L[5 * j];
        }
    }
    return 0;
}

#endif
