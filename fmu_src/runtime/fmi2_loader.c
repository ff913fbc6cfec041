/* The FMI 2.0 co-simulation binary of every FMU of this project:
 * binaries/linux64/<modelIdentifier>.so.
 *
 * This library references no Python symbol, so any host can load it. At the first
 * fmi2Instantiate it makes sure a Python runtime is in the process: in a Python host (or a C
 * host that embeds Python) the running interpreter's symbols are already there; otherwise it
 * loads the libpython recorded at build time (resources/gyrofmu_python.cfg, or the file named
 * by GYRO_FMU_PYTHON_CONFIG) with RTLD_GLOBAL. Then it loads the bridge beside it
 * (gyrofmu_python.so, which starts the interpreter if needed and calls the Python slave) and
 * forwards every FMI call to it. libpython is never unloaded and the interpreter never
 * finalised, so hosts exit cleanly; the bridge is unloaded with this library when no instance
 * is left.
 *
 * A configuration that cannot be read, or a libpython that cannot be loaded, fails
 * fmi2Instantiate with a message through the host's logger and changes nothing in the process,
 * so a later fmi2Instantiate tries again (as it does after the failures that the bridge finds
 * before it starts the interpreter; python_start.c tells when it cannot).
 */
#define _GNU_SOURCE
#include <dlfcn.h>
#include <pthread.h>
#include <stdarg.h>
#include <stdio.h>
#include <string.h>

#include "fmi2Functions.h"
#include "runtime_config.h"

#define BRIDGE_FILE "gyrofmu_python.so"

/* the bridge's entry points: the FMI 2.0 functions with the prefix gyrofmu_ */
#define GYROFMU_FUNCTIONS(X)                                                                     \
    X(fmi2SetDebugLogging) X(fmi2Instantiate) X(fmi2FreeInstance) X(fmi2SetupExperiment)          \
    X(fmi2EnterInitializationMode) X(fmi2ExitInitializationMode) X(fmi2Terminate) X(fmi2Reset)    \
    X(fmi2GetReal) X(fmi2GetInteger) X(fmi2GetBoolean) X(fmi2GetString) X(fmi2SetReal)            \
    X(fmi2SetInteger) X(fmi2SetBoolean) X(fmi2SetString) X(fmi2GetFMUstate) X(fmi2SetFMUstate)    \
    X(fmi2FreeFMUstate) X(fmi2SerializedFMUstateSize) X(fmi2SerializeFMUstate)                    \
    X(fmi2DeSerializeFMUstate) X(fmi2GetDirectionalDerivative) X(fmi2SetRealInputDerivatives)     \
    X(fmi2GetRealOutputDerivatives) X(fmi2DoStep) X(fmi2CancelStep) X(fmi2GetStatus)              \
    X(fmi2GetRealStatus) X(fmi2GetIntegerStatus) X(fmi2GetBooleanStatus) X(fmi2GetStringStatus)

static struct {
#define MEMBER(name) name##TYPE *name;
    GYROFMU_FUNCTIONS(MEMBER)
#undef MEMBER
} bridge;

static void *bridge_handle = NULL;
static int live_instances = 0;
static pthread_mutex_t lock = PTHREAD_MUTEX_INITIALIZER;

static void own_directory(char *out, size_t cap) {
    Dl_info info;
    char *slash;
    if (dladdr((void *)&own_directory, &info) == 0 || info.dli_fname == NULL) {
        gyrofmu_copy(out, ".", cap);
        return;
    }
    gyrofmu_copy(out, info.dli_fname, cap);
    slash = strrchr(out, '/');
    if (slash != NULL) *slash = '\0';
    else gyrofmu_copy(out, ".", cap);
}

/* Makes the Python symbols available and loads the bridge; 0 on success, else a message. */
static int load_bridge(fmi2String resource_uri, char *err, size_t errlen) {
    char dir[GYROFMU_PATH_MAX], resources[GYROFMU_PATH_MAX], path[GYROFMU_PATH_MAX + 32];
    void *handle;
    if (bridge_handle != NULL) return 0;
    own_directory(dir, sizeof dir);
    if (dlsym(RTLD_DEFAULT, "Py_IsInitialized") == NULL) { /* a host without Python */
        static gyrofmu_config cfg;
        gyrofmu_resources_dir(resource_uri, dir, resources, sizeof resources);
        if (gyrofmu_read_config(resources, &cfg, err, errlen) != 0) return -1;
        if (dlopen(cfg.libpython, RTLD_NOW | RTLD_GLOBAL) == NULL) {
            snprintf(err, errlen, "cannot load the Python runtime %s (named in %s): %s; set %s "
                     "to a configuration naming an installed libpython", cfg.libpython,
                     cfg.source, dlerror(), GYROFMU_CONFIG_ENV);
            return -1;
        }
    }
    snprintf(path, sizeof path, "%s/%s", dir, BRIDGE_FILE);
    handle = dlopen(path, RTLD_NOW | RTLD_LOCAL);
    if (handle == NULL) {
        snprintf(err, errlen, "cannot load %s: %s", path, dlerror());
        return -1;
    }
#define RESOLVE(name)                                                                            \
    bridge.name = (name##TYPE *)dlsym(handle, "gyrofmu_" #name);                                 \
    if (bridge.name == NULL) {                                                                   \
        snprintf(err, errlen, "%s lacks gyrofmu_" #name, path);                                  \
        dlclose(handle);                                                                         \
        return -1;                                                                               \
    }
    GYROFMU_FUNCTIONS(RESOLVE)
#undef RESOLVE
    bridge_handle = handle;
    return 0;
}

__attribute__((destructor)) static void unload_bridge(void) {
    if (bridge_handle != NULL && live_instances == 0) dlclose(bridge_handle);
}

/* ------------------------------------------------------------------ FMI 2.0 entry points */
const char *fmi2GetTypesPlatform(void) { return fmi2TypesPlatform; }

const char *fmi2GetVersion(void) { return fmi2Version; }

fmi2Component fmi2Instantiate(fmi2String instanceName, fmi2Type fmuType, fmi2String fmuGUID,
                              fmi2String fmuResourceLocation,
                              const fmi2CallbackFunctions *functions, fmi2Boolean visible,
                              fmi2Boolean loggingOn) {
    char err[2 * GYROFMU_PATH_MAX];
    fmi2Component c;
    pthread_mutex_lock(&lock);
    if (load_bridge(fmuResourceLocation, err, sizeof err) != 0) {
        pthread_mutex_unlock(&lock);
        if (functions != NULL && functions->logger != NULL)
            functions->logger(functions->componentEnvironment, instanceName, fmi2Error,
                              "logError", "%s", err);
        return NULL;
    }
    pthread_mutex_unlock(&lock);
    c = bridge.fmi2Instantiate(instanceName, fmuType, fmuGUID, fmuResourceLocation, functions,
                               visible, loggingOn);
    if (c != NULL) {
        pthread_mutex_lock(&lock);
        live_instances++;
        pthread_mutex_unlock(&lock);
    }
    return c;
}

void fmi2FreeInstance(fmi2Component c) {
    if (c == NULL || bridge_handle == NULL) return;
    bridge.fmi2FreeInstance(c);
    pthread_mutex_lock(&lock);
    live_instances--;
    pthread_mutex_unlock(&lock);
}

/* every other function: forwarded (an instance exists, so the bridge is loaded) */
#define FORWARD(name, params, args)                                                              \
    fmi2Status name params {                                                                     \
        if (c == NULL || bridge_handle == NULL) return fmi2Error;                                \
        return bridge.name args;                                                                 \
    }

FORWARD(fmi2SetDebugLogging, (fmi2Component c, fmi2Boolean on, size_t n, const fmi2String cat[]),
        (c, on, n, cat))
FORWARD(fmi2SetupExperiment, (fmi2Component c, fmi2Boolean tolDef, fmi2Real tol, fmi2Real start,
                              fmi2Boolean stopDef, fmi2Real stop),
        (c, tolDef, tol, start, stopDef, stop))
FORWARD(fmi2EnterInitializationMode, (fmi2Component c), (c))
FORWARD(fmi2ExitInitializationMode, (fmi2Component c), (c))
FORWARD(fmi2Terminate, (fmi2Component c), (c))
FORWARD(fmi2Reset, (fmi2Component c), (c))
FORWARD(fmi2GetReal, (fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2Real v[]),
        (c, vr, n, v))
FORWARD(fmi2GetInteger,
        (fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2Integer v[]),
        (c, vr, n, v))
FORWARD(fmi2GetBoolean,
        (fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2Boolean v[]),
        (c, vr, n, v))
FORWARD(fmi2GetString, (fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2String v[]),
        (c, vr, n, v))
FORWARD(fmi2SetReal,
        (fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2Real v[]),
        (c, vr, n, v))
FORWARD(fmi2SetInteger,
        (fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2Integer v[]),
        (c, vr, n, v))
FORWARD(fmi2SetBoolean,
        (fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2Boolean v[]),
        (c, vr, n, v))
FORWARD(fmi2SetString,
        (fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2String v[]),
        (c, vr, n, v))
FORWARD(fmi2GetFMUstate, (fmi2Component c, fmi2FMUstate *s), (c, s))
FORWARD(fmi2SetFMUstate, (fmi2Component c, fmi2FMUstate s), (c, s))
FORWARD(fmi2FreeFMUstate, (fmi2Component c, fmi2FMUstate *s), (c, s))
FORWARD(fmi2SerializedFMUstateSize, (fmi2Component c, fmi2FMUstate s, size_t *size), (c, s, size))
FORWARD(fmi2SerializeFMUstate, (fmi2Component c, fmi2FMUstate s, fmi2Byte b[], size_t size),
        (c, s, b, size))
FORWARD(fmi2DeSerializeFMUstate,
        (fmi2Component c, const fmi2Byte b[], size_t size, fmi2FMUstate *s), (c, b, size, s))
FORWARD(fmi2GetDirectionalDerivative,
        (fmi2Component c, const fmi2ValueReference u[], size_t nu, const fmi2ValueReference z[],
         size_t nz, const fmi2Real dv[], fmi2Real dz[]),
        (c, u, nu, z, nz, dv, dz))
FORWARD(fmi2SetRealInputDerivatives,
        (fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2Integer order[],
         const fmi2Real v[]),
        (c, vr, n, order, v))
FORWARD(fmi2GetRealOutputDerivatives,
        (fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2Integer order[],
         fmi2Real v[]),
        (c, vr, n, order, v))
FORWARD(fmi2DoStep, (fmi2Component c, fmi2Real t, fmi2Real h, fmi2Boolean noPrior),
        (c, t, h, noPrior))
FORWARD(fmi2CancelStep, (fmi2Component c), (c))
FORWARD(fmi2GetStatus, (fmi2Component c, const fmi2StatusKind s, fmi2Status *v), (c, s, v))
FORWARD(fmi2GetRealStatus, (fmi2Component c, const fmi2StatusKind s, fmi2Real *v), (c, s, v))
FORWARD(fmi2GetIntegerStatus, (fmi2Component c, const fmi2StatusKind s, fmi2Integer *v), (c, s, v))
FORWARD(fmi2GetBooleanStatus, (fmi2Component c, const fmi2StatusKind s, fmi2Boolean *v), (c, s, v))
FORWARD(fmi2GetStringStatus, (fmi2Component c, const fmi2StatusKind s, fmi2String *v), (c, s, v))
