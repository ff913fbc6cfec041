/* The FMI 2.0 co-simulation entry points of every native FMU of this project.
 *
 * One generic core over the variable table of NATIVE_VARIABLES (written at build time) and the
 * model's three functions (native_model.h). The core owns what every FMU must do the same way:
 *   - the life cycle (instantiate, setup, initialisation mode, steps, terminate, reset, free);
 *   - get and set by value reference with the type, causality and phase checks: a write to a
 *     parameter after initialisation, or to an output, is fmi2Error naming the variable;
 *   - every parameter and input checked against its documented range at
 *     fmi2ExitInitializationMode (fmi2Error, a log line with the name and the range);
 *   - steps: a currentCommunicationPoint that is not the instance's time is fmi2Error; an input
 *     outside its range, a rejection by the model, a non-finite Real or an output outside its
 *     bounds is fmi2Discard with the values, the dynamic state and the streams as before;
 *   - order-1 input derivatives for the coming step;
 *   - the FMU state: get / set / free and serialisation. A serialised state is a fixed header
 *     (magic, format, GUID digest, sizes), the time, every value, the model's dynamic state and
 *     the streams, and a 64-bit FNV-1a checksum over all of it. A blob whose checksum, header or
 *     sizes do not match, or whose values are not finite or lie outside their ranges, is
 *     fmi2Error with the instance unchanged. Restoring into an instance that was only
 *     instantiated (or has other parameters) initialises it with the saved parameters first;
 *   - seeded normal streams (xoshiro256** with splitmix64 seeding, Marsaglia's polar method),
 *     part of the FMU state;
 *   - logging through the host's logger: errors and warnings always, information with debug
 *     logging on.
 */
#include <float.h>
#include <math.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "fmi2Functions.h"
#include "native_model.h"

#define STATE_MAGIC "GYRONAT1"
#define STATE_FORMAT 1u
#define MESSAGE_SIZE 1024

typedef enum { PHASE_INSTANTIATED, PHASE_INITIALIZATION, PHASE_STEPPING, PHASE_TERMINATED
} Phase;

typedef struct {
    uint64_t s[4];
    double spare;     /* the second normal of the last polar pair */
    double has_spare; /* 0 or 1, a double so that the state is one array of doubles */
} Stream;

struct NativeInstance {
    fmi2CallbackFunctions cb;
    char *name;
    int logging_on;
    Phase phase;
    int initialized; /* the model's memos are built (initialize returned 0) */
    double time;
    double last_successful_time;
    double *values;      /* NATIVE_N_VARIABLES */
    double *lo, *hi;     /* the bounds a value must keep */
    double *derivative;  /* order-1 input derivatives for the coming step */
    int has_derivative;
    double *dynamic;
    int n_dynamic;
    Stream streams[NATIVE_STREAMS];
    /* the snapshot a rejected step returns to */
    double *saved_values;
    double *saved_dynamic;
    Stream saved_streams[NATIVE_STREAMS];
    void *model;
};

/* ---------------------------------------------------------------- memory and logging ---- */

void *native_alloc(NativeInstance *inst, size_t count, size_t size) {
    if (count == 0) count = 1;
    return inst->cb.allocateMemory ? inst->cb.allocateMemory(count, size) : calloc(count, size);
}

void native_free(NativeInstance *inst, void *p) {
    if (p == NULL) return;
    if (inst->cb.freeMemory) inst->cb.freeMemory(p); else free(p);
}

static void log_line(NativeInstance *inst, fmi2Status status, const char *category,
                     const char *fmt, va_list ap) {
    char message[MESSAGE_SIZE];
    if (inst == NULL || inst->cb.logger == NULL) return;
    if (status == fmi2OK && !inst->logging_on) return;
    vsnprintf(message, sizeof message, fmt, ap);
    /* the logger formats its message: '#' and '%' are escaped for it */
    {
        char escaped[2 * MESSAGE_SIZE];
        size_t j = 0;
        for (size_t i = 0; message[i] != '\0' && j + 2 < sizeof escaped; i++) {
            if (message[i] == '%' || message[i] == '#') escaped[j++] = message[i];
            escaped[j++] = message[i];
        }
        escaped[j] = '\0';
        inst->cb.logger(inst->cb.componentEnvironment, inst->name, status, category, escaped);
    }
}

void native_error(NativeInstance *inst, const char *fmt, ...) {
    va_list ap;
    va_start(ap, fmt);
    log_line(inst, fmi2Error, "logStatusError", fmt, ap);
    va_end(ap);
}

void native_warning(NativeInstance *inst, const char *fmt, ...) {
    va_list ap;
    va_start(ap, fmt);
    log_line(inst, fmi2Warning, "logStatusWarning", fmt, ap);
    va_end(ap);
}

void native_info(NativeInstance *inst, const char *fmt, ...) {
    va_list ap;
    va_start(ap, fmt);
    log_line(inst, fmi2OK, "logAll", fmt, ap);
    va_end(ap);
}

/* ---------------------------------------------------------------- the model's view ------ */

int native_vr(const char *name) {
    for (int i = 0; i < NATIVE_N_VARIABLES; i++)
        if (strcmp(NATIVE_VARIABLES[i].name, name) == 0) return i;
    return -1;
}

int native_require(NativeInstance *inst, const char *name) {
    int vr = native_vr(name);
    if (vr < 0) native_error(inst, "the FMU has no variable %s", name);
    return vr;
}

double native_value(NativeInstance *inst, const char *name) {
    int vr = native_require(inst, name);
    return vr < 0 ? NAN : inst->values[vr];
}

double *native_values(NativeInstance *inst) { return inst->values; }

double native_derivative(NativeInstance *inst, int vr) {
    return (vr >= 0 && vr < NATIVE_N_VARIABLES) ? inst->derivative[vr] : 0.0;
}

int native_has_derivatives(NativeInstance *inst) { return inst->has_derivative; }

double *native_dynamic(NativeInstance *inst, int n) {
    if (inst->dynamic != NULL && inst->n_dynamic == n) return inst->dynamic;
    native_free(inst, inst->dynamic);
    native_free(inst, inst->saved_dynamic);
    inst->dynamic = native_alloc(inst, (size_t)n, sizeof(double));
    inst->saved_dynamic = native_alloc(inst, (size_t)n, sizeof(double));
    if (inst->dynamic == NULL || inst->saved_dynamic == NULL) {
        native_free(inst, inst->dynamic);
        native_free(inst, inst->saved_dynamic);
        inst->dynamic = inst->saved_dynamic = NULL;
        inst->n_dynamic = 0;
        return NULL;
    }
    inst->n_dynamic = n;
    return inst->dynamic;
}

int native_dynamic_size(NativeInstance *inst) { return inst->n_dynamic; }

void *native_model_data(NativeInstance *inst) { return inst->model; }

void native_set_model_data(NativeInstance *inst, void *data) { inst->model = data; }

void native_set_bounds(NativeInstance *inst, int vr, double lo, double hi) {
    if (vr < 0 || vr >= NATIVE_N_VARIABLES) return;
    inst->lo[vr] = lo;
    inst->hi[vr] = hi;
}

/* ---------------------------------------------------------------- normal streams -------- */

static uint64_t splitmix64(uint64_t *x) {
    uint64_t z = (*x += 0x9E3779B97F4A7C15ull);
    z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ull;
    z = (z ^ (z >> 27)) * 0x94D049BB133111EBull;
    return z ^ (z >> 31);
}

static uint64_t rotl(uint64_t x, int k) { return (x << k) | (x >> (64 - k)); }

static uint64_t xoshiro_next(uint64_t *s) {
    uint64_t result = rotl(s[1] * 5u, 7) * 9u, t = s[1] << 17;
    s[2] ^= s[0];
    s[3] ^= s[1];
    s[1] ^= s[2];
    s[0] ^= s[3];
    s[2] ^= t;
    s[3] = rotl(s[3], 45);
    return result;
}

void native_seed(NativeInstance *inst, int stream, uint64_t seed) {
    Stream *st;
    uint64_t x;
    if (stream < 0 || stream >= NATIVE_STREAMS) return;
    st = &inst->streams[stream];
    /* each stream of one seed is a different sequence */
    x = seed ^ (0xD1B54A32D192ED03ull * (uint64_t)(stream + 1));
    for (int i = 0; i < 4; i++) st->s[i] = splitmix64(&x);
    st->has_spare = 0.0;
    st->spare = 0.0;
}

double native_normal(NativeInstance *inst, int stream) {
    Stream *st = &inst->streams[stream < 0 || stream >= NATIVE_STREAMS ? 0 : stream];
    double u, v, r, f;
    if (st->has_spare != 0.0) {
        st->has_spare = 0.0;
        return st->spare;
    }
    do { /* 53-bit uniforms on (-1, 1) */
        u = (double)(xoshiro_next(st->s) >> 11) * (2.0 / 9007199254740992.0) - 1.0;
        v = (double)(xoshiro_next(st->s) >> 11) * (2.0 / 9007199254740992.0) - 1.0;
        r = u * u + v * v;
    } while (r >= 1.0 || r == 0.0);
    f = sqrt(-2.0 * log(r) / r);
    st->spare = v * f;
    st->has_spare = 1.0;
    return u * f;
}

/* ---------------------------------------------------------------- helpers --------------- */

static NativeInstance *instance(fmi2Component c) { return (NativeInstance *)c; }

static int is_parameter(int vr) { return NATIVE_VARIABLES[vr].causality == NV_PARAMETER; }

/* the default bounds of every variable: its range, or +-NATIVE_VALUE_LIMIT where it has none */
static void default_bounds(NativeInstance *inst) {
    for (int i = 0; i < NATIVE_N_VARIABLES; i++) {
        const NvVariable *v = &NATIVE_VARIABLES[i];
        inst->lo[i] = isinf(v->min) ? -NATIVE_VALUE_LIMIT : v->min;
        inst->hi[i] = isinf(v->max) ? NATIVE_VALUE_LIMIT : v->max;
    }
}

static void reset_values(NativeInstance *inst) {
    for (int i = 0; i < NATIVE_N_VARIABLES; i++) {
        inst->values[i] = NATIVE_VARIABLES[i].start;
        inst->derivative[i] = 0.0;
    }
    default_bounds(inst);
    inst->has_derivative = 0;
    memset(inst->streams, 0, sizeof inst->streams);
}

static void release_model(NativeInstance *inst) {
    if (inst->initialized && NATIVE_MODEL.release) NATIVE_MODEL.release(inst);
    inst->model = NULL;
    inst->initialized = 0;
}

static void format_range(char *out, size_t size, const NvVariable *v) {
    char lo[40] = "-inf", hi[40] = "inf";
    if (isfinite(v->min)) snprintf(lo, sizeof lo, "%.12g", v->min);
    if (isfinite(v->max)) snprintf(hi, sizeof hi, "%.12g", v->max);
    snprintf(out, size, "[%s, %s]", lo, hi);
}

/* 0 if value may be the value of variable vr (finite, in range, integral for an Integer) */
static int check_value(NativeInstance *inst, int vr, double value, int log_it) {
    const NvVariable *v = &NATIVE_VARIABLES[vr];
    char range[96];
    if (v->causality != NV_PARAMETER && v->causality != NV_INPUT) return 0;
    if (isfinite(value) && value >= v->min && value <= v->max
        && (v->type != NV_INTEGER || value == floor(value))) return 0;
    if (log_it) {
        format_range(range, sizeof range, v);
        native_error(inst, "parameter %s = %.12g is outside its range %s", v->name, value,
                     range);
    }
    return -1;
}

static int run_initialize(NativeInstance *inst) {
    release_model(inst);
    default_bounds(inst);
    if (NATIVE_MODEL.initialize(inst) != 0) {
        if (NATIVE_MODEL.release) NATIVE_MODEL.release(inst);
        inst->model = NULL;
        return -1;
    }
    inst->initialized = 1;
    return 0;
}

static void snapshot(NativeInstance *inst) {
    memcpy(inst->saved_values, inst->values, sizeof(double) * (size_t)NATIVE_N_VARIABLES);
    if (inst->n_dynamic > 0)
        memcpy(inst->saved_dynamic, inst->dynamic, sizeof(double) * (size_t)inst->n_dynamic);
    memcpy(inst->saved_streams, inst->streams, sizeof inst->streams);
}

static void restore_snapshot(NativeInstance *inst) {
    memcpy(inst->values, inst->saved_values, sizeof(double) * (size_t)NATIVE_N_VARIABLES);
    if (inst->n_dynamic > 0)
        memcpy(inst->dynamic, inst->saved_dynamic, sizeof(double) * (size_t)inst->n_dynamic);
    memcpy(inst->streams, inst->saved_streams, sizeof inst->streams);
}

/* the first Real after a step that is not finite or outside its bounds, or -1 */
static int first_bad_value(NativeInstance *inst) {
    for (int i = 0; i < NATIVE_N_VARIABLES; i++) {
        double x = inst->values[i];
        if (!isfinite(x)) return i;
        if (NATIVE_VARIABLES[i].causality == NV_OUTPUT && (x < inst->lo[i] || x > inst->hi[i]))
            return i;
    }
    for (int i = 0; i < inst->n_dynamic; i++)
        if (!isfinite(inst->dynamic[i])) return NATIVE_N_VARIABLES;
    return -1;
}

/* ---------------------------------------------------------------- FMI: common ----------- */

const char *fmi2GetTypesPlatform(void) { return fmi2TypesPlatform; }

const char *fmi2GetVersion(void) { return fmi2Version; }

fmi2Status fmi2SetDebugLogging(fmi2Component c, fmi2Boolean loggingOn, size_t nCategories,
                               const fmi2String categories[]) {
    (void)nCategories;
    (void)categories;
    if (c == NULL) return fmi2Error;
    instance(c)->logging_on = loggingOn ? 1 : 0;
    return fmi2OK;
}

fmi2Component fmi2Instantiate(fmi2String instanceName, fmi2Type fmuType, fmi2String fmuGUID,
                              fmi2String fmuResourceLocation,
                              const fmi2CallbackFunctions *functions, fmi2Boolean visible,
                              fmi2Boolean loggingOn) {
    NativeInstance probe, *inst;
    size_t n = (size_t)NATIVE_N_VARIABLES, name_len;
    (void)fmuResourceLocation;
    (void)visible;
    memset(&probe, 0, sizeof probe);
    if (functions != NULL) probe.cb = *functions;
    probe.name = (char *)(instanceName ? instanceName : "");
    probe.logging_on = 1;
    if (fmuType != fmi2CoSimulation) {
        native_error(&probe, "this FMU is for co-simulation only");
        return NULL;
    }
    if (fmuGUID == NULL || strcmp(fmuGUID, NATIVE_GUID) != 0) {
        native_error(&probe, "GUID %s does not match this FMU's %s", fmuGUID ? fmuGUID : "(none)",
                     NATIVE_GUID);
        return NULL;
    }
    inst = native_alloc(&probe, 1, sizeof *inst);
    if (inst == NULL) return NULL;
    inst->cb = probe.cb;
    inst->logging_on = loggingOn ? 1 : 0;
    name_len = strlen(probe.name) + 1;
    inst->name = native_alloc(inst, name_len, 1);
    inst->values = native_alloc(inst, n, sizeof(double));
    inst->lo = native_alloc(inst, n, sizeof(double));
    inst->hi = native_alloc(inst, n, sizeof(double));
    inst->derivative = native_alloc(inst, n, sizeof(double));
    inst->saved_values = native_alloc(inst, n, sizeof(double));
    if (!inst->name || !inst->values || !inst->lo || !inst->hi || !inst->derivative
        || !inst->saved_values) {
        native_error(&probe, "out of memory");
        fmi2FreeInstance(inst);
        return NULL;
    }
    memcpy(inst->name, probe.name, name_len);
    reset_values(inst);
    inst->phase = PHASE_INSTANTIATED;
    return inst;
}

void fmi2FreeInstance(fmi2Component c) {
    NativeInstance *inst = instance(c);
    if (inst == NULL) return;
    release_model(inst);
    native_free(inst, inst->dynamic);
    native_free(inst, inst->saved_dynamic);
    native_free(inst, inst->values);
    native_free(inst, inst->lo);
    native_free(inst, inst->hi);
    native_free(inst, inst->derivative);
    native_free(inst, inst->saved_values);
    native_free(inst, inst->name);
    native_free(inst, inst);
}

fmi2Status fmi2SetupExperiment(fmi2Component c, fmi2Boolean toleranceDefined,
                               fmi2Real tolerance, fmi2Real startTime,
                               fmi2Boolean stopTimeDefined, fmi2Real stopTime) {
    NativeInstance *inst = instance(c);
    (void)toleranceDefined;
    (void)tolerance;
    if (inst == NULL) return fmi2Error;
    if (inst->phase != PHASE_INSTANTIATED) {
        native_error(inst, "fmi2SetupExperiment is allowed only after fmi2Instantiate");
        return fmi2Error;
    }
    if (!isfinite(startTime) || (stopTimeDefined && !(stopTime >= startTime))) {
        native_error(inst, "the experiment's start %g and stop %g times are not an interval",
                     startTime, stopTime);
        return fmi2Error;
    }
    inst->time = inst->last_successful_time = startTime;
    return fmi2OK;
}

fmi2Status fmi2EnterInitializationMode(fmi2Component c) {
    NativeInstance *inst = instance(c);
    if (inst == NULL) return fmi2Error;
    if (inst->phase != PHASE_INSTANTIATED) {
        native_error(inst, "fmi2EnterInitializationMode is allowed only once, after "
                           "fmi2Instantiate or fmi2Reset");
        return fmi2Error;
    }
    inst->phase = PHASE_INITIALIZATION;
    return fmi2OK;
}

fmi2Status fmi2ExitInitializationMode(fmi2Component c) {
    NativeInstance *inst = instance(c);
    int bad = 0;
    if (inst == NULL) return fmi2Error;
    if (inst->phase != PHASE_INITIALIZATION) {
        native_error(inst, "fmi2ExitInitializationMode is allowed only in initialisation mode");
        return fmi2Error;
    }
    for (int i = 0; i < NATIVE_N_VARIABLES; i++)
        if (check_value(inst, i, inst->values[i], 1) != 0) bad = 1;
    if (bad || run_initialize(inst) != 0) return fmi2Error; /* stays in initialisation mode */
    inst->phase = PHASE_STEPPING;
    return fmi2OK;
}

fmi2Status fmi2Terminate(fmi2Component c) {
    NativeInstance *inst = instance(c);
    if (inst == NULL) return fmi2Error;
    if (inst->phase == PHASE_TERMINATED) {
        native_error(inst, "fmi2Terminate: the instance is already terminated");
        return fmi2Error;
    }
    if (inst->phase != PHASE_STEPPING) {
        native_error(inst, "fmi2Terminate is allowed only after initialisation");
        return fmi2Error;
    }
    inst->phase = PHASE_TERMINATED;
    return fmi2OK;
}

fmi2Status fmi2Reset(fmi2Component c) {
    NativeInstance *inst = instance(c);
    if (inst == NULL) return fmi2Error;
    release_model(inst);
    reset_values(inst);
    if (inst->n_dynamic > 0) memset(inst->dynamic, 0, sizeof(double) * (size_t)inst->n_dynamic);
    inst->time = inst->last_successful_time = 0.0;
    inst->phase = PHASE_INSTANTIATED;
    return fmi2OK;
}

/* ---------------------------------------------------------------- FMI: values ----------- */

static int check_access(NativeInstance *inst, const fmi2ValueReference vr[], size_t nvr,
                        NvType type, const char *what) {
    static const char *type_names[] = {"Real", "Integer", "Boolean"};
    if (inst == NULL) return -1;
    if (nvr > 0 && vr == NULL) {
        native_error(inst, "%s: no value references", what);
        return -1;
    }
    for (size_t i = 0; i < nvr; i++) {
        if (vr[i] >= (fmi2ValueReference)NATIVE_N_VARIABLES) {
            native_error(inst, "%s: no variable has value reference %u", what, (unsigned)vr[i]);
            return -1;
        }
        if (NATIVE_VARIABLES[vr[i]].type != type) {
            native_error(inst, "%s: %s is not a %s variable", what, NATIVE_VARIABLES[vr[i]].name,
                         type_names[type]);
            return -1;
        }
    }
    return 0;
}

static int check_writable(NativeInstance *inst, fmi2ValueReference vr) {
    const NvVariable *v = &NATIVE_VARIABLES[vr];
    if (inst->phase == PHASE_TERMINATED) {
        native_error(inst, "%s cannot be set after fmi2Terminate", v->name);
        return -1;
    }
    if (v->causality == NV_INPUT) return 0;
    if (v->causality == NV_PARAMETER) {
        if (inst->phase == PHASE_INSTANTIATED || inst->phase == PHASE_INITIALIZATION) return 0;
        native_error(inst, "parameter %s is fixed after initialisation", v->name);
        return -1;
    }
    native_error(inst, "%s is %s: it cannot be set", v->name,
                 v->variability == NV_CONSTANT ? "a constant" : "computed by the FMU");
    return -1;
}

static fmi2Status get_values(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                             NvType type, void *out, const char *what) {
    NativeInstance *inst = instance(c);
    if (check_access(inst, vr, nvr, type, what) != 0) return fmi2Error;
    if (nvr > 0 && out == NULL) return fmi2Error;
    for (size_t i = 0; i < nvr; i++) {
        double x = inst->values[vr[i]];
        if (type == NV_REAL) ((fmi2Real *)out)[i] = x;
        else if (type == NV_INTEGER) ((fmi2Integer *)out)[i] = (fmi2Integer)x;
        else ((fmi2Boolean *)out)[i] = x != 0.0 ? fmi2True : fmi2False;
    }
    return fmi2OK;
}

fmi2Status fmi2GetReal(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                       fmi2Real value[]) {
    return get_values(c, vr, nvr, NV_REAL, value, "fmi2GetReal");
}

fmi2Status fmi2GetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                          fmi2Integer value[]) {
    return get_values(c, vr, nvr, NV_INTEGER, value, "fmi2GetInteger");
}

fmi2Status fmi2GetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                          fmi2Boolean value[]) {
    return get_values(c, vr, nvr, NV_BOOLEAN, value, "fmi2GetBoolean");
}

fmi2Status fmi2GetString(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                         fmi2String value[]) {
    (void)vr;
    (void)value;
    if (c == NULL) return fmi2Error;
    if (nvr == 0) return fmi2OK;
    native_error(instance(c), "fmi2GetString: this FMU has no String variables");
    return fmi2Error;
}

static fmi2Status set_values(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                             NvType type, const void *in, const char *what) {
    NativeInstance *inst = instance(c);
    if (check_access(inst, vr, nvr, type, what) != 0) return fmi2Error;
    if (nvr > 0 && in == NULL) return fmi2Error;
    for (size_t i = 0; i < nvr; i++)
        if (check_writable(inst, vr[i]) != 0) return fmi2Error;
    for (size_t i = 0; i < nvr; i++) {
        double x;
        if (type == NV_REAL) x = ((const fmi2Real *)in)[i];
        else if (type == NV_INTEGER) x = (double)((const fmi2Integer *)in)[i];
        else x = ((const fmi2Boolean *)in)[i] ? 1.0 : 0.0;
        inst->values[vr[i]] = x;
    }
    return fmi2OK;
}

fmi2Status fmi2SetReal(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                       const fmi2Real value[]) {
    return set_values(c, vr, nvr, NV_REAL, value, "fmi2SetReal");
}

fmi2Status fmi2SetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                          const fmi2Integer value[]) {
    return set_values(c, vr, nvr, NV_INTEGER, value, "fmi2SetInteger");
}

fmi2Status fmi2SetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                          const fmi2Boolean value[]) {
    return set_values(c, vr, nvr, NV_BOOLEAN, value, "fmi2SetBoolean");
}

fmi2Status fmi2SetString(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                         const fmi2String value[]) {
    (void)vr;
    (void)value;
    if (c == NULL) return fmi2Error;
    if (nvr == 0) return fmi2OK;
    native_error(instance(c), "fmi2SetString: this FMU has no String variables");
    return fmi2Error;
}

/* ---------------------------------------------------------------- FMI: FMU state -------- */

/* the serialised state: header, values, dynamic state, streams, checksum */
typedef struct {
    char magic[8];
    uint64_t format;
    uint64_t guid_digest;
    uint64_t n_values;
    uint64_t n_dynamic;
    uint64_t n_streams;
    double time;
    double last_successful_time;
    uint64_t initialized;
} StateHeader;

typedef struct {
    size_t size;
    unsigned char *bytes;
} NativeState;

static uint64_t fnv1a(const unsigned char *p, size_t n) {
    uint64_t h = 0xCBF29CE484222325ull;
    for (size_t i = 0; i < n; i++) {
        h ^= p[i];
        h *= 0x100000001B3ull;
    }
    return h;
}

static uint64_t guid_digest(void) {
    return fnv1a((const unsigned char *)NATIVE_GUID, strlen(NATIVE_GUID));
}

static size_t state_size(int n_dynamic) {
    return sizeof(StateHeader) + sizeof(double) * ((size_t)NATIVE_N_VARIABLES + (size_t)n_dynamic)
           + sizeof(Stream) * NATIVE_STREAMS + sizeof(uint64_t);
}

static void write_state(NativeInstance *inst, unsigned char *out) {
    StateHeader h;
    unsigned char *p = out;
    uint64_t sum;
    memset(&h, 0, sizeof h);
    memcpy(h.magic, STATE_MAGIC, 8);
    h.format = STATE_FORMAT;
    h.guid_digest = guid_digest();
    h.n_values = (uint64_t)NATIVE_N_VARIABLES;
    h.n_dynamic = (uint64_t)inst->n_dynamic;
    h.n_streams = NATIVE_STREAMS;
    h.time = inst->time;
    h.last_successful_time = inst->last_successful_time;
    h.initialized = (uint64_t)(inst->phase == PHASE_STEPPING);
    memcpy(p, &h, sizeof h);
    p += sizeof h;
    memcpy(p, inst->values, sizeof(double) * (size_t)NATIVE_N_VARIABLES);
    p += sizeof(double) * (size_t)NATIVE_N_VARIABLES;
    if (inst->n_dynamic > 0) memcpy(p, inst->dynamic, sizeof(double) * (size_t)inst->n_dynamic);
    p += sizeof(double) * (size_t)inst->n_dynamic;
    memcpy(p, inst->streams, sizeof inst->streams);
    p += sizeof inst->streams;
    sum = fnv1a(out, (size_t)(p - out));
    memcpy(p, &sum, sizeof sum);
}

static NativeState *new_state(NativeInstance *inst, size_t size) {
    NativeState *s = native_alloc(inst, 1, sizeof *s);
    if (s == NULL) return NULL;
    s->bytes = native_alloc(inst, size, 1);
    if (s->bytes == NULL) {
        native_free(inst, s);
        return NULL;
    }
    s->size = size;
    return s;
}

fmi2Status fmi2GetFMUstate(fmi2Component c, fmi2FMUstate *FMUstate) {
    NativeInstance *inst = instance(c);
    size_t size;
    NativeState *s;
    if (inst == NULL || FMUstate == NULL) return fmi2Error;
    size = state_size(inst->n_dynamic);
    s = (NativeState *)*FMUstate;
    if (s == NULL || s->size != size) {
        if (s != NULL) fmi2FreeFMUstate(c, FMUstate);
        s = new_state(inst, size);
        if (s == NULL) {
            native_error(inst, "out of memory for the FMU state");
            return fmi2Error;
        }
        *FMUstate = s;
    }
    write_state(inst, s->bytes);
    return fmi2OK;
}

/* 0 if bytes are a state this FMU wrote, intact and in range; *h and the parts are its own */
static int parse_state(NativeInstance *inst, const unsigned char *bytes, size_t size,
                       StateHeader *h, const double **values, const double **dynamic,
                       const Stream **streams) {
    uint64_t sum;
    size_t expected;
    if (size < sizeof *h + sizeof sum) {
        native_error(inst, "the FMU state is too short (%zu bytes)", size);
        return -1;
    }
    memcpy(h, bytes, sizeof *h);
    if (memcmp(h->magic, STATE_MAGIC, 8) != 0 || h->format != STATE_FORMAT) {
        native_error(inst, "not an FMU state of a native FMU of this project");
        return -1;
    }
    if (h->guid_digest != guid_digest() || h->n_values != (uint64_t)NATIVE_N_VARIABLES
        || h->n_streams != NATIVE_STREAMS || h->n_dynamic > (uint64_t)(size / sizeof(double))) {
        native_error(inst, "the FMU state is of another FMU");
        return -1;
    }
    expected = state_size((int)h->n_dynamic);
    if (size != expected) {
        native_error(inst, "the FMU state has %zu bytes, expected %zu", size, expected);
        return -1;
    }
    memcpy(&sum, bytes + size - sizeof sum, sizeof sum);
    if (sum != fnv1a(bytes, size - sizeof sum)) {
        native_error(inst, "the FMU state's checksum does not match: it was altered");
        return -1;
    }
    *values = (const double *)(const void *)(bytes + sizeof *h);
    *dynamic = *values + NATIVE_N_VARIABLES;
    *streams = (const Stream *)(const void *)(*dynamic + h->n_dynamic);
    if (!isfinite(h->time) || !isfinite(h->last_successful_time)) {
        native_error(inst, "the FMU state's time is not finite");
        return -1;
    }
    for (int i = 0; i < NATIVE_N_VARIABLES; i++) {
        double x;
        memcpy(&x, *values + i, sizeof x);
        if (!isfinite(x) || check_value(inst, i, x, 1) != 0) {
            if (!isfinite(x)) native_error(inst, "the FMU state's %s is not finite",
                                           NATIVE_VARIABLES[i].name);
            return -1;
        }
        if (NATIVE_VARIABLES[i].variability == NV_CONSTANT && x != NATIVE_VARIABLES[i].start) {
            native_error(inst, "the FMU state's constant %s differs from this FMU's",
                         NATIVE_VARIABLES[i].name);
            return -1;
        }
    }
    for (uint64_t i = 0; i < h->n_dynamic; i++) {
        double x;
        memcpy(&x, *dynamic + i, sizeof x);
        if (!isfinite(x)) {
            native_error(inst, "the FMU state's internal state %u is not finite", (unsigned)i);
            return -1;
        }
    }
    return 0;
}

/* whether the parameters of values equal the instance's */
static int same_parameters(NativeInstance *inst, const double *values) {
    for (int i = 0; i < NATIVE_N_VARIABLES; i++) {
        double x;
        memcpy(&x, values + i, sizeof x);
        if (is_parameter(i) && x != inst->values[i]) return 0;
    }
    return 1;
}

static fmi2Status apply_state(NativeInstance *inst, const unsigned char *bytes, size_t size) {
    StateHeader h;
    const double *values, *dynamic;
    const Stream *streams;
    double *backup;
    Phase phase = inst->phase;
    if (parse_state(inst, bytes, size, &h, &values, &dynamic, &streams) != 0) return fmi2Error;
    if (h.initialized && (!inst->initialized || !same_parameters(inst, values))) {
        /* initialise with the saved parameters; on failure, back to the instance's own */
        backup = native_alloc(inst, (size_t)NATIVE_N_VARIABLES, sizeof(double));
        if (backup == NULL) return fmi2Error;
        memcpy(backup, inst->values, sizeof(double) * (size_t)NATIVE_N_VARIABLES);
        memcpy(inst->values, values, sizeof(double) * (size_t)NATIVE_N_VARIABLES);
        if (run_initialize(inst) != 0 || (uint64_t)inst->n_dynamic != h.n_dynamic) {
            native_error(inst, "the FMU state does not fit this FMU's model");
            memcpy(inst->values, backup, sizeof(double) * (size_t)NATIVE_N_VARIABLES);
            if (phase == PHASE_STEPPING) run_initialize(inst); else release_model(inst);
            native_free(inst, backup);
            return fmi2Error;
        }
        native_free(inst, backup);
    } else if ((uint64_t)inst->n_dynamic != h.n_dynamic && h.initialized) {
        native_error(inst, "the FMU state has %u internal states, this instance %d",
                     (unsigned)h.n_dynamic, inst->n_dynamic);
        return fmi2Error;
    }
    memcpy(inst->values, values, sizeof(double) * (size_t)NATIVE_N_VARIABLES);
    if (h.initialized && h.n_dynamic > 0)
        memcpy(inst->dynamic, dynamic, sizeof(double) * (size_t)h.n_dynamic);
    memcpy(inst->streams, streams, sizeof inst->streams);
    inst->time = h.time;
    inst->last_successful_time = h.last_successful_time;
    inst->has_derivative = 0;
    memset(inst->derivative, 0, sizeof(double) * (size_t)NATIVE_N_VARIABLES);
    if (h.initialized) inst->phase = PHASE_STEPPING;
    return fmi2OK;
}

fmi2Status fmi2SetFMUstate(fmi2Component c, fmi2FMUstate FMUstate) {
    NativeInstance *inst = instance(c);
    NativeState *s = (NativeState *)FMUstate;
    if (inst == NULL) return fmi2Error;
    if (s == NULL) {
        native_error(inst, "fmi2SetFMUstate: no FMU state");
        return fmi2Error;
    }
    return apply_state(inst, s->bytes, s->size);
}

fmi2Status fmi2FreeFMUstate(fmi2Component c, fmi2FMUstate *FMUstate) {
    NativeInstance *inst = instance(c);
    NativeState *s;
    if (inst == NULL || FMUstate == NULL) return fmi2Error;
    s = (NativeState *)*FMUstate;
    if (s != NULL) {
        native_free(inst, s->bytes);
        native_free(inst, s);
    }
    *FMUstate = NULL;
    return fmi2OK;
}

fmi2Status fmi2SerializedFMUstateSize(fmi2Component c, fmi2FMUstate FMUstate, size_t *size) {
    NativeState *s = (NativeState *)FMUstate;
    if (c == NULL || s == NULL || size == NULL) return fmi2Error;
    *size = s->size;
    return fmi2OK;
}

fmi2Status fmi2SerializeFMUstate(fmi2Component c, fmi2FMUstate FMUstate, fmi2Byte serializedState[],
                                 size_t size) {
    NativeState *s = (NativeState *)FMUstate;
    if (c == NULL || s == NULL || serializedState == NULL) return fmi2Error;
    if (size < s->size) {
        native_error(instance(c), "fmi2SerializeFMUstate: %zu bytes given, %zu needed", size,
                     s->size);
        return fmi2Error;
    }
    memcpy(serializedState, s->bytes, s->size);
    return fmi2OK;
}

fmi2Status fmi2DeSerializeFMUstate(fmi2Component c, const fmi2Byte serializedState[],
                                   size_t size, fmi2FMUstate *FMUstate) {
    NativeInstance *inst = instance(c);
    StateHeader h;
    const double *values, *dynamic;
    const Stream *streams;
    NativeState *s;
    if (inst == NULL || serializedState == NULL || FMUstate == NULL) return fmi2Error;
    if (parse_state(inst, (const unsigned char *)serializedState, size, &h, &values, &dynamic,
                    &streams) != 0) return fmi2Error;
    s = new_state(inst, size);
    if (s == NULL) return fmi2Error;
    memcpy(s->bytes, serializedState, size);
    if (*FMUstate != NULL) fmi2FreeFMUstate(c, FMUstate);
    *FMUstate = s;
    return fmi2OK;
}

/* ---------------------------------------------------------------- FMI: steps ------------ */

fmi2Status fmi2SetRealInputDerivatives(fmi2Component c, const fmi2ValueReference vr[],
                                       size_t nvr, const fmi2Integer order[],
                                       const fmi2Real value[]) {
    NativeInstance *inst = instance(c);
    if (check_access(inst, vr, nvr, NV_REAL, "fmi2SetRealInputDerivatives") != 0)
        return fmi2Error;
    for (size_t i = 0; i < nvr; i++) {
        const NvVariable *v = &NATIVE_VARIABLES[vr[i]];
        if (!v->has_derivative) {
            native_error(inst, "%s takes no input derivatives", v->name);
            return fmi2Error;
        }
        if (order[i] != 1) {
            native_error(inst, "%s: only first derivatives are taken (order %d given)", v->name,
                         (int)order[i]);
            return fmi2Error;
        }
        if (!isfinite(value[i])) {
            native_error(inst, "the derivative of %s is not finite", v->name);
            return fmi2Error;
        }
    }
    for (size_t i = 0; i < nvr; i++) inst->derivative[vr[i]] = value[i];
    if (nvr > 0) inst->has_derivative = 1;
    return fmi2OK;
}

fmi2Status fmi2GetRealOutputDerivatives(fmi2Component c, const fmi2ValueReference vr[],
                                        size_t nvr, const fmi2Integer order[],
                                        fmi2Real value[]) {
    (void)vr;
    (void)order;
    (void)value;
    if (c == NULL) return fmi2Error;
    if (nvr == 0) return fmi2OK;
    native_error(instance(c), "this FMU provides no output derivatives");
    return fmi2Error;
}

static void clear_derivatives(NativeInstance *inst) {
    if (!inst->has_derivative) return;
    memset(inst->derivative, 0, sizeof(double) * (size_t)NATIVE_N_VARIABLES);
    inst->has_derivative = 0;
}

fmi2Status fmi2DoStep(fmi2Component c, fmi2Real currentCommunicationPoint,
                      fmi2Real communicationStepSize,
                      fmi2Boolean noSetFMUStatePriorToCurrentPoint) {
    NativeInstance *inst = instance(c);
    double t = currentCommunicationPoint, h = communicationStepSize;
    int bad;
    (void)noSetFMUStatePriorToCurrentPoint;
    if (inst == NULL) return fmi2Error;
    if (inst->phase != PHASE_STEPPING) {
        native_error(inst, "fmi2DoStep is allowed only after initialisation, before "
                           "fmi2Terminate");
        return fmi2Error;
    }
    if (!(isfinite(h) && h > 0.0)) {
        native_error(inst, "the communication step %g must be positive and finite", h);
        return fmi2Error;
    }
    /* the host's points may differ from the instance's sum of steps by rounding only */
    if (!(fabs(t - inst->time) <= 1e-9 * h + 1e-12 * fabs(inst->time))) {
        native_error(inst, "currentCommunicationPoint %.17g is not the instance's time %.17g",
                     t, inst->time);
        return fmi2Error;
    }
    for (int i = 0; i < NATIVE_N_VARIABLES; i++) {
        if (NATIVE_VARIABLES[i].causality != NV_INPUT) continue;
        if (check_value(inst, i, inst->values[i], 0) != 0) {
            char range[96];
            format_range(range, sizeof range, &NATIVE_VARIABLES[i]);
            native_warning(inst, "input %s = %g is outside its range %s: step rejected",
                           NATIVE_VARIABLES[i].name, inst->values[i], range);
            clear_derivatives(inst);
            return fmi2Discard;
        }
    }
    snapshot(inst);
    if (NATIVE_MODEL.step(inst, inst->time, h) != 0) {
        restore_snapshot(inst);
        clear_derivatives(inst);
        return fmi2Discard;
    }
    bad = first_bad_value(inst);
    if (bad >= 0) {
        native_warning(inst, "the step from t = %.17g s by %g s left %s %s: step rejected",
                       inst->time, h, bad < NATIVE_N_VARIABLES ? NATIVE_VARIABLES[bad].name
                                                               : "an internal state",
                       bad < NATIVE_N_VARIABLES && isfinite(inst->values[bad])
                           ? "outside its bounds" : "not finite");
        restore_snapshot(inst);
        clear_derivatives(inst);
        return fmi2Discard;
    }
    clear_derivatives(inst);
    inst->time = t + h;
    inst->last_successful_time = inst->time;
    return fmi2OK;
}

fmi2Status fmi2CancelStep(fmi2Component c) {
    if (c == NULL) return fmi2Error;
    native_error(instance(c), "fmi2CancelStep: steps are not asynchronous");
    return fmi2Error;
}

fmi2Status fmi2GetStatus(fmi2Component c, const fmi2StatusKind s, fmi2Status *value) {
    (void)s;
    if (c == NULL || value == NULL) return fmi2Error;
    *value = fmi2OK; /* a step never stays pending */
    return fmi2Discard;
}

fmi2Status fmi2GetRealStatus(fmi2Component c, const fmi2StatusKind s, fmi2Real *value) {
    if (c == NULL || value == NULL) return fmi2Error;
    if (s != fmi2LastSuccessfulTime) return fmi2Discard;
    *value = instance(c)->last_successful_time;
    return fmi2OK;
}

fmi2Status fmi2GetIntegerStatus(fmi2Component c, const fmi2StatusKind s, fmi2Integer *value) {
    (void)s;
    (void)value;
    return c == NULL ? fmi2Error : fmi2Discard;
}

fmi2Status fmi2GetBooleanStatus(fmi2Component c, const fmi2StatusKind s, fmi2Boolean *value) {
    if (c == NULL || value == NULL) return fmi2Error;
    if (s != fmi2Terminated) return fmi2Discard;
    *value = fmi2False; /* a rejected step leaves the instance able to go on */
    return fmi2OK;
}

fmi2Status fmi2GetStringStatus(fmi2Component c, const fmi2StatusKind s, fmi2String *value) {
    (void)s;
    (void)value;
    return c == NULL ? fmi2Error : fmi2Discard;
}

/* ---------------------------------------------------------------- unused in CS ---------- */

fmi2Status fmi2GetDirectionalDerivative(fmi2Component c, const fmi2ValueReference vUnknown_ref[],
                                        size_t nUnknown, const fmi2ValueReference vKnown_ref[],
                                        size_t nKnown, const fmi2Real dvKnown[],
                                        fmi2Real dvUnknown[]) {
    (void)vUnknown_ref;
    (void)nUnknown;
    (void)vKnown_ref;
    (void)nKnown;
    (void)dvKnown;
    (void)dvUnknown;
    if (c == NULL) return fmi2Error;
    native_error(instance(c), "this FMU provides no directional derivatives");
    return fmi2Error;
}
