/* The material over temperature (reduced_order.physics.temperature) and the similarity scaling
 * of the reduced-order model (reduced_order.models.temperature), for the native models that
 * take the temperature at run time.
 *
 * About the reference temperature T0 (reference_temperature [K]) Young's and the shear modulus
 * scale by e = 1 + youngs_modulus_tc (T - T0), every length by s = 1 + thermal_expansion
 * (T - T0) with the mass conserved, and each quality factor by (T0 / T)^q_temperature_exponent.
 * The device at T is then the device at T0 scaled by similarity: with D = diag(s, s, s, 1) on
 * the coordinates (theta_1..3 [rad], x_1 [m]), M -> D M D, K -> e s D K D,
 * C -> sqrt(e s) / (Q(T) / Q(T0)) D C D, g, g23 and the inertial participations by s^2, the
 * bounce participation mass unchanged; every natural frequency by sqrt(e s). At T0 every ratio
 * is exactly 1; an FMU's temperature 0 (no Brownian forces) leaves the material at T0. */
#ifndef NATIVE_TEMPERATURE_H
#define NATIVE_TEMPERATURE_H

#include <math.h>

#include "native_model.h"

/* the material's ratios at one temperature to those at the reference (MaterialScaling) */
typedef struct {
    double temperature; /* T [K] */
    double e;           /* E(T) / E(T0) [1] */
    double s;           /* L(T) / L(T0) [1] */
    double q;           /* Q(T) / Q(T0) [1] */
} NtScaling;

/* sqrt(e s): the ratio of every natural frequency [1] */
static inline double nt_frequency_ratio(const NtScaling *sc) { return sqrt(sc->e * sc->s); }

/* the length scale of each coordinate, D = diag(s^p) with p = (1, 1, 1, 0) [1] */
static inline void nt_coordinate_scale(const NtScaling *sc, double d[4]) {
    d[0] = d[1] = d[2] = sc->s;
    d[3] = 1.0;
}

/* the ratios at temperature t [K] from the design's run-time temperature fields
 * (material_scaling); -1, with an error, for a temperature outside the material model */
static inline int nt_material_scaling(NativeInstance *inst, double t, NtScaling *sc) {
    const double tc = native_value(inst, "youngs_modulus_tc");
    const double alpha = native_value(inst, "thermal_expansion");
    const double n = native_value(inst, "q_temperature_exponent");
    const double t0 = native_value(inst, "reference_temperature");
    const double dt = t - t0;
    if (!(isfinite(t) && t >= 0.0)) {
        native_error(inst, "temperature must be a finite number >= 0 K, got %.17g", t);
        return -1;
    }
    if (!isfinite(tc) || !isfinite(alpha) || !isfinite(n) || !isfinite(t0)) return -1;
    sc->temperature = t;
    sc->e = 1.0 + tc * dt;
    sc->s = 1.0 + alpha * dt;
    if (n == 0.0 || dt == 0.0) {
        sc->q = 1.0;
    } else if (t > 0.0) {
        sc->q = pow(t0 / t, n);
    } else {
        native_error(inst, "temperature must be > 0 K with q_temperature_exponent = %g", n);
        return -1;
    }
    if (!(sc->e > 0.0 && sc->s > 0.0)) {
        native_error(inst, "temperature %g K is outside the material model: E(T)/E(T0) = "
                     "%.3g, L(T)/L(T0) = %.3g", t, sc->e, sc->s);
        return -1;
    }
    return 0;
}

/* the ratios of an FMU's temperature parameter or input t [K] (device_at_temperature): those
 * of the material at t, and 0 (the switch "no Brownian forces") leaves the material at the
 * reference temperature (every ratio 1); -1 with an error as nt_material_scaling */
static inline int nt_device_scaling(NativeInstance *inst, double t, NtScaling *sc) {
    if (t == 0.0) {
        sc->temperature = native_value(inst, "reference_temperature");
        sc->e = sc->s = sc->q = 1.0;
        return 0;
    }
    return nt_material_scaling(inst, t, sc);
}

/* a symmetric 4 x 4 coordinate matrix X (row-major) at the scaling: X_ij f d_i d_j, f the
 * matrix's own factor (mass 1, stiffness e s, damping sqrt(e s) / q), in the order of
 * modal_model_at_temperature */
static inline void nt_scale_matrix(const NtScaling *sc, double f, const double *x, double *y) {
    double d[4];
    nt_coordinate_scale(sc, d);
    for (int i = 0; i < 4; i++)
        for (int j = 0; j < 4; j++) y[4 * i + j] = x[4 * i + j] * f * (d[i] * d[j]);
}

#endif
