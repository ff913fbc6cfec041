/* The contract between the native FMI 2.0 core (native_fmu.c) and one native model.
 *
 * A native FMU is compiled from: native_fmu.c (the FMI 2.0 co-simulation entry points, the
 * variable table, FMU state, logging, the seeded normal streams), native_linalg.c (dense
 * matrix exponential, factorisations), one model file (memsgyro.c, gyrosensor.c, ...) and one
 * data file written at build time (<ModelIdentifier>_data.c: the variable table, the GUID and
 * the device's baked data). No Python at run time.
 *
 * Value references: the value reference of a variable is its index in NATIVE_VARIABLES, for
 * every type. All values live in one double array (Integer and Boolean values as exact
 * doubles, 0.0 / 1.0 for a Boolean).
 *
 * Life cycle as seen by a model:
 *   initialize(inst)  at fmi2ExitInitializationMode, after the core has checked every
 *                     parameter and input against its [min, max] (a value outside fails with
 *                     a message naming it and its range). The model checks the relations
 *                     between parameters (native_error naming them, return non-zero), builds
 *                     its memos from the parameters, calls native_dynamic() once for its
 *                     dynamic state and sets it, the outputs and the calculated parameters.
 *                     It must be a pure function of the parameter values: the core also calls
 *                     it when an FMU state is restored into an instance, then overwrites the
 *                     dynamic state, the values and the streams with the saved ones.
 *   step(inst, t, h)  one communication step from t to t + h on the values (inputs as held by
 *                     the host, native_derivative() for order-1 input derivatives). Return 0
 *                     when done, 1 to reject the step (fmi2Discard). The core snapshots the
 *                     values, the dynamic state and the streams before the step and restores
 *                     them on a rejection, on a non-finite Real, or on an output outside its
 *                     bounds (native_set_bounds), so a model never undoes anything itself.
 *   release(inst)     free the model's memos (native_free).
 * No allocation per step for a step size already seen: memos keyed by the step size.
 */
#ifndef NATIVE_MODEL_H
#define NATIVE_MODEL_H

#include <stddef.h>
#include <stdint.h>

typedef enum { NV_REAL, NV_INTEGER, NV_BOOLEAN } NvType;
typedef enum { NV_PARAMETER, NV_CALCULATED, NV_INPUT, NV_OUTPUT, NV_LOCAL } NvCausality;
typedef enum { NV_CONSTANT, NV_FIXED, NV_TUNABLE, NV_DISCRETE, NV_CONTINUOUS } NvVariability;

typedef struct {
    const char *name;
    NvType type;
    NvCausality causality;
    NvVariability variability;
    double start;
    double min, max;    /* the documented range; -HUGE_VAL / HUGE_VAL where there is none */
    int has_derivative; /* an input with order-1 derivatives (fmi2SetRealInputDerivatives) */
} NvVariable;

typedef struct NativeInstance NativeInstance;

typedef struct {
    int (*initialize)(NativeInstance *inst);
    int (*step)(NativeInstance *inst, double t, double h);
    void (*release)(NativeInstance *inst);
} NativeModel;

/* written at build time in <ModelIdentifier>_data.c */
extern const char NATIVE_GUID[];
extern const int NATIVE_N_VARIABLES;
extern const NvVariable NATIVE_VARIABLES[];
/* the bound of a Real output without a range of its own (the Python FMUs' limit) */
extern const double NATIVE_VALUE_LIMIT;
/* defined by the model file */
extern const NativeModel NATIVE_MODEL;

/* ---- what the core gives a model ---- */
/* the value reference of a variable; -1 if the FMU has no such variable */
int native_vr(const char *name);
/* the value reference of a variable the model needs; -1, with an error logged, if the FMU has
 * no such variable */
int native_require(NativeInstance *inst, const char *name);
/* the value of a variable the model needs; NaN, with an error logged, if the FMU has none */
double native_value(NativeInstance *inst, const char *name);
/* every variable's value by value reference */
double *native_values(NativeInstance *inst);
/* the order-1 derivative the host set for input vr for the coming step (0 if none) */
double native_derivative(NativeInstance *inst, int vr);
/* non-zero when the host set any input derivative for the coming step */
int native_has_derivatives(NativeInstance *inst);
/* the model's dynamic state (part of the FMU state): allocated once, in initialize; a second
 * call returns the same array; NULL on allocation failure */
double *native_dynamic(NativeInstance *inst, int n);
int native_dynamic_size(NativeInstance *inst);
/* the model's private memos */
void *native_model_data(NativeInstance *inst);
void native_set_model_data(NativeInstance *inst, void *data);
/* memory through the host's callbacks (zeroed); native_free(NULL) does nothing */
void *native_alloc(NativeInstance *inst, size_t count, size_t size);
void native_free(NativeInstance *inst, void *p);
/* bounds of a Real output that a step must keep (default: the variable's min and max, or
 * +-NATIVE_VALUE_LIMIT where it has none) */
void native_set_bounds(NativeInstance *inst, int vr, double lo, double hi);
/* the refusal of geometric_nonlinearity by a model built for an elastic rotor, which has no
 * stretching terms: the text of reduced_order.constants.RIGID_ROTOR_STRETCHING */
#define RIGID_ROTOR_STRETCHING \
    "the tethers' stretching terms are those of the rigid rotor: the geometric nonlinearity " \
    "cannot be combined with rotor_model = 1 (elastic)"
/* seeded standard normal streams (part of the FMU state) */
#define NATIVE_STREAMS 4
void native_seed(NativeInstance *inst, int stream, uint64_t seed);
double native_normal(NativeInstance *inst, int stream);
/* log lines through the host's logger: an error (the call returns fmi2Error), a warning, or
 * information (category logAll) */
void native_error(NativeInstance *inst, const char *fmt, ...);
void native_warning(NativeInstance *inst, const char *fmt, ...);
void native_info(NativeInstance *inst, const char *fmt, ...);

#endif
