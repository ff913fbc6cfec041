/* The FMI 2.0 co-simulation binary of every FMU of this project:
 * binaries/linux64/<modelIdentifier>.so.
 *
 * This library references no Python symbol, so any host can load it. At the first
 * fmi2Instantiate it makes sure a Python runtime is in the process: in a Python host (or a C
 * host that embeds Python) the running interpreter is used; otherwise it chooses a Python,
 * loads that Python's libpython with RTLD_GLOBAL and hands the choice to the bridge beside it
 * (gyrofmu_python.so, which starts the interpreter if needed and calls the Python slave); every
 * FMI call is forwarded to the bridge. libpython is never unloaded and the interpreter never
 * finalised, so hosts exit cleanly; the bridge is unloaded with this library when no instance
 * is left.
 *
 * The Python of a C host, the first that fits of
 *   1. GYRO_FMU_PYTHON: the path of a python executable (or a name looked up on PATH),
 *   2. GYRO_FMU_PYTHON_CONFIG: a runtime configuration file, used as it is (not probed),
 *   3. the interpreter recorded at build time (resources/gyrofmu_python.cfg), if its
 *      executable, libpython and home still exist,
 *   4. python3 on PATH.
 * An executable (1, 3, 4) is probed first, in a subprocess started without a shell
 * (posix_spawn; "python -I -X utf8 resources/gyrofmu_probe.py", the host's environment, its
 * answer read through a pipe, killed after PROBE_TIMEOUT_MS): it must be Python of the version
 * recorded in resources/gyrofmu_python.cfg (the bridge is compiled for it), with a shared
 * libpython, and import numpy and scipy. It answers the fields of a runtime configuration
 * (libpython, home, executable, site), which the bridge then starts; for 3 the recorded
 * configuration itself is used. A candidate that does not fit is skipped with a reason; when a
 * later one is used, a warning through the host's logger lists the skipped ones, and when none
 * fits, fmi2Instantiate fails with one message listing each candidate and why it was rejected.
 *
 * Each failure here (no Python fits, a libpython that cannot be loaded, a bridge that cannot be
 * loaded) fails fmi2Instantiate with a message through the host's logger and changes nothing in
 * the process, so a later fmi2Instantiate tries again (as it does after the failures that the
 * bridge finds before it starts the interpreter; python_start.c tells when it cannot).
 */
#define _GNU_SOURCE
#include <dlfcn.h>
#include <errno.h>
#include <fcntl.h>
#include <limits.h>
#include <poll.h>
#include <pthread.h>
#include <signal.h>
#include <spawn.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <sys/wait.h>
#include <time.h>
#include <unistd.h>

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

#define PROBE_FILE "gyrofmu_probe.py"
#define PROBE_TIMEOUT_MS 5000
#define PROBE_OUTPUT_MAX 65536
#define MIN_MAJOR 3
#define MIN_MINOR 11
#define REASONS_MAX 8192

extern char **environ;

typedef void use_config_fn(const gyrofmu_config *);
static use_config_fn *bridge_use_config = NULL;

/* the libpython this library loaded (its real path), "" if none */
static char loaded_libpython[PATH_MAX];

/* Appends sep (unless buf is empty) and a formatted text to buf. */
static void append_to(char *buf, size_t cap, const char *sep, const char *format, ...) {
    size_t n = strlen(buf), k = strlen(sep);
    va_list args;
    if (n > 0 && n + k < cap) {
        memcpy(buf + n, sep, k + 1);
        n += k;
    }
    if (n + 1 >= cap) return;
    va_start(args, format);
    vsnprintf(buf + n, cap - n, format, args);
    va_end(args);
}

static int is_dir(const char *path) {
    struct stat st;
    return stat(path, &st) == 0 && S_ISDIR(st.st_mode);
}

static int is_regular(const char *path) {
    struct stat st;
    return stat(path, &st) == 0 && S_ISREG(st.st_mode);
}

/* Why path is not an executable file ("" if it is). */
static const char *not_executable(const char *path) {
    struct stat st;
    if (stat(path, &st) != 0) return errno == ENOENT || errno == ENOTDIR ? "not found"
                                                                         : strerror(errno);
    if (!S_ISREG(st.st_mode)) return "not a file";
    if (access(path, X_OK) != 0) return "not executable";
    return "";
}

/* The first executable file called name in a directory of PATH, into out; 0 if found, else -1
 * and why (a name with a '/' is taken as a path). */
static int find_on_path(const char *name, char *out, size_t cap, char *why, size_t whylen) {
    const char *path = getenv("PATH"), *p, *colon;
    if (strchr(name, '/') != NULL) {
        gyrofmu_copy(out, name, cap);
        return 0;
    }
    if (path == NULL) {
        snprintf(why, whylen, "PATH not set");
        return -1;
    }
    for (p = path;; p = colon + 1) {
        size_t len;
        colon = strchr(p, ':');
        len = colon != NULL ? (size_t)(colon - p) : strlen(p);
        if (len == 0) snprintf(out, cap, "%s", name); /* an empty entry: the working directory */
        else snprintf(out, cap, "%.*s/%s", (int)len, p, name);
        if (not_executable(out)[0] == '\0') return 0;
        if (colon == NULL) break;
    }
    snprintf(why, whylen, "not found (PATH=%s)", path);
    return -1;
}

static long long now_ms(void) {
    struct timespec t;
    clock_gettime(CLOCK_MONOTONIC, &t);
    return (long long)t.tv_sec * 1000 + t.tv_nsec / 1000000;
}

/* Runs "exe -I -X utf8 script" with the host's environment and stdin from /dev/null; its
 * stdout and stderr (NUL-terminated, at most cap - 1 bytes kept) into out. Returns 0 if it ran
 * and exited with status 0, else -1 and why. */
static int run_probe(const char *exe, const char *script, char *out, size_t cap, char *why,
                     size_t whylen) {
    char *argv[] = {(char *)exe, (char *)"-I", (char *)"-X", (char *)"utf8", (char *)script,
                    NULL};
    posix_spawn_file_actions_t actions;
    long long deadline = now_ms() + PROBE_TIMEOUT_MS;
    int fds[2], rc, status = 0, timed_out = 0, waited;
    size_t n = 0;
    pid_t pid;
    out[0] = '\0';
    if (pipe2(fds, O_CLOEXEC) != 0) {
        snprintf(why, whylen, "cannot create a pipe: %s", strerror(errno));
        return -1;
    }
    posix_spawn_file_actions_init(&actions);
    posix_spawn_file_actions_addopen(&actions, 0, "/dev/null", O_RDONLY, 0);
    posix_spawn_file_actions_adddup2(&actions, fds[1], 1);
    posix_spawn_file_actions_adddup2(&actions, fds[1], 2);
    rc = posix_spawn(&pid, exe, &actions, NULL, argv, environ);
    posix_spawn_file_actions_destroy(&actions);
    close(fds[1]);
    if (rc != 0) {
        close(fds[0]);
        snprintf(why, whylen, "cannot run it: %s", strerror(rc));
        return -1;
    }
    for (;;) { /* read until end of file or the deadline; what does not fit is dropped */
        char scratch[4096];
        struct pollfd p = {fds[0], POLLIN, 0};
        long long left = deadline - now_ms();
        ssize_t got;
        if (left <= 0) {
            timed_out = 1;
            break;
        }
        rc = poll(&p, 1, (int)left);
        if (rc < 0 && errno == EINTR) continue;
        if (rc <= 0) {
            timed_out = rc == 0;
            break;
        }
        if (n + 1 < cap) got = read(fds[0], out + n, cap - 1 - n);
        else got = read(fds[0], scratch, sizeof scratch);
        if (got < 0 && errno == EINTR) continue;
        if (got <= 0) break;
        if (n + 1 < cap) n += (size_t)got;
    }
    close(fds[0]);
    out[n] = '\0';
    if (timed_out) kill(pid, SIGKILL);
    for (;;) { /* the probe's exit, within the deadline */
        waited = (int)waitpid(pid, &status, timed_out ? 0 : WNOHANG);
        if (waited < 0 && errno == EINTR) continue;
        if (waited != 0) break;
        if (now_ms() >= deadline) {
            timed_out = 1;
            kill(pid, SIGKILL);
        } else {
            struct timespec pause = {0, 10000000};
            nanosleep(&pause, NULL);
        }
    }
    if (timed_out) {
        snprintf(why, whylen, "no answer within %d s", PROBE_TIMEOUT_MS / 1000);
        return -1;
    }
    if (waited < 0) return 0; /* the host reaps its children itself: judge by the answer */
    if (WIFSIGNALED(status)) {
        snprintf(why, whylen, "the probe was killed by signal %d", WTERMSIG(status));
        return -1;
    }
    if (WEXITSTATUS(status) != 0) {
        snprintf(why, whylen, "the probe exited with status %d", WEXITSTATUS(status));
        return -1;
    }
    return 0;
}

/* Probes the python exe: 0 if it fits (cfg holds its answer), else -1 and why. want is the
 * build's "major.minor" ("" if unknown). */
static int probe_python(const char *exe, const char *script, const char *want,
                        gyrofmu_config *cfg, char *why, size_t whylen) {
    static char output[PROBE_OUTPUT_MAX];
    char missing[1024] = "", last[512] = "", *line, *next;
    const char *problem = not_executable(exe);
    int major = 0, minor = 0, ok;
    if (problem[0] != '\0') {
        snprintf(why, whylen, "%s", problem);
        return -1;
    }
    if (want[0] == '\0') {
        snprintf(why, whylen, "the build's Python version is unknown (no version line in %s)",
                 GYROFMU_CONFIG_FILE);
        return -1;
    }
    ok = run_probe(exe, script, output, sizeof output, why, whylen) == 0;
    memset(cfg, 0, sizeof *cfg);
    for (line = output; line != NULL && *line != '\0'; line = next) {
        size_t n;
        next = strchr(line, '\n');
        if (next != NULL) *next++ = '\0';
        n = strlen(line);
        while (n > 0 && line[n - 1] == '\r') line[--n] = '\0';
        if (n == 0) continue;
        gyrofmu_copy(last, line, sizeof last);
        if (strncmp(line, "missing=", 8) == 0) {
            char *detail = strchr(line + 8, ' ');
            int absent = detail != NULL && strstr(detail, "ModuleNotFoundError") != NULL;
            if (detail != NULL && absent) *detail = '\0';
            append_to(missing, sizeof missing, ", ", absent ? "%s missing" : "%s not importable%s",
                   line + 8, absent ? "" : detail != NULL ? detail : "");
        } else {
            gyrofmu_config_line(cfg, line);
        }
    }
    if (!ok) {
        size_t n = strlen(why);
        if (last[0] != '\0' && n < whylen) snprintf(why + n, whylen - n, " (%s)", last);
        return -1;
    }
    if (sscanf(cfg->version, "%d.%d", &major, &minor) != 2) {
        snprintf(why, whylen, "the probe gave no Python version%s%s", last[0] ? ": " : "", last);
        return -1;
    }
    if (major < MIN_MAJOR || (major == MIN_MAJOR && minor < MIN_MINOR)) {
        snprintf(why, whylen, "Python %s is older than %d.%d", cfg->version, MIN_MAJOR,
                 MIN_MINOR);
        return -1;
    }
    if (strcmp(cfg->version, want) != 0) {
        snprintf(why, whylen, "Python %s, but this FMU's runtime is built for Python %s",
                 cfg->version, want);
        return -1;
    }
    why[0] = '\0';
    if (cfg->libpython[0] == '\0') append_to(why, whylen, ", ", "no shared libpython");
    if (missing[0] != '\0') append_to(why, whylen, ", ", "%s", missing);
    if (why[0] != '\0') return -1;
    snprintf(cfg->source, sizeof cfg->source, "the answer of %s", exe);
    return 0;
}

/* Puts the libpython of cfg into the process (unless the host's or the one loaded before is
 * there); 0 on success, else -1 and why. */
static int load_libpython(const gyrofmu_config *cfg, char *why, size_t whylen) {
    char real[PATH_MAX];
    if (loaded_libpython[0] == '\0' && dlsym(RTLD_DEFAULT, "Py_IsInitialized") != NULL)
        return 0; /* a host that embeds Python, not started yet */
    if (realpath(cfg->libpython, real) == NULL) gyrofmu_copy(real, cfg->libpython, sizeof real);
    if (loaded_libpython[0] != '\0') {
        if (strcmp(real, loaded_libpython) == 0) return 0;
        snprintf(why, whylen, "its libpython %s is not the one already loaded (%s)",
                 cfg->libpython, loaded_libpython);
        return -1;
    }
    if (dlopen(cfg->libpython, RTLD_NOW | RTLD_GLOBAL) == NULL) {
        snprintf(why, whylen, "cannot load the Python runtime %s: %s", cfg->libpython,
                 dlerror());
        return -1;
    }
    gyrofmu_copy(loaded_libpython, real, sizeof loaded_libpython);
    return 0;
}

/* Whether the recorded interpreter is still there (its executable, libpython and home) and fits
 * (probed); then its libpython is loaded. Else why. */
static int recorded_fits(const gyrofmu_config *recorded, const char *script, const char *want,
                         gyrofmu_config *answer, char *why, size_t whylen) {
    const char *problem = "";
    if (recorded->executable[0] != '\0') problem = not_executable(recorded->executable);
    if (problem[0] != '\0') {
        snprintf(why, whylen, "%s", problem);
        return 0;
    }
    if (!is_regular(recorded->libpython)) {
        snprintf(why, whylen, "its libpython %s: not found", recorded->libpython);
        return 0;
    }
    if (recorded->home[0] != '\0' && strchr(recorded->home, ':') == NULL
        && !is_dir(recorded->home)) {
        snprintf(why, whylen, "its home %s: not found", recorded->home);
        return 0;
    }
    if (recorded->executable[0] != '\0'
        && probe_python(recorded->executable, script, want, answer, why, whylen) != 0)
        return 0;
    return load_libpython(recorded, why, whylen) == 0;
}

/* Chooses the Python of a C host and loads its libpython: 0 with cfg set (what describes the
 * choice in chosen, the candidates skipped in tried, their number in *skipped), else -1 with
 * every candidate and its reason in tried. want receives the build's Python version (16 bytes,
 * "" if not recorded). */
static int choose_python(const char *resources, const char *binary_dir, gyrofmu_config *cfg,
                         char *want, char *chosen, size_t chosen_cap, char *tried, size_t cap,
                         int *skipped) {
    static gyrofmu_config recorded;
    char recorded_path[GYROFMU_PATH_MAX], script[GYROFMU_PATH_MAX + 64];
    char exe[GYROFMU_PATH_MAX], why[2 * GYROFMU_PATH_MAX];
    const char *python = getenv(GYROFMU_PYTHON_ENV), *config = getenv(GYROFMU_CONFIG_ENV);
    int recorded_ok;
    tried[0] = '\0';
    *skipped = 0;
    gyrofmu_recorded_config_path(resources, recorded_path, sizeof recorded_path);
    recorded_ok = gyrofmu_read_config_file(recorded_path, &recorded, why, sizeof why) == 0;
    gyrofmu_copy(want, recorded.version, sizeof recorded.version);
    /* the probe ships in resources/; a resources folder given by the host may lack it */
    snprintf(script, sizeof script, "%s/%s", resources, PROBE_FILE);
    if (!is_regular(script))
        snprintf(script, sizeof script, "%s/../../resources/%s", binary_dir, PROBE_FILE);

    /* 1. GYRO_FMU_PYTHON */
    if (python == NULL || python[0] == '\0') {
        append_to(tried, cap, "; ", "%s not set", GYROFMU_PYTHON_ENV);
    } else {
        if (find_on_path(python, exe, sizeof exe, why, sizeof why) == 0
            && probe_python(exe, script, want, cfg, why, sizeof why) == 0
            && load_libpython(cfg, why, sizeof why) == 0) {
            snprintf(chosen, chosen_cap, "%s=%s", GYROFMU_PYTHON_ENV, python);
            return 0;
        }
        append_to(tried, cap, "; ", "%s=%s: %s", GYROFMU_PYTHON_ENV, python, why);
        (*skipped)++;
    }
    /* 2. GYRO_FMU_PYTHON_CONFIG, as it is */
    if (config == NULL || config[0] == '\0') {
        append_to(tried, cap, "; ", "%s not set", GYROFMU_CONFIG_ENV);
    } else {
        if (gyrofmu_read_config_file(config, cfg, why, sizeof why) == 0
            && load_libpython(cfg, why, sizeof why) == 0) {
            snprintf(chosen, chosen_cap, "%s=%s", GYROFMU_CONFIG_ENV, config);
            return 0;
        }
        append_to(tried, cap, "; ", "%s=%s: %s", GYROFMU_CONFIG_ENV, config, why);
        (*skipped)++;
    }
    /* 3. the interpreter recorded at build time, if it is still there */
    if (!recorded_ok) {
        append_to(tried, cap, "; ", "recorded Python (%s): %s", recorded_path, why);
        (*skipped)++;
    } else {
        const char *what = recorded.executable[0] != '\0' ? recorded.executable
                                                           : recorded.libpython;
        if (recorded_fits(&recorded, script, want, cfg, why, sizeof why)) {
            *cfg = recorded;
            snprintf(chosen, chosen_cap, "the recorded Python %s (%s)", what, recorded_path);
            return 0;
        }
        append_to(tried, cap, "; ", "recorded %s (%s): %s", what, recorded_path, why);
        (*skipped)++;
    }
    /* 4. python3 on PATH */
    if (find_on_path("python3", exe, sizeof exe, why, sizeof why) != 0) {
        append_to(tried, cap, "; ", "python3 on PATH: %s", why);
    } else {
        if (probe_python(exe, script, want, cfg, why, sizeof why) == 0
            && load_libpython(cfg, why, sizeof why) == 0) {
            snprintf(chosen, chosen_cap, "python3 on PATH (%s)", exe);
            return 0;
        }
        append_to(tried, cap, "; ", "python3 on PATH (%s): %s", exe, why);
    }
    return -1;
}

/* Whether an interpreter runs in the process (a Python host, or one started before). */
static int python_running(void) {
    int (*is_initialized)(void) = (int (*)(void))dlsym(RTLD_DEFAULT, "Py_IsInitialized");
    return is_initialized != NULL && is_initialized();
}

/* Makes the Python symbols available and loads the bridge; 0 on success, else a message (a
 * warning if candidates were skipped on the way). */
static int load_bridge(fmi2String resource_uri, char *err, size_t errlen, char *warning,
                       size_t warnlen) {
    static gyrofmu_config cfg;
    static char tried[REASONS_MAX];
    char dir[GYROFMU_PATH_MAX], resources[GYROFMU_PATH_MAX], path[GYROFMU_PATH_MAX + 32];
    char chosen[GYROFMU_PATH_MAX + 64], want[16];
    int need_python = !python_running(), skipped = 0;
    void *handle;
    warning[0] = '\0';
    own_directory(dir, sizeof dir);
    if (need_python) { /* a host without a running Python */
        gyrofmu_resources_dir(resource_uri, dir, resources, sizeof resources);
        if (choose_python(resources, dir, &cfg, want, chosen, sizeof chosen, tried,
                          sizeof tried, &skipped) != 0) {
            snprintf(err, errlen, "no Python to run this FMU on: %s; set %s to the python "
                     "executable of an environment with Python %s (a shared libpython), numpy "
                     "and scipy", tried, GYROFMU_PYTHON_ENV, want[0] ? want : "3.11 or later");
            return -1;
        }
        if (skipped > 0)
            snprintf(warning, warnlen, "running on %s; skipped: %s", chosen, tried);
    }
    if (bridge_handle == NULL) {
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
        bridge_use_config = (use_config_fn *)dlsym(handle, "gyrofmu_use_config");
        if (bridge_use_config == NULL) {
            snprintf(err, errlen, "%s lacks gyrofmu_use_config", path);
            dlclose(handle);
            return -1;
        }
        bridge_handle = handle;
    }
    if (need_python) bridge_use_config(&cfg);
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
    static char err[REASONS_MAX + 2 * GYROFMU_PATH_MAX], warning[REASONS_MAX + GYROFMU_PATH_MAX];
    int failed;
    fmi2Component c;
    pthread_mutex_lock(&lock);
    failed = load_bridge(fmuResourceLocation, err, sizeof err, warning, sizeof warning) != 0;
    if (functions != NULL && functions->logger != NULL && (failed || warning[0] != '\0'))
        functions->logger(functions->componentEnvironment, instanceName,
                          failed ? fmi2Error : fmi2Warning, failed ? "logError" : "logWarning",
                          "%s", failed ? err : warning);
    pthread_mutex_unlock(&lock);
    if (failed) return NULL;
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
