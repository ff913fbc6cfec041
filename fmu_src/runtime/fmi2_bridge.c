/* The part of the FMI binary that calls the Python slave: gyrofmu_python.so, loaded by
 * fmi2_loader.c once Python's symbols are in the process. It exports the FMI 2.0 co-simulation
 * functions under the names gyrofmu_fmi2... and is built against Python's stable ABI (all but
 * python_start.c, linked into the same library).
 *
 * - Interpreter: a Python host's running interpreter is used. Otherwise one is started
 *   (python_start.c: isolated, in UTF-8 mode, with the home and program name of the
 *   configuration the loader chose and handed over with gyrofmu_use_config, else of
 *   resources/gyrofmu_python.cfg; a Python that cannot start fails fmi2Instantiate with a
 *   message and never ends the host) and its site directories are added; it is never
 *   finalised (the process exits cleanly; Python's stdout is not flushed: log via FMI).
 * - Paths (the resources folder, the site directories) are bytes; they reach Python decoded
 *   with its file system encoding, so that Python encodes them back to the same bytes.
 * - Import: resources/gyrofmu_bootstrap.py imports the slave module (once per process and FMU:
 *   it stays in sys.modules under its unique name; sys.path is restored).
 * - Values: each slave owns three tables (Real float64, Integer int32, Boolean int32) indexed
 *   by value reference; fmi2Get/Set* copy to and from them in C, checking each variable's
 *   access flags (a fixed parameter after initialisation is an error). Only fmi2DoStep, the
 *   mode changes and the FMU state call into Python.
 * - Errors: a Python exception is logged with its message and returns fmi2Error; the instance
 *   stays usable. Messages go to the instance's own logger (errors and warnings always, the
 *   rest when debug logging is on).
 */
#define Py_LIMITED_API 0x030B0000
#define PY_SSIZE_T_CLEAN
#include <Python.h>

#include <dlfcn.h>
#include <math.h>
#include <pthread.h>
#include <stdarg.h>
#include <stdint.h>
#include <string.h>

#include "fmi2Functions.h"
#include "python_start.h"
#include "runtime_config.h"

/* access flags of a variable, one byte per value reference (set by the Python slave) */
#define ACCESS_EXISTS 8
#define ACCESS_SET_BEFORE_STEP 1 /* in Instantiated and Initialization mode */
#define ACCESS_SET_STEPPING 2    /* in Step mode */
#define ACCESS_INPUT 4           /* a Real input: a value outside its range rejects the step */
#define ACCESS_DERIVATIVE 16     /* a Real input whose first time derivative the slave uses */

/* the entry points, named gyrofmu_<FMI function> and resolved by the loader with dlsym */
#define EXPORT __attribute__((visibility("default")))

#define INSTANCE_MAGIC 0x47594e53u /* "GYNS" */
#define STATE_MAGIC 0x47595354u    /* "GYST" */

enum { REAL = 0, INTEGER = 1, BOOLEAN = 2, N_KINDS = 3 };
static const char *const KIND_NAME[N_KINDS] = {"Real", "Integer", "Boolean"};

typedef enum { INSTANTIATED, INITIALIZATION, STEP, TERMINATED } Mode;
static const char *const MODE_NAME[] = {"Instantiated", "Initialization", "Step", "Terminated"};

typedef struct {
    Py_buffer view;
    void *data;
    size_t n;                    /* variables */
    fmi2ValueReference first;    /* value reference of entry 0 */
    const unsigned char *access; /* n bytes, owned by access_bytes */
    PyObject *access_bytes;
} Table;

typedef struct {
    uint32_t magic;
    char *name;
    fmi2CallbackFunctions cb;
    int logging_on;
    Mode mode;
    double time;
    PyObject *slave, *log, *advance, *discard;
    double *before; /* the Real table before the current step (restored on a rejected step) */
    Py_buffer derivative_view; /* the slave's _fmi_input_derivatives, one per Real vr */
    double *derivative;        /* first time derivatives of the inputs for the next step */
    Py_buffer bounds_view;     /* the slave's _fmi_real_bounds: minima, then maxima */
    const double *low, *high;  /* the range of each Real value (the slave may narrow it) */
    Table table[N_KINDS];
    unsigned char *bad; /* per Real vr: the input lies outside its range (or is NaN) */
    size_t n_bad;
} Instance;

typedef struct {
    uint32_t magic;
    size_t size;
    unsigned char data[];
} State;

static pthread_mutex_t init_lock = PTHREAD_MUTEX_INITIALIZER;
static PyObject *slave_class = NULL; /* this FMU's slave class (one per loaded binary) */
static gyrofmu_config given_config;   /* the runtime the loader chose (gyrofmu_use_config) */
static int config_given = 0;

/* ------------------------------------------------------------------ logging */
static void log_message(const Instance *in, fmi2Status status, const char *category,
                        const char *format, ...) {
    char text[4096];
    va_list args;
    if (in->cb.logger == NULL || (status < fmi2Warning && !in->logging_on)) return;
    va_start(args, format);
    vsnprintf(text, sizeof text, format, args);
    va_end(args);
    in->cb.logger(in->cb.componentEnvironment, in->name, status, category, "%s", text);
}

/* Forwards the messages the slave queued in its _fmi_log list (GIL held). */
static void drain_log(Instance *in) {
    Py_ssize_t i, n = PyList_Size(in->log);
    for (i = 0; i < n; i++) {
        PyObject *item = PyList_GetItem(in->log, i); /* borrowed */
        long status = PyLong_AsLong(PyTuple_GetItem(item, 0));
        const char *category = PyUnicode_AsUTF8AndSize(PyTuple_GetItem(item, 1), NULL);
        const char *text = PyUnicode_AsUTF8AndSize(PyTuple_GetItem(item, 2), NULL);
        if (PyErr_Occurred()) {
            PyErr_Clear();
            continue;
        }
        log_message(in, (fmi2Status)status, category, "%s", text);
    }
    if (n > 0) PyList_SetSlice(in->log, 0, n, NULL);
}

/* Logs the pending Python exception as "<where>: <message>" and clears it (GIL held). */
static fmi2Status log_exception(const Instance *in, const char *where) {
    PyObject *type, *value, *trace, *text = NULL, *type_name = NULL;
    const char *message = "unknown error", *kind = "";
    PyErr_Fetch(&type, &value, &trace);
    PyErr_NormalizeException(&type, &value, &trace);
    if (value != NULL) text = PyObject_Str(value);
    if (text != NULL) message = PyUnicode_AsUTF8AndSize(text, NULL);
    if (message == NULL) message = "unprintable error";
    if (type != NULL && !PyErr_GivenExceptionMatches(type, PyExc_ValueError)) {
        type_name = PyObject_GetAttrString(type, "__name__");
        if (type_name != NULL) kind = PyUnicode_AsUTF8AndSize(type_name, NULL);
    }
    PyErr_Clear();
    log_message(in, fmi2Error, "logStatusError", "%s: %s%s%s", where, kind ? kind : "",
                kind && kind[0] ? ": " : "", message);
    Py_XDECREF(type_name);
    Py_XDECREF(text);
    Py_XDECREF(type);
    Py_XDECREF(value);
    Py_XDECREF(trace);
    return fmi2Error;
}

/* ------------------------------------------------------------------ interpreter */
/* The pending exception as "Type: message" in out, cleared (GIL held). */
static void exception_text(char *out, size_t cap) {
    PyObject *type, *value, *trace, *text = NULL, *name = NULL;
    const char *message = NULL, *kind = NULL;
    PyErr_Fetch(&type, &value, &trace);
    PyErr_NormalizeException(&type, &value, &trace);
    if (value != NULL) text = PyObject_Str(value);
    if (text != NULL) message = PyUnicode_AsUTF8AndSize(text, NULL);
    if (type != NULL) name = PyObject_GetAttrString(type, "__name__");
    if (name != NULL) kind = PyUnicode_AsUTF8AndSize(name, NULL);
    PyErr_Clear();
    snprintf(out, cap, "%s: %s", kind != NULL ? kind : "error",
             message != NULL ? message : "unprintable error");
    Py_XDECREF(name);
    Py_XDECREF(text);
    Py_XDECREF(type);
    Py_XDECREF(value);
    Py_XDECREF(trace);
}

/* Starts an interpreter if the process has none (a C host) and adds the site directories of
 * the configuration; 0 on success. */
static int ensure_interpreter(const char *resources, char *err, size_t errlen) {
    static gyrofmu_config cfg;
    char why[1024];
    int i;
    PyObject *site, *dir, *r = NULL;
    if (Py_IsInitialized()) return 0;
    if (config_given) cfg = given_config;
    else if (gyrofmu_read_config(resources, &cfg, err, errlen) != 0) return -1;
    if (gyrofmu_start_python(&cfg, err, errlen) != 0) return -1;
    site = PyImport_ImportModule("site");
    for (i = 0; site != NULL && i < cfg.n_site; i++) {
        dir = PyUnicode_DecodeFSDefault(cfg.site[i]);
        r = dir != NULL ? PyObject_CallMethod(site, "addsitedir", "O", dir) : NULL;
        Py_XDECREF(dir);
        if (r == NULL) break;
        Py_DECREF(r);
    }
    if (site == NULL || PyErr_Occurred()) {
        /* the interpreter runs on: a later fmi2Instantiate uses it as it is */
        exception_text(why, sizeof why);
        snprintf(err, errlen, "cannot add the site directories of %s: %s", cfg.source, why);
        Py_XDECREF(site);
        PyEval_SaveThread();
        return -1;
    }
    Py_DECREF(site);
    PyEval_SaveThread(); /* release the GIL: every call takes it with PyGILState_Ensure */
    return 0;
}

/* The Python runtime the next fmi2Instantiate starts if the process has no interpreter yet:
 * the loader's choice (fmi2_loader.c), made before it loaded that runtime's libpython. */
EXPORT void gyrofmu_use_config(const gyrofmu_config *cfg) {
    pthread_mutex_lock(&init_lock);
    given_config = *cfg;
    config_given = 1;
    pthread_mutex_unlock(&init_lock);
}

/* The slave class, imported by resources/gyrofmu_bootstrap.py (GIL held); NULL on error. */
static PyObject *load_slave_class(const char *resources, const char *guid) {
    char path[GYROFMU_PATH_MAX + 32];
    PyObject *code = NULL, *globals = NULL, *result = NULL, *load = NULL;
    FILE *f;
    long size;
    char *source = NULL;
    if (slave_class != NULL) return slave_class;
    snprintf(path, sizeof path, "%s/gyrofmu_bootstrap.py", resources);
    f = fopen(path, "rb");
    if (f == NULL) {
        PyErr_Format(PyExc_OSError, "cannot read %s", path);
        return NULL;
    }
    fseek(f, 0, SEEK_END);
    size = ftell(f);
    fseek(f, 0, SEEK_SET);
    source = (char *)calloc((size_t)size + 1, 1);
    if (source == NULL || fread(source, 1, (size_t)size, f) != (size_t)size) {
        fclose(f);
        free(source);
        PyErr_Format(PyExc_OSError, "cannot read %s", path);
        return NULL;
    }
    fclose(f);
    code = Py_CompileString(source, path, Py_file_input);
    free(source);
    if (code == NULL) return NULL;
    globals = PyDict_New();
    if (globals != NULL && PyDict_SetItemString(globals, "__builtins__", PyEval_GetBuiltins()) == 0)
        result = PyEval_EvalCode(code, globals, globals);
    if (result != NULL) load = PyDict_GetItemString(globals, "load"); /* borrowed */
    if (load != NULL)
        slave_class = PyObject_CallFunction(load, "Ns", PyUnicode_DecodeFSDefault(resources),
                                            guid);
    else if (result != NULL) PyErr_SetString(PyExc_RuntimeError, "bootstrap defines no load()");
    Py_XDECREF(result);
    Py_XDECREF(globals);
    Py_DECREF(code);
    return slave_class;
}

/* Whether the host's GUID is the slave class's (checked at every instantiation; GIL held). */
static int same_guid(PyObject *cls, const char *guid) {
    PyObject *own = PyObject_GetAttrString(cls, "_fmi_guid");
    const char *text = own != NULL ? PyUnicode_AsUTF8AndSize(own, NULL) : NULL;
    int same = text != NULL && guid != NULL && strcmp(text, guid) == 0;
    PyErr_Clear();
    Py_XDECREF(own);
    return same;
}

/* ------------------------------------------------------------------ tables */
static int attach_table(Instance *in, int kind, PyObject *array, PyObject *access,
                        fmi2ValueReference first) {
    Table *t = &in->table[kind];
    Py_ssize_t itemsize = kind == REAL ? (Py_ssize_t)sizeof(double) : (Py_ssize_t)sizeof(int32_t);
    if (PyObject_GetBuffer(array, &t->view, PyBUF_WRITABLE | PyBUF_C_CONTIGUOUS | PyBUF_FORMAT)
        != 0)
        return -1;
    if (t->view.itemsize != itemsize || !PyBytes_Check(access)
        || PyBytes_Size(access) * itemsize != t->view.len) {
        PyBuffer_Release(&t->view);
        t->view.obj = NULL;
        PyErr_Format(PyExc_TypeError, "the slave's %s table or its access flags are malformed",
                     KIND_NAME[kind]);
        return -1;
    }
    t->data = t->view.buf;
    t->n = (size_t)(t->view.len / itemsize);
    t->first = first;
    Py_INCREF(access);
    t->access_bytes = access;
    t->access = (const unsigned char *)PyBytes_AsString(access);
    return 0;
}

/* the slave's float64 array attribute `name`, per_value entries per Real value, into view */
static int attach_reals(Instance *in, const char *name, size_t per_value, Py_buffer *view) {
    PyObject *a = PyObject_GetAttrString(in->slave, name);
    int ok = a != NULL && PyObject_GetBuffer(a, view, PyBUF_WRITABLE | PyBUF_C_CONTIGUOUS
                                             | PyBUF_FORMAT) == 0;
    Py_XDECREF(a);
    if (ok && (view->itemsize != (Py_ssize_t)sizeof(double)
               || (size_t)view->len != per_value * in->table[REAL].n * sizeof(double))) {
        PyErr_Format(PyExc_TypeError, "the slave's %s is malformed", name);
        ok = 0;
    }
    return ok ? 0 : -1;
}

static const char *variable_name(const Instance *in, int kind, size_t index, char *buf,
                                 size_t cap) {
    /* GIL held */
    PyObject *names = PyObject_GetAttrString(in->slave, "_fmi_names"), *row, *item;
    const char *s = NULL;
    snprintf(buf, cap, "#%zu", index);
    if (names == NULL) {
        PyErr_Clear();
        return buf;
    }
    row = PyTuple_GetItem(names, kind);
    item = row != NULL ? PyTuple_GetItem(row, (Py_ssize_t)index) : NULL;
    if (item != NULL) s = PyUnicode_AsUTF8AndSize(item, NULL);
    if (s != NULL) gyrofmu_copy(buf, s, cap);
    PyErr_Clear();
    Py_DECREF(names);
    return buf;
}

static void refresh_bad_inputs(Instance *in) {
    const Table *t = &in->table[REAL];
    const double *v = (const double *)t->data;
    size_t i;
    in->n_bad = 0;
    for (i = 0; i < t->n; i++) {
        in->bad[i] = (unsigned char)((t->access[i] & ACCESS_INPUT)
                                     && !(v[i] >= in->low[i] && v[i] <= in->high[i]));
        in->n_bad += in->bad[i];
    }
}

static Instance *checked(fmi2Component c) {
    Instance *in = (Instance *)c;
    return in != NULL && in->magic == INSTANCE_MAGIC ? in : NULL;
}

/* index of vr in table kind, or (size_t)-1 */
static size_t lookup(const Instance *in, int kind, fmi2ValueReference vr) {
    const Table *t = &in->table[kind];
    size_t i;
    if (vr < t->first) return (size_t)-1;
    i = (size_t)(vr - t->first);
    return i < t->n && (t->access[i] & ACCESS_EXISTS) ? i : (size_t)-1;
}

static fmi2Status get_values(fmi2Component c, int kind, const fmi2ValueReference vr[], size_t n,
                             void *out) {
    Instance *in = checked(c);
    size_t k, i;
    if (in == NULL) return fmi2Error;
    for (k = 0; k < n; k++) {
        i = lookup(in, kind, vr[k]);
        if (i == (size_t)-1) {
            log_message(in, fmi2Error, "logStatusError", "fmi2Get%s: no %s variable has value "
                        "reference %u", KIND_NAME[kind], KIND_NAME[kind], (unsigned)vr[k]);
            return fmi2Error;
        }
        if (kind == REAL) ((fmi2Real *)out)[k] = ((const double *)in->table[kind].data)[i];
        else ((fmi2Integer *)out)[k] = ((const int32_t *)in->table[kind].data)[i];
    }
    return fmi2OK;
}

static fmi2Status set_values(fmi2Component c, int kind, const fmi2ValueReference vr[], size_t n,
                             const void *values) {
    Instance *in = checked(c);
    unsigned char need;
    size_t k, i;
    Table *t;
    if (in == NULL) return fmi2Error;
    t = &in->table[kind];
    need = in->mode == STEP ? ACCESS_SET_STEPPING
                            : in->mode == TERMINATED ? 0 : ACCESS_SET_BEFORE_STEP;
    for (k = 0; k < n; k++) { /* check all first: a rejected call changes nothing */
        i = lookup(in, kind, vr[k]);
        if (i == (size_t)-1) {
            log_message(in, fmi2Error, "logStatusError", "fmi2Set%s: no %s variable has value "
                        "reference %u", KIND_NAME[kind], KIND_NAME[kind], (unsigned)vr[k]);
            return fmi2Error;
        }
        if (!(t->access[i] & need)) {
            char name[256];
            PyGILState_STATE g = PyGILState_Ensure();
            variable_name(in, kind, i, name, sizeof name);
            PyGILState_Release(g);
            log_message(in, fmi2Error, "logStatusError", "fmi2Set%s: variable '%s' cannot be "
                        "set in %s mode%s", KIND_NAME[kind], name, MODE_NAME[in->mode],
                        in->mode == STEP ? " (a fixed parameter, or not an input)" : "");
            return fmi2Error;
        }
    }
    for (k = 0; k < n; k++) {
        i = lookup(in, kind, vr[k]);
        if (kind == REAL) {
            double v = ((const fmi2Real *)values)[k];
            ((double *)t->data)[i] = v;
            if (t->access[i] & ACCESS_INPUT) {
                unsigned char bad = (unsigned char)!(v >= in->low[i] && v <= in->high[i]);
                in->n_bad += (size_t)bad - (size_t)in->bad[i];
                in->bad[i] = bad;
            }
        } else if (kind == BOOLEAN) {
            ((int32_t *)t->data)[i] = ((const fmi2Boolean *)values)[k] != fmi2False;
        } else {
            ((int32_t *)t->data)[i] = ((const fmi2Integer *)values)[k];
        }
    }
    return fmi2OK;
}

/* Calls slave.<method>(*args) (GIL held); returns the result or NULL with the error logged. */
static PyObject *call_slave(Instance *in, const char *method, const char *where,
                            const char *format, ...) {
    PyObject *callable = PyObject_GetAttrString(in->slave, method), *args, *result = NULL;
    va_list va;
    if (callable == NULL) {
        log_exception(in, where);
        return NULL;
    }
    va_start(va, format);
    args = format[0] ? Py_VaBuildValue(format, va) : PyTuple_New(0);
    va_end(va);
    if (args != NULL && !PyTuple_Check(args)) {
        PyObject *one = PyTuple_Pack(1, args);
        Py_DECREF(args);
        args = one;
    }
    if (args != NULL) result = PyObject_Call(callable, args, NULL);
    Py_XDECREF(args);
    Py_DECREF(callable);
    drain_log(in);
    if (result == NULL) log_exception(in, where);
    return result;
}

static fmi2Status simple_call(fmi2Component c, const char *method, const char *where,
                              Mode required, Mode next) {
    Instance *in = checked(c);
    PyGILState_STATE g;
    PyObject *r;
    if (in == NULL) return fmi2Error;
    if (in->mode != required) {
        log_message(in, fmi2Error, "logStatusError", "%s called in %s mode", where,
                    MODE_NAME[in->mode]);
        return fmi2Error;
    }
    g = PyGILState_Ensure();
    r = call_slave(in, method, where, "");
    Py_XDECREF(r);
    PyGILState_Release(g);
    if (r == NULL) return fmi2Error;
    in->mode = next;
    return fmi2OK;
}

/* ------------------------------------------------------------------ FMI 2.0 functions */
EXPORT fmi2Status gyrofmu_fmi2SetDebugLogging(fmi2Component c, fmi2Boolean loggingOn, size_t nCategories,
                               const fmi2String categories[]) {
    Instance *in = checked(c);
    (void)nCategories;
    (void)categories;
    if (in == NULL) return fmi2Error;
    in->logging_on = loggingOn != fmi2False;
    return fmi2OK;
}

static void free_instance(Instance *in) {
    int k;
    PyGILState_STATE g = PyGILState_Ensure();
    for (k = 0; k < N_KINDS; k++) {
        if (in->table[k].view.obj != NULL) PyBuffer_Release(&in->table[k].view);
        Py_XDECREF(in->table[k].access_bytes);
    }
    if (in->derivative_view.obj != NULL) PyBuffer_Release(&in->derivative_view);
    if (in->bounds_view.obj != NULL) PyBuffer_Release(&in->bounds_view);
    Py_XDECREF(in->advance);
    Py_XDECREF(in->discard);
    Py_XDECREF(in->log);
    Py_XDECREF(in->slave);
    PyGILState_Release(g);
    in->magic = 0;
    free(in->bad);
    free(in->before);
    free(in->name);
    free(in);
}

EXPORT fmi2Component gyrofmu_fmi2Instantiate(fmi2String instanceName, fmi2Type fmuType, fmi2String fmuGUID,
                              fmi2String fmuResourceLocation,
                              const fmi2CallbackFunctions *functions, fmi2Boolean visible,
                              fmi2Boolean loggingOn) {
    char resources[GYROFMU_PATH_MAX], binary_dir[GYROFMU_PATH_MAX], err[2 * GYROFMU_PATH_MAX];
    Instance *in;
    PyGILState_STATE g;
    PyObject *cls, *tables = NULL, *access = NULL;
    fmi2ValueReference first = 0;
    int k, ok = 0;
    Dl_info info;
    (void)visible;
    in = (Instance *)calloc(1, sizeof *in);
    if (in == NULL) return NULL;
    in->magic = INSTANCE_MAGIC;
    in->name = strdup(instanceName != NULL ? instanceName : "");
    if (functions != NULL) in->cb = *functions;
    in->logging_on = loggingOn != fmi2False;
    if (fmuType != fmi2CoSimulation) {
        log_message(in, fmi2Error, "logStatusError", "fmi2Instantiate: this FMU supports "
                    "co-simulation only");
        free(in->name);
        free(in);
        return NULL;
    }
    gyrofmu_copy(binary_dir, ".", sizeof binary_dir);
    if (dladdr((void *)&gyrofmu_fmi2Instantiate, &info) != 0 && info.dli_fname != NULL) {
        char *slash;
        gyrofmu_copy(binary_dir, info.dli_fname, sizeof binary_dir);
        slash = strrchr(binary_dir, '/');
        if (slash != NULL) *slash = '\0';
    }
    gyrofmu_resources_dir(fmuResourceLocation, binary_dir, resources, sizeof resources);
    pthread_mutex_lock(&init_lock);
    if (ensure_interpreter(resources, err, sizeof err) != 0) {
        pthread_mutex_unlock(&init_lock);
        log_message(in, fmi2Error, "logStatusError", "fmi2Instantiate: %s", err);
        free(in->name);
        free(in);
        return NULL;
    }
    g = PyGILState_Ensure();
    cls = load_slave_class(resources, fmuGUID != NULL ? fmuGUID : "");
    pthread_mutex_unlock(&init_lock);
    if (cls != NULL && !same_guid(cls, fmuGUID)) {
        log_message(in, fmi2Error, "logStatusError", "fmi2Instantiate: GUID %s is not this "
                    "FMU's", fmuGUID != NULL ? fmuGUID : "(null)");
        cls = NULL;
    } else if (cls != NULL) {
        in->slave = PyObject_CallFunction(cls, "sN", in->name,
                                          PyUnicode_DecodeFSDefault(resources));
    }
    if (in->slave != NULL) {
        in->log = PyObject_GetAttrString(in->slave, "_fmi_log");
        in->advance = PyObject_GetAttrString(in->slave, "advance");
        in->discard = PyObject_GetAttrString(in->slave, "discard_step");
        tables = PyObject_GetAttrString(in->slave, "_fmi_tables");
        access = PyObject_GetAttrString(in->slave, "_fmi_access");
    }
    if (in->log != NULL && in->advance != NULL && in->discard != NULL && tables != NULL
        && access != NULL) {
        ok = 1;
        for (k = 0; k < N_KINDS && ok; k++) {
            ok = attach_table(in, k, PyTuple_GetItem(tables, k), PyTuple_GetItem(access, k),
                              first) == 0;
            first += (fmi2ValueReference)in->table[k].n;
        }
    }
    Py_XDECREF(tables);
    Py_XDECREF(access);
    if (ok) { /* the input derivatives, one per Real value, and the ranges, two per value */
        ok = attach_reals(in, "_fmi_input_derivatives", 1, &in->derivative_view) == 0
             && attach_reals(in, "_fmi_real_bounds", 2, &in->bounds_view) == 0;
    }
    if (ok) {
        in->derivative = (double *)in->derivative_view.buf;
        in->low = (const double *)in->bounds_view.buf;
        in->high = in->low + in->table[REAL].n;
    }
    if (ok) {
        in->bad = (unsigned char *)calloc(in->table[REAL].n + 1, 1);
        in->before = (double *)calloc(in->table[REAL].n + 1, sizeof(double));
        refresh_bad_inputs(in);
        drain_log(in);
    } else if (PyErr_Occurred()) {
        log_exception(in, "fmi2Instantiate");
    }
    PyGILState_Release(g);
    if (!ok) {
        free_instance(in);
        return NULL;
    }
    in->mode = INSTANTIATED;
    return in;
}

EXPORT void gyrofmu_fmi2FreeInstance(fmi2Component c) {
    Instance *in = checked(c);
    if (in != NULL) free_instance(in);
}

EXPORT fmi2Status gyrofmu_fmi2SetupExperiment(fmi2Component c, fmi2Boolean toleranceDefined, fmi2Real tolerance,
                               fmi2Real startTime, fmi2Boolean stopTimeDefined,
                               fmi2Real stopTime) {
    /* the slave needs nothing of the experiment: the start time is the FMU's time */
    Instance *in = checked(c);
    (void)toleranceDefined, (void)tolerance, (void)stopTimeDefined, (void)stopTime;
    if (in == NULL) return fmi2Error;
    if (in->mode != INSTANTIATED) {
        log_message(in, fmi2Error, "logStatusError", "fmi2SetupExperiment called in %s mode",
                    MODE_NAME[in->mode]);
        return fmi2Error;
    }
    if (!isfinite(startTime)) {
        log_message(in, fmi2Error, "logStatusError", "fmi2SetupExperiment: start time %g is "
                    "not finite", startTime);
        return fmi2Error;
    }
    in->time = startTime;
    return fmi2OK;
}

EXPORT fmi2Status gyrofmu_fmi2EnterInitializationMode(fmi2Component c) {
    return simple_call(c, "_fmi_enter_initialization", "fmi2EnterInitializationMode",
                       INSTANTIATED, INITIALIZATION);
}

EXPORT fmi2Status gyrofmu_fmi2ExitInitializationMode(fmi2Component c) {
    return simple_call(c, "_fmi_exit_initialization", "fmi2ExitInitializationMode",
                       INITIALIZATION, STEP);
}

EXPORT fmi2Status gyrofmu_fmi2Terminate(fmi2Component c) {
    Instance *in = checked(c);
    if (in != NULL && in->mode == INITIALIZATION) in->mode = STEP; /* after a failed start */
    return simple_call(c, "_fmi_terminate", "fmi2Terminate", STEP, TERMINATED);
}

EXPORT fmi2Status gyrofmu_fmi2Reset(fmi2Component c) {
    Instance *in = checked(c);
    PyGILState_STATE g;
    PyObject *r;
    if (in == NULL) return fmi2Error;
    g = PyGILState_Ensure();
    r = call_slave(in, "_fmi_reset", "fmi2Reset", "");
    Py_XDECREF(r);
    PyGILState_Release(g);
    if (r == NULL) return fmi2Error;
    in->mode = INSTANTIATED;
    in->time = 0.0;
    refresh_bad_inputs(in);
    return fmi2OK;
}

EXPORT fmi2Status gyrofmu_fmi2GetReal(fmi2Component c, const fmi2ValueReference vr[], size_t n,
                       fmi2Real value[]) {
    return get_values(c, REAL, vr, n, value);
}

EXPORT fmi2Status gyrofmu_fmi2GetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t n,
                          fmi2Integer value[]) {
    return get_values(c, INTEGER, vr, n, value);
}

EXPORT fmi2Status gyrofmu_fmi2GetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t n,
                          fmi2Boolean value[]) {
    return get_values(c, BOOLEAN, vr, n, value);
}

EXPORT fmi2Status gyrofmu_fmi2SetReal(fmi2Component c, const fmi2ValueReference vr[], size_t n,
                       const fmi2Real value[]) {
    return set_values(c, REAL, vr, n, value);
}

EXPORT fmi2Status gyrofmu_fmi2SetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t n,
                          const fmi2Integer value[]) {
    return set_values(c, INTEGER, vr, n, value);
}

EXPORT fmi2Status gyrofmu_fmi2SetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t n,
                          const fmi2Boolean value[]) {
    return set_values(c, BOOLEAN, vr, n, value);
}

static fmi2Status no_strings(fmi2Component c, size_t n, const char *where) {
    Instance *in = checked(c);
    if (in == NULL) return fmi2Error;
    if (n == 0) return fmi2OK;
    log_message(in, fmi2Error, "logStatusError", "%s: this FMU has no String variables", where);
    return fmi2Error;
}

EXPORT fmi2Status gyrofmu_fmi2GetString(fmi2Component c, const fmi2ValueReference vr[], size_t n,
                         fmi2String value[]) {
    (void)vr;
    (void)value;
    return no_strings(c, n, "fmi2GetString");
}

EXPORT fmi2Status gyrofmu_fmi2SetString(fmi2Component c, const fmi2ValueReference vr[], size_t n,
                         const fmi2String value[]) {
    (void)vr;
    (void)value;
    return no_strings(c, n, "fmi2SetString");
}

EXPORT fmi2Status gyrofmu_fmi2DoStep(fmi2Component c, fmi2Real t, fmi2Real h, fmi2Boolean noPrior) {
    Instance *in = checked(c);
    PyGILState_STATE g;
    PyObject *tt, *hh, *r;
    fmi2Status status;
    double *reals;
    size_t n;
    int overflow = 0;
    (void)noPrior;
    if (in == NULL) return fmi2Error;
    if (in->mode != STEP) {
        log_message(in, fmi2Error, "logStatusError", "fmi2DoStep called in %s mode",
                    MODE_NAME[in->mode]);
        return fmi2Error;
    }
    if (!(h > 0.0) || !isfinite(h)) {
        log_message(in, fmi2Error, "logStatusError", "fmi2DoStep: communication step size %.17g "
                    "must be finite and > 0", h);
        return fmi2Error;
    }
    if (!(fabs(t - in->time) <= 1e-9 * h + 1e-12 * fabs(in->time))) {
        log_message(in, fmi2Error, "logStatusError", "fmi2DoStep: currentCommunicationPoint "
                    "%.17g s does not match the FMU's time %.17g s", t, in->time);
        return fmi2Error;
    }
    g = PyGILState_Ensure();
    if (in->n_bad > 0) {
        char name[256];
        size_t i = 0;
        while (i < in->table[REAL].n && !in->bad[i]) i++;
        variable_name(in, REAL, i, name, sizeof name);
        PyGILState_Release(g);
        log_message(in, fmi2Warning, "logStatusWarning", "fmi2DoStep: input '%s' = %.17g lies "
                    "outside its range [%.6g, %.6g] at t = %.17g s; step rejected, state "
                    "unchanged", name, ((const double *)in->table[REAL].data)[i], in->low[i],
                    in->high[i], t);
        return fmi2Discard;
    }
    /* the step: slave.advance(t, h) works on the tables in place; False rejects it, and so
     * does a value in the Real table outside its range, NaN included (also a numpy
     * floating-point warning that the host turned into an error); a rejected step leaves every
     * table entry as before it and slave.discard_step() undoes the rest */
    reals = (double *)in->table[REAL].data;
    n = in->table[REAL].n;
    memcpy(in->before, reals, n * sizeof(double));
    tt = PyFloat_FromDouble(t);
    hh = PyFloat_FromDouble(h);
    r = tt != NULL && hh != NULL ? PyObject_CallFunctionObjArgs(in->advance, tt, hh, NULL) : NULL;
    Py_XDECREF(tt);
    Py_XDECREF(hh);
    if (r == NULL && (PyErr_ExceptionMatches(PyExc_ArithmeticError)
                      || PyErr_ExceptionMatches(PyExc_RuntimeWarning))) {
        PyErr_Clear(); /* the step did not complete: as non-finite values */
        Py_INCREF(Py_False);
        r = Py_False;
        overflow = 1;
    }
    if (r == NULL) {
        status = log_exception(in, "fmi2DoStep");
    } else {
        int accepted = r != Py_False;
        size_t i = 0;
        Py_DECREF(r);
        while (accepted && i < n && reals[i] >= in->low[i] && reals[i] <= in->high[i]) i++;
        status = accepted && i == n ? fmi2OK : fmi2Discard;
        if (status == fmi2Discard) {
            char name[256] = "";
            if (accepted) variable_name(in, REAL, i, name, sizeof name);
            log_message(in, fmi2Warning, "logStatusWarning", "fmi2DoStep: the step from t = "
                        "%.17g s with h = %.17g s %s%s%s; state unchanged", t, h,
                        overflow ? "overflowed" : accepted ? "left the range of '"
                                                           : "was rejected by the model",
                        name, accepted ? "'" : "");
        }
    }
    if (status != fmi2OK) {
        PyObject *undone;
        memcpy(reals, in->before, n * sizeof(double));
        undone = PyObject_CallFunctionObjArgs(in->discard, NULL);
        if (undone == NULL) status = log_exception(in, "fmi2DoStep (discard_step)");
        Py_XDECREF(undone);
    }
    if (PyList_Size(in->log) > 0) drain_log(in);
    PyGILState_Release(g);
    if (status == fmi2OK) { /* input derivatives hold for one step */
        in->time = t + h;
        memset(in->derivative, 0, n * sizeof(double));
    }
    return (fmi2Status)status;
}

EXPORT fmi2Status gyrofmu_fmi2CancelStep(fmi2Component c) {
    Instance *in = checked(c);
    if (in == NULL) return fmi2Error;
    log_message(in, fmi2Error, "logStatusError", "fmi2CancelStep: steps are never pending");
    return fmi2Error;
}

/* ------------------------------------------------------------------ FMU state */
static State *new_state(const Instance *in, const void *data, size_t size) {
    State *s = in->cb.allocateMemory != NULL
                   ? (State *)in->cb.allocateMemory(1, sizeof(State) + size)
                   : (State *)calloc(1, sizeof(State) + size);
    if (s == NULL) return NULL;
    s->magic = STATE_MAGIC;
    s->size = size;
    memcpy(s->data, data, size);
    return s;
}

static void release_state(const Instance *in, State *s) {
    s->magic = 0;
    if (in->cb.freeMemory != NULL) in->cb.freeMemory(s);
    else free(s);
}

static State *checked_state(const Instance *in, fmi2FMUstate s, const char *where) {
    State *state = (State *)s;
    if (state == NULL || state->magic != STATE_MAGIC) {
        log_message(in, fmi2Error, "logStatusError", "%s: not an FMU state of this FMU", where);
        return NULL;
    }
    return state;
}

EXPORT fmi2Status gyrofmu_fmi2GetFMUstate(fmi2Component c, fmi2FMUstate *FMUstate) {
    Instance *in = checked(c);
    PyGILState_STATE g;
    PyObject *blob;
    State *s = NULL;
    char *data;
    Py_ssize_t size;
    if (in == NULL || FMUstate == NULL) return fmi2Error;
    g = PyGILState_Ensure();
    blob = call_slave(in, "_fmi_get_state", "fmi2GetFMUstate", "(id)", (int)in->mode, in->time);
    if (blob != NULL && PyBytes_AsStringAndSize(blob, &data, &size) == 0)
        s = new_state(in, data, (size_t)size);
    else if (blob != NULL)
        log_exception(in, "fmi2GetFMUstate");
    Py_XDECREF(blob);
    PyGILState_Release(g);
    if (s == NULL) return fmi2Error;
    if (*FMUstate != NULL && ((State *)*FMUstate)->magic == STATE_MAGIC)
        release_state(in, (State *)*FMUstate); /* overwrite the given state */
    *FMUstate = s;
    return fmi2OK;
}

EXPORT fmi2Status gyrofmu_fmi2SetFMUstate(fmi2Component c, fmi2FMUstate FMUstate) {
    Instance *in = checked(c);
    PyGILState_STATE g;
    PyObject *view, *r = NULL;
    State *s;
    int mode = 0;
    double time = 0.0;
    if (in == NULL) return fmi2Error;
    s = checked_state(in, FMUstate, "fmi2SetFMUstate");
    if (s == NULL) return fmi2Error;
    g = PyGILState_Ensure();
    view = PyMemoryView_FromMemory((char *)s->data, (Py_ssize_t)s->size, PyBUF_READ);
    if (view != NULL) r = call_slave(in, "_fmi_set_state", "fmi2SetFMUstate", "(Oid)", view,
                                      (int)in->mode, in->time);
    else log_exception(in, "fmi2SetFMUstate");
    Py_XDECREF(view);
    if (r != NULL && !PyArg_ParseTuple(r, "id", &mode, &time)) {
        log_exception(in, "fmi2SetFMUstate");
        Py_CLEAR(r);
    }
    Py_XDECREF(r);
    PyGILState_Release(g);
    if (r == NULL) return fmi2Error;
    in->mode = (Mode)mode;
    in->time = time;
    refresh_bad_inputs(in);
    return fmi2OK;
}

EXPORT fmi2Status gyrofmu_fmi2FreeFMUstate(fmi2Component c, fmi2FMUstate *FMUstate) {
    Instance *in = checked(c);
    State *s;
    if (in == NULL || FMUstate == NULL) return fmi2Error;
    if (*FMUstate == NULL) return fmi2OK;
    s = checked_state(in, *FMUstate, "fmi2FreeFMUstate");
    if (s == NULL) return fmi2Error;
    release_state(in, s);
    *FMUstate = NULL;
    return fmi2OK;
}

EXPORT fmi2Status gyrofmu_fmi2SerializedFMUstateSize(fmi2Component c, fmi2FMUstate FMUstate, size_t *size) {
    Instance *in = checked(c);
    State *s;
    if (in == NULL || size == NULL) return fmi2Error;
    s = checked_state(in, FMUstate, "fmi2SerializedFMUstateSize");
    if (s == NULL) return fmi2Error;
    *size = s->size;
    return fmi2OK;
}

EXPORT fmi2Status gyrofmu_fmi2SerializeFMUstate(fmi2Component c, fmi2FMUstate FMUstate, fmi2Byte bytes[],
                                 size_t size) {
    Instance *in = checked(c);
    State *s;
    if (in == NULL) return fmi2Error;
    s = checked_state(in, FMUstate, "fmi2SerializeFMUstate");
    if (s == NULL) return fmi2Error;
    if (size < s->size) {
        log_message(in, fmi2Error, "logStatusError", "fmi2SerializeFMUstate: %zu bytes given, "
                    "%zu needed", size, s->size);
        return fmi2Error;
    }
    memcpy(bytes, s->data, s->size);
    return fmi2OK;
}

EXPORT fmi2Status gyrofmu_fmi2DeSerializeFMUstate(fmi2Component c, const fmi2Byte bytes[], size_t size,
                                   fmi2FMUstate *FMUstate) {
    Instance *in = checked(c);
    State *s;
    if (in == NULL || FMUstate == NULL || (bytes == NULL && size > 0)) return fmi2Error;
    s = new_state(in, bytes, size); /* validated by fmi2SetFMUstate */
    if (s == NULL) return fmi2Error;
    *FMUstate = s;
    return fmi2OK;
}

/* ------------------------------------------------------------------ not supported */
static fmi2Status unsupported(fmi2Component c, const char *what) {
    Instance *in = checked(c);
    if (in != NULL)
        log_message(in, fmi2Error, "logStatusError", "%s is not supported by this FMU", what);
    return fmi2Error;
}

EXPORT fmi2Status gyrofmu_fmi2GetDirectionalDerivative(fmi2Component c, const fmi2ValueReference u[], size_t nu,
                                        const fmi2ValueReference z[], size_t nz,
                                        const fmi2Real dv[], fmi2Real dz[]) {
    (void)u, (void)nu, (void)z, (void)nz, (void)dv, (void)dz;
    return unsupported(c, "fmi2GetDirectionalDerivative");
}

/* The first time derivatives of Real inputs at the current communication point, used by the
 * next fmi2DoStep only (an accepted step clears them; a rejected one keeps them). */
EXPORT fmi2Status gyrofmu_fmi2SetRealInputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t n,
                                       const fmi2Integer order[], const fmi2Real value[]) {
    Instance *in = checked(c);
    size_t k, i;
    if (in == NULL) return fmi2Error;
    if (in->mode != INITIALIZATION && in->mode != STEP) {
        log_message(in, fmi2Error, "logStatusError", "fmi2SetRealInputDerivatives called in %s "
                    "mode", MODE_NAME[in->mode]);
        return fmi2Error;
    }
    for (k = 0; k < n; k++) { /* check all first: a rejected call changes nothing */
        char name[256];
        const char *why = NULL;
        i = lookup(in, REAL, vr[k]);
        if (i == (size_t)-1) {
            log_message(in, fmi2Error, "logStatusError", "fmi2SetRealInputDerivatives: no Real "
                        "variable has value reference %u", (unsigned)vr[k]);
            return fmi2Error;
        }
        if (!(in->table[REAL].access[i] & ACCESS_DERIVATIVE)) why = "is not an input that "
            "takes derivatives";
        else if (order[k] != 1) why = "takes first derivatives only (order 1)";
        else if (!isfinite(value[k])) why = "needs a finite derivative";
        if (why != NULL) {
            PyGILState_STATE g = PyGILState_Ensure();
            variable_name(in, REAL, i, name, sizeof name);
            PyGILState_Release(g);
            log_message(in, fmi2Error, "logStatusError", "fmi2SetRealInputDerivatives: '%s' %s "
                        "(order %d, value %.17g)", name, why, (int)order[k], value[k]);
            return fmi2Error;
        }
    }
    for (k = 0; k < n; k++) in->derivative[lookup(in, REAL, vr[k])] = value[k];
    return fmi2OK;
}

EXPORT fmi2Status gyrofmu_fmi2GetRealOutputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t n,
                                        const fmi2Integer order[], fmi2Real value[]) {
    (void)vr, (void)n, (void)order, (void)value;
    return unsupported(c, "fmi2GetRealOutputDerivatives");
}

EXPORT fmi2Status gyrofmu_fmi2GetStatus(fmi2Component c, const fmi2StatusKind s, fmi2Status *value) {
    (void)s, (void)value;
    return unsupported(c, "fmi2GetStatus (no asynchronous steps)");
}

EXPORT fmi2Status gyrofmu_fmi2GetRealStatus(fmi2Component c, const fmi2StatusKind s, fmi2Real *value) {
    Instance *in = checked(c);
    if (in == NULL || value == NULL) return fmi2Error;
    if (s != fmi2LastSuccessfulTime) return unsupported(c, "fmi2GetRealStatus of this kind");
    *value = in->time;
    return fmi2OK;
}

EXPORT fmi2Status gyrofmu_fmi2GetIntegerStatus(fmi2Component c, const fmi2StatusKind s, fmi2Integer *value) {
    (void)s, (void)value;
    return unsupported(c, "fmi2GetIntegerStatus");
}

EXPORT fmi2Status gyrofmu_fmi2GetBooleanStatus(fmi2Component c, const fmi2StatusKind s, fmi2Boolean *value) {
    Instance *in = checked(c);
    if (in == NULL || value == NULL) return fmi2Error;
    if (s != fmi2Terminated) return unsupported(c, "fmi2GetBooleanStatus of this kind");
    *value = fmi2False; /* the slave never asks to terminate the simulation */
    return fmi2OK;
}

EXPORT fmi2Status gyrofmu_fmi2GetStringStatus(fmi2Component c, const fmi2StatusKind s, fmi2String *value) {
    (void)s, (void)value;
    return unsupported(c, "fmi2GetStringStatus");
}
