/* Starting the Python interpreter in a C host: part of gyrofmu_python.so, called by the bridge
 * (fmi2_bridge.c) when the process has no initialised interpreter. Unlike the bridge, this file
 * is compiled against the full C API of the Python that builds the FMU: the configuration
 * structures (PyPreConfig, PyConfig, PyStatus) are not part of the stable ABI.
 *
 * - A Python that cannot start must not end the host. Py_InitializeEx exits the process on any
 *   error ("Fatal Python error: init_fs_encoding" for a home without a standard library), so the
 *   interpreter is started with Py_InitializeFromConfig and its PyStatus becomes the message of
 *   a failed fmi2Instantiate; Py_ExitStatusException is never called.
 * - The likely mistakes are caught before Python is touched: a home that is not a directory, or
 *   that holds no standard library of the runtime's version. Such a failure leaves the process
 *   as it was, and a later fmi2Instantiate (with a corrected configuration) starts Python.
 * - Once Py_InitializeFromConfig has created the interpreter and then failed, CPython can
 *   neither finish nor undo that start: a second Py_InitializeFromConfig fails as well.
 *   Every later start is refused with a message, without calling into Python. The state is read
 *   from Python itself (an interpreter exists, yet Python is not initialised), so the refusal
 *   holds for every FMU of the process and after this library has been unloaded and reloaded.
 * - Isolated configuration: the runtime configuration alone decides which Python runs. The
 *   host's PYTHON* variables, the user site directory, the host's locale, signal handlers and C
 *   stdio are left alone (the configuration's site directories are added by the bridge).
 * - UTF-8 mode: a path is bytes, and a host started with an empty environment runs in the C
 *   locale, whose encoding (ASCII) cannot represent a folder such as "gyrö_ü"; in UTF-8 mode the
 *   file system encoding is UTF-8 whatever the locale.
 * - A runtime of another minor version than the build's (a configuration naming another
 *   Python): the structures compiled here do not fit it, so it is started with the legacy calls,
 *   after the same checks, in UTF-8 and isolated mode set through the global flags. An error
 *   Python finds past those checks then ends the process, as Python does with those calls.
 *   The legacy functions are looked up at run time, so that the bridge still loads into a Python
 *   (a Python host) that no longer has them.
 */
#define _GNU_SOURCE
#define PY_SSIZE_T_CLEAN
#include <Python.h>

#include <dlfcn.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <wchar.h>

#include "python_start.h"

/* the message of the start that failed in this process ("" if none, or if it failed in another
 * FMU's library) */
static char first_failure[2 * GYROFMU_PATH_MAX];

static int is_directory(const char *path) {
    struct stat st;
    return stat(path, &st) == 0 && S_ISDIR(st.st_mode);
}

static int is_file(const char *path) {
    struct stat st;
    return stat(path, &st) == 0 && S_ISREG(st.st_mode);
}

/* Checks that the home (prefix, or prefix:exec_prefix) holds the standard library of Python
 * major.minor where Python looks for it: its landmark os.py (or os.pyc) in
 * <prefix>/lib/pythonX.Y, lib64 on distributions whose platlibdir that is, or the zipped
 * <prefix>/lib/pythonXY.zip. 0 if it does (or no home is set), else -1 and a message. */
static int check_home(const gyrofmu_config *cfg, int major, int minor, char *err,
                      size_t errlen) {
    static const char *const libdirs[] = {"lib", "lib64"};
    static const char *const landmarks[] = {"os.py", "os.pyc"};
    char prefix[GYROFMU_PATH_MAX], path[GYROFMU_PATH_MAX + 64];
    char *colon;
    size_t i, j;
    if (cfg->home[0] == '\0') return 0; /* Python finds its prefix from the executable */
    gyrofmu_copy(prefix, cfg->home, sizeof prefix);
    colon = strchr(prefix, ':');
    if (colon != NULL) *colon = '\0';
    if (!is_directory(prefix)) {
        snprintf(err, errlen, "the Python home %s (named in %s) is not a directory; set %s to a "
                 "configuration naming an installed Python", prefix, cfg->source,
                 GYROFMU_CONFIG_ENV);
        return -1;
    }
    for (i = 0; i < sizeof libdirs / sizeof libdirs[0]; i++) {
        for (j = 0; j < sizeof landmarks / sizeof landmarks[0]; j++) {
            snprintf(path, sizeof path, "%s/%s/python%d.%d/%s", prefix, libdirs[i], major, minor,
                     landmarks[j]);
            if (is_file(path)) return 0;
        }
        snprintf(path, sizeof path, "%s/%s/python%d%d.zip", prefix, libdirs[i], major, minor);
        if (is_file(path)) return 0;
    }
    snprintf(err, errlen, "the Python home %s (named in %s) holds no standard library of Python "
             "%d.%d (no %s/lib/python%d.%d/os.py); set %s to a configuration naming an installed "
             "Python", prefix, cfg->source, major, minor, prefix, major, minor,
             GYROFMU_CONFIG_ENV);
    return -1;
}

/* Whether a start of Python failed part way in this process: an interpreter exists, yet Python
 * is not initialised (the caller has checked that). */
static int start_failed_before(void) { return PyInterpreterState_Head() != NULL; }

/* The exception a failed start left pending on this thread (the one Python's own fatal error
 * report would print) as " (Type: message)", else "". Python is not run again, so the
 * exception is put back as it was. */
static void pending_exception(char *out, size_t cap) {
    PyObject *type, *value, *trace, *text;
    const char *message;
    out[0] = '\0';
    if (PyGILState_GetThisThreadState() == NULL || PyErr_Occurred() == NULL) return;
    PyErr_Fetch(&type, &value, &trace);
    text = value != NULL ? PyObject_Str(value) : NULL;
    message = text != NULL ? PyUnicode_AsUTF8(text) : NULL;
    if (message != NULL && PyType_Check(type))
        snprintf(out, cap, " (%s: %s)", ((PyTypeObject *)type)->tp_name, message);
    PyErr_Clear();
    Py_XDECREF(text);
    PyErr_Restore(type, value, trace);
}

/* The start through the configuration API, for the version this file was compiled for. */
static int start_configured(const gyrofmu_config *cfg, char *err, size_t errlen) {
    PyPreConfig preconfig;
    PyConfig config;
    PyStatus status;
    char why[1024] = "", home[GYROFMU_PATH_MAX + 16] = "";
    size_t n;
    PyPreConfig_InitIsolatedConfig(&preconfig);
    preconfig.utf8_mode = 1;
    status = Py_PreInitialize(&preconfig);
    if (!PyStatus_Exception(status)) {
        PyConfig_InitIsolatedConfig(&config);
        config.install_signal_handlers = 0; /* the host keeps its own */
        /* decoded as UTF-8 now that the UTF-8 mode is on (a path, whatever the locale) */
        if (cfg->home[0] != '\0')
            status = PyConfig_SetBytesString(&config, &config.home, cfg->home);
        if (!PyStatus_Exception(status) && cfg->executable[0] != '\0')
            status = PyConfig_SetBytesString(&config, &config.program_name, cfg->executable);
        if (!PyStatus_Exception(status)) status = Py_InitializeFromConfig(&config);
        PyConfig_Clear(&config);
    }
    if (!PyStatus_Exception(status)) return 0;
    if (start_failed_before()) pending_exception(why, sizeof why);
    if (cfg->home[0] != '\0') snprintf(home, sizeof home, " (home %s)", cfg->home);
    if (PyStatus_IsExit(status))
        snprintf(err, errlen, "the Python runtime named in %s%s did not start: it asked to exit "
                 "with status %d", cfg->source, home, status.exitcode);
    else
        snprintf(err, errlen, "the Python runtime named in %s%s did not start: %s%s%s%s",
                 cfg->source, home, status.func != NULL ? status.func : "",
                 status.func != NULL ? ": " : "",
                 status.err_msg != NULL ? status.err_msg : "unknown error", why);
    if (start_failed_before()) {
        gyrofmu_copy(first_failure, err, sizeof first_failure);
        n = strlen(err);
        if (n < errlen)
            snprintf(err + n, errlen - n, "; Python cannot be started again in this process "
                     "(restart the host)");
    }
    return -1;
}

/* s (UTF-8) as a wide string, decoded the way Python does in UTF-8 mode (an invalid byte b
 * becomes U+DC00 + b, the surrogateescape handler); mbstowcs would depend on the host's locale.
 * NULL if out of memory. */
static wchar_t *utf8_to_wide(const char *s) {
    const unsigned char *u = (const unsigned char *)s;
    size_t n = strlen(s), i = 0, k = 0, len, j;
    wchar_t *w = (wchar_t *)calloc(n + 1, sizeof(wchar_t));
    unsigned long cp;
    if (w == NULL) return NULL;
    while (i < n) {
        len = u[i] < 0x80 ? 1 : (u[i] & 0xE0) == 0xC0 ? 2 : (u[i] & 0xF0) == 0xE0 ? 3
            : (u[i] & 0xF8) == 0xF0 ? 4 : 0;
        cp = len == 1 ? u[i] : len == 2 ? u[i] & 0x1Fu : len == 3 ? u[i] & 0x0Fu : u[i] & 0x07u;
        for (j = 1; j < len && i + j < n && (u[i + j] & 0xC0) == 0x80; j++)
            cp = (cp << 6) | (u[i + j] & 0x3Fu);
        if (len == 0 || j < len || (len == 2 && cp < 0x80) || (len == 3 && cp < 0x800)
            || (len == 4 && (cp < 0x10000 || cp > 0x10FFFF)) || (cp >= 0xD800 && cp <= 0xDFFF)) {
            w[k++] = (wchar_t)(0xDC00 + u[i]); /* overlong, truncated or not a character */
            i++;
        } else {
            w[k++] = (wchar_t)cp;
            i += len;
        }
    }
    return w;
}

typedef void set_wide_string(const wchar_t *);
typedef void initialize_ex(int);

static void set_flag(const char *name) {
    int *flag = (int *)dlsym(RTLD_DEFAULT, name);
    if (flag != NULL) *flag = 1;
}

/* The start through the legacy calls, for a runtime of another minor version. */
static int start_legacy(const gyrofmu_config *cfg, int major, int minor, char *err,
                        size_t errlen) {
    /* the documented contract of these calls: both strings stay valid while the process runs */
    static wchar_t *home = NULL, *program = NULL;
    set_wide_string *set_home = (set_wide_string *)dlsym(RTLD_DEFAULT, "Py_SetPythonHome");
    set_wide_string *set_program = (set_wide_string *)dlsym(RTLD_DEFAULT, "Py_SetProgramName");
    initialize_ex *initialize = (initialize_ex *)dlsym(RTLD_DEFAULT, "Py_InitializeEx");
    if (set_home == NULL || set_program == NULL || initialize == NULL) {
        snprintf(err, errlen, "this FMU was built with Python %d.%d and cannot start Python "
                 "%d.%d (named in %s) in a C host: build it with that Python",
                 PY_MAJOR_VERSION, PY_MINOR_VERSION, major, minor, cfg->source);
        return -1;
    }
    set_flag("Py_UTF8Mode");
    set_flag("Py_IsolatedFlag");
    if (cfg->home[0] != '\0') home = utf8_to_wide(cfg->home);
    if (cfg->executable[0] != '\0') program = utf8_to_wide(cfg->executable);
    if (home != NULL) set_home(home);
    if (program != NULL) set_program(program);
    initialize(0); /* no signal handlers: the host keeps its own */
    if (!Py_IsInitialized()) {
        snprintf(err, errlen, "the Python runtime named in %s did not start", cfg->source);
        return -1;
    }
    return 0;
}

int gyrofmu_start_python(const gyrofmu_config *cfg, char *err, size_t errlen) {
    const unsigned long *runtime_version = (const unsigned long *)dlsym(RTLD_DEFAULT,
                                                                        "Py_Version");
    int major, minor;
    if (start_failed_before()) {
        if (first_failure[0] != '\0')
            snprintf(err, errlen, "Python cannot be started again in this process (restart the "
                     "host): its start failed before: %s", first_failure);
        else
            snprintf(err, errlen, "Python cannot be started again in this process (restart the "
                     "host): its start failed before, for another FMU or the host");
        return -1;
    }
    if (runtime_version == NULL) {
        snprintf(err, errlen, "the Python runtime named in %s (%s) is older than 3.11, which "
                 "this FMU needs", cfg->source, cfg->libpython);
        return -1;
    }
    major = (int)((*runtime_version >> 24) & 0xff);
    minor = (int)((*runtime_version >> 16) & 0xff);
    if (check_home(cfg, major, minor, err, errlen) != 0) return -1;
    if (major == PY_MAJOR_VERSION && minor == PY_MINOR_VERSION)
        return start_configured(cfg, err, errlen);
    return start_legacy(cfg, major, minor, err, errlen);
}
