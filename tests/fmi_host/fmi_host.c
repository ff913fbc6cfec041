/*
 * fmi_host -- a minimal FMI 2.0 co-simulation host for the tests.
 *
 * Runs one FMU binary through a fixed experiment described by a plan file and writes the
 * outputs to a CSV file. It links nothing but libc and libdl, so started with an empty
 * environment (env -i) it shows whether an FMU binary needs anything from the environment
 * (LD_PRELOAD, PYTHONPATH, ...) to load and run.
 *
 * The same source builds a Windows host (x86_64-w64-mingw32-gcc -static: no DLL but the
 * system's): LoadLibraryExW / GetProcAddress / FreeLibrary instead of dlopen / dlsym / dlclose,
 * the command line read as UTF-16 (CommandLineToArgvW) and kept in UTF-8, files opened with
 * _wfopen, so paths that are not ASCII work in any code page. Numbers are read and written by
 * mingw's C99 strtod and printf (__USE_MINGW_ANSI_STDIO), which round-trip a double exactly as
 * glibc's do.
 *
 * Usage: fmi_host BINARY GUID RESOURCE_URI PLAN_CSV OUT_CSV
 *
 *   BINARY        binaries/linux64/<modelIdentifier>.so of an extracted FMU
 *                 (binaries/win64/<modelIdentifier>.dll for the Windows host)
 *   GUID          the guid of modelDescription.xml
 *   RESOURCE_URI  file:///.../resources
 *   PLAN_CSV      the experiment, lines (any order, the u rows in step order):
 *                   param,real|integer|boolean,VR,VALUE   start value, set in initialization mode
 *                   step,H,N                              communication step H [s], N steps
 *                   inputs,VR1,VR2,...                    Real inputs (the list may be empty)
 *                   outputs,VR1,VR2,...                   Real outputs (the list may be empty)
 *                   u,v1,v2,...                           input values of one step (N lines)
 *                   attempt,URI                           an fmi2Instantiate with resource location
 *                                                         URI before the experiment's own (any
 *                                                         number, in order; an instance it gives
 *                                                         is freed at once); its outcome is
 *                                                         reported on stderr and never changes
 *                                                         the exit status
 *                   expect,no-instance                    the experiment's fmi2Instantiate is to
 *                                                         return NULL: the host then carries on
 *                                                         (unloads the binary) and exits 0
 *                   record,lastSuccessfulTime             a last CSV column: fmi2GetRealStatus(
 *                                                         fmi2LastSuccessfulTime) at each row
 *                 empty lines and lines starting with '#' are ignored.
 *   OUT_CSV       header "time,<vr>,..." then one row "t,y1,..." at t = 0 and after each step
 *
 * Calling sequence: the attempts, fmi2Instantiate, fmi2SetupExperiment (no tolerance, start 0, no
 * stop time), fmi2EnterInitializationMode, the params, fmi2ExitInitializationMode, outputs at
 * t = 0, then per step k = 0..N-1: fmi2SetReal(inputs of row k), fmi2DoStep(k*H, H, fmi2True),
 * fmi2GetReal(outputs); then fmi2Terminate, fmi2FreeInstance, dlclose (FreeLibrary). After a
 * failed step the host asks fmi2GetRealStatus(fmi2LastSuccessfulTime), as a master does after
 * fmi2Discard, and reports the answer.
 *
 * Exit status: 0 success (also: fmi2Instantiate returned NULL as the plan expects); 1 usage, plan
 * or output-file error; 2 an FMI call returned a status other than fmi2OK / fmi2Warning (or
 * fmi2Instantiate returned NULL, or an instance against the plan's expectation); 3 the binary
 * could not be loaded or lacks an FMI function.
 */
#define _POSIX_C_SOURCE 200809L

#ifdef _WIN32
/* C99 printf and strtod (exact round trip of a double), not msvcrt's */
#define __USE_MINGW_ANSI_STDIO 1
#define WIN32_LEAN_AND_MEAN
#include <windows.h>
#include <shellapi.h>
#else
#include <dlfcn.h>
#endif
#include <errno.h>
#include <limits.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

/* the types, and fmi2Version; the prototypes it declares are not used (nothing links to an FMU) */
#include "fmi2Functions.h"

#define EXIT_USAGE 1
#define EXIT_FMI_STATUS 2
#define EXIT_LOAD 3

/* ------------------------------------------------------------------------------------------ */
/* the platform: loading a shared library, opening a file                                      */

#ifdef _WIN32
typedef HMODULE Library;

/* UTF-8 to a new UTF-16 string (free it); NULL on failure */
static wchar_t *wide_of(const char *text)
{
    int n = MultiByteToWideChar(CP_UTF8, MB_ERR_INVALID_CHARS, text, -1, NULL, 0);
    wchar_t *wide;

    if (n <= 0)
        return NULL;
    wide = malloc((size_t)n * sizeof *wide);
    if (wide != NULL &&
        MultiByteToWideChar(CP_UTF8, MB_ERR_INVALID_CHARS, text, -1, wide, n) != n) {
        free(wide);
        wide = NULL;
    }
    return wide;
}

/* UTF-16 to a new UTF-8 string (free it); NULL on failure */
static char *utf8_of(const wchar_t *wide)
{
    int n = WideCharToMultiByte(CP_UTF8, 0, wide, -1, NULL, 0, NULL, NULL);
    char *text;

    if (n <= 0)
        return NULL;
    text = malloc((size_t)n);
    if (text != NULL && WideCharToMultiByte(CP_UTF8, 0, wide, -1, text, n, NULL, NULL) != n) {
        free(text);
        text = NULL;
    }
    return text;
}

static const char *library_error(void)
{
    static char message[512];
    DWORD code = GetLastError();
    DWORD n = FormatMessageA(FORMAT_MESSAGE_FROM_SYSTEM | FORMAT_MESSAGE_IGNORE_INSERTS, NULL,
                             code, 0, message, (DWORD)sizeof message, NULL);

    while (n > 0 && (message[n - 1] == '\n' || message[n - 1] == '\r' || message[n - 1] == ' '))
        message[--n] = '\0';
    if (n == 0)
        snprintf(message, sizeof message, "error %lu", (unsigned long)code);
    else
        snprintf(message + n, sizeof message - n, " (error %lu)", (unsigned long)code);
    return message;
}

/* the DLL's own folder is searched for its dependencies, as an FMU's binaries need */
static Library library_open(const char *path)
{
    wchar_t *wide = wide_of(path);
    Library library;

    if (wide == NULL) {
        SetLastError(ERROR_NO_UNICODE_TRANSLATION);
        return NULL;
    }
    library = LoadLibraryExW(wide, NULL, LOAD_WITH_ALTERED_SEARCH_PATH);
    free(wide);
    return library;
}

static void *library_symbol(Library library, const char *name)
{
    FARPROC symbol = GetProcAddress(library, name);
    void *p;

    /* ISO C has no cast between object and function pointers; the sizes agree on Win64 */
    memcpy(&p, &symbol, sizeof p);
    return p;
}

static void library_close(Library library)
{
    FreeLibrary(library);
}

static FILE *open_file(const char *path, const char *mode)
{
    wchar_t *wide_path = wide_of(path), *wide_mode = wide_of(mode);
    FILE *file = NULL;

    if (wide_path != NULL && wide_mode != NULL)
        file = _wfopen(wide_path, wide_mode);
    else
        errno = EINVAL;
    free(wide_path);
    free(wide_mode);
    return file;
}
#else
typedef void *Library;

static const char *library_error(void)
{
    const char *why = dlerror();
    return why != NULL ? why : "symbol is NULL";
}

static Library library_open(const char *path)
{
    return dlopen(path, RTLD_NOW | RTLD_LOCAL);
}

static void *library_symbol(Library library, const char *name)
{
    dlerror();
    return dlsym(library, name);
}

static void library_close(Library library)
{
    dlclose(library);
}

static FILE *open_file(const char *path, const char *mode)
{
    return fopen(path, mode);
}
#endif

static char *copy_string(const char *text)
{
    size_t n = strlen(text) + 1;
    char *copy = malloc(n);

    if (copy != NULL)
        memcpy(copy, text, n);
    return copy;
}

/* One line of file into *line (grown as needed, the line end kept as read); returns its
 * length, or -1 at the end of the file or on an error (getline is POSIX, not C99). */
static long read_line(char **line, size_t *size, FILE *file)
{
    size_t length = 0;

    if (*line == NULL || *size < 128) {
        char *grown = realloc(*line, 128);
        if (grown == NULL)
            return -1;
        *line = grown;
        *size = 128;
    }
    for (;;) {
        if (fgets(*line + length, (int)(*size - length), file) == NULL)
            return length > 0 && !ferror(file) ? (long)length : -1;
        length += strlen(*line + length);
        if (length > 0 && (*line)[length - 1] == '\n')
            return (long)length;
        if (length + 1 >= *size) {
            char *grown = realloc(*line, 2 * *size);
            if (grown == NULL)
                return -1;
            *line = grown;
            *size *= 2;
        } else if (feof(file) || ferror(file)) {
            return ferror(file) ? -1 : (long)length;
        }
    }
}

/* ------------------------------------------------------------------------------------------ */
/* the FMI functions used, resolved with dlsym (GetProcAddress)                                */

typedef struct {
    fmi2GetVersionTYPE *getVersion;
    fmi2InstantiateTYPE *instantiate;
    fmi2FreeInstanceTYPE *freeInstance;
    fmi2SetupExperimentTYPE *setupExperiment;
    fmi2EnterInitializationModeTYPE *enterInitializationMode;
    fmi2ExitInitializationModeTYPE *exitInitializationMode;
    fmi2TerminateTYPE *terminate;
    fmi2SetRealTYPE *setReal;
    fmi2SetIntegerTYPE *setInteger;
    fmi2SetBooleanTYPE *setBoolean;
    fmi2GetRealTYPE *getReal;
    fmi2DoStepTYPE *doStep;
    fmi2GetRealStatusTYPE *getRealStatus;
} FmiApi;

/* Look up one symbol and store it in a function pointer (memcpy: ISO C has no cast between
 * object and function pointers; POSIX guarantees the representations agree). */
static int resolve(Library library, const char *name, void *slot, size_t slot_size)
{
    void *symbol = library_symbol(library, name);

    if (symbol == NULL) {
        fprintf(stderr, "fmi_host: the FMU binary lacks the FMI function %s (%s)\n", name,
                library_error());
        return 0;
    }
    memcpy(slot, &symbol, slot_size);
    return 1;
}

#define RESOLVE(field, name) ok = resolve(library, name, &api->field, sizeof api->field) && ok

static int resolve_api(Library library, FmiApi *api)
{
    int ok = 1;

    RESOLVE(getVersion, "fmi2GetVersion");
    RESOLVE(instantiate, "fmi2Instantiate");
    RESOLVE(freeInstance, "fmi2FreeInstance");
    RESOLVE(setupExperiment, "fmi2SetupExperiment");
    RESOLVE(enterInitializationMode, "fmi2EnterInitializationMode");
    RESOLVE(exitInitializationMode, "fmi2ExitInitializationMode");
    RESOLVE(terminate, "fmi2Terminate");
    RESOLVE(setReal, "fmi2SetReal");
    RESOLVE(setInteger, "fmi2SetInteger");
    RESOLVE(setBoolean, "fmi2SetBoolean");
    RESOLVE(getReal, "fmi2GetReal");
    RESOLVE(doStep, "fmi2DoStep");
    RESOLVE(getRealStatus, "fmi2GetRealStatus");
    return ok;
}

/* ------------------------------------------------------------------------------------------ */
/* callbacks                                                                                   */

static const char *status_name(fmi2Status status)
{
    switch (status) {
    case fmi2OK: return "fmi2OK";
    case fmi2Warning: return "fmi2Warning";
    case fmi2Discard: return "fmi2Discard";
    case fmi2Error: return "fmi2Error";
    case fmi2Fatal: return "fmi2Fatal";
    case fmi2Pending: return "fmi2Pending";
    }
    return "(unknown status)";
}

static void log_message(fmi2ComponentEnvironment environment, fmi2String instance_name,
                        fmi2Status status, fmi2String category, fmi2String message, ...)
{
    va_list args;

    (void)environment;
    fprintf(stderr, "[%s] %s %s: ", instance_name != NULL ? instance_name : "?",
            status_name(status), category != NULL ? category : "");
    if (message != NULL) {
        va_start(args, message);
        vfprintf(stderr, message, args);
        va_end(args);
    }
    fputc('\n', stderr);
    fflush(stderr);
}

/* ------------------------------------------------------------------------------------------ */
/* the plan                                                                                    */

enum ParamType { PARAM_REAL, PARAM_INTEGER, PARAM_BOOLEAN };

typedef struct {
    enum ParamType type;
    fmi2ValueReference vr;
    fmi2Real real_value;
    fmi2Integer integer_value;
    fmi2Boolean boolean_value;
} Param;

typedef struct {
    Param *params;
    size_t n_params;
    int have_step;
    double h;
    size_t n_steps;
    int have_inputs;
    fmi2ValueReference *inputs;
    size_t n_inputs;
    int have_outputs;
    fmi2ValueReference *outputs;
    size_t n_outputs;
    fmi2Real *u;       /* n_rows x n_inputs, row major */
    size_t n_rows;
    size_t u_capacity; /* in values */
    char **attempts;   /* resource locations of the attempts, in order */
    size_t n_attempts;
    int expect_no_instance;
    int record_last_successful_time;
} Plan;

static void plan_free(Plan *plan)
{
    size_t i;

    for (i = 0; i < plan->n_attempts; i++)
        free(plan->attempts[i]);
    free(plan->attempts);
    free(plan->params);
    free(plan->inputs);
    free(plan->outputs);
    free(plan->u);
}

/* Split line (modified in place) at commas; returns the number of fields, or -1 if more than
 * max_fields. */
static long split_fields(char *line, char **fields, size_t max_fields)
{
    size_t n = 0;
    char *p = line;

    for (;;) {
        char *comma = strchr(p, ',');
        if (n == max_fields)
            return -1;
        fields[n++] = p;
        if (comma == NULL)
            break;
        *comma = '\0';
        p = comma + 1;
    }
    return (long)n;
}

static int parse_real(const char *text, double *value)
{
    char *end;

    errno = 0;
    *value = strtod(text, &end);
    if (end == text)
        return 0;
    while (*end == ' ' || *end == '\t')
        end++;
    /* ERANGE on underflow (denormals) is harmless: strtod still returns the nearest value */
    return *end == '\0' && !(errno == ERANGE && (*value > 1.0 || *value < -1.0));
}

/* long long: a long is 32 bits on Windows */
static int parse_long(const char *text, long long min, long long max, long long *value)
{
    char *end;

    errno = 0;
    *value = strtoll(text, &end, 10);
    if (end == text || errno == ERANGE)
        return 0;
    while (*end == ' ' || *end == '\t')
        end++;
    return *end == '\0' && *value >= min && *value <= max;
}

static int parse_vr(const char *text, fmi2ValueReference *vr)
{
    long long value;

    /* fmi2ValueReference is a 32-bit unsigned int */
    if (!parse_long(text, 0, UINT_MAX, &value))
        return 0;
    *vr = (fmi2ValueReference)value;
    return 1;
}

static int parse_vr_list(char **fields, long n_fields, fmi2ValueReference **vrs, size_t *count)
{
    long i;
    size_t n = (size_t)(n_fields - 1);

    /* "inputs" and "inputs," both mean an empty list */
    if (n == 1 && fields[1][strspn(fields[1], " \t")] == '\0')
        n = 0;
    *count = n;
    *vrs = calloc(n > 0 ? n : 1, sizeof **vrs);
    if (*vrs == NULL)
        return 0;
    for (i = 0; i < (long)n; i++)
        if (!parse_vr(fields[i + 1], &(*vrs)[i]))
            return 0;
    return 1;
}

static int plan_error(const char *path, size_t line_no, const char *what)
{
    fprintf(stderr, "fmi_host: %s:%zu: %s\n", path, line_no, what);
    return 0;
}

static int parse_param(Plan *plan, char **f, long nf, const char *path, size_t line_no)
{
    Param *grown;
    Param p;
    long long integer;

    memset(&p, 0, sizeof p);
    if (nf != 4)
        return plan_error(path, line_no, "expected param,real|integer|boolean,VR,VALUE");
    if (!parse_vr(f[2], &p.vr))
        return plan_error(path, line_no, "bad value reference");
    if (strcmp(f[1], "real") == 0) {
        p.type = PARAM_REAL;
        if (!parse_real(f[3], &p.real_value))
            return plan_error(path, line_no, "bad real value");
    } else if (strcmp(f[1], "integer") == 0) {
        p.type = PARAM_INTEGER;
        /* fmi2Integer is a 32-bit int */
        if (!parse_long(f[3], INT_MIN, INT_MAX, &integer))
            return plan_error(path, line_no, "bad integer value");
        p.integer_value = (fmi2Integer)integer;
    } else if (strcmp(f[1], "boolean") == 0) {
        p.type = PARAM_BOOLEAN;
        if (strcmp(f[3], "1") == 0 || strcmp(f[3], "true") == 0)
            p.boolean_value = fmi2True;
        else if (strcmp(f[3], "0") == 0 || strcmp(f[3], "false") == 0)
            p.boolean_value = fmi2False;
        else
            return plan_error(path, line_no, "bad boolean value (0, 1, false or true)");
    } else {
        return plan_error(path, line_no, "parameter type must be real, integer or boolean");
    }
    grown = realloc(plan->params, (plan->n_params + 1) * sizeof *grown);
    if (grown == NULL)
        return plan_error(path, line_no, "out of memory");
    plan->params = grown;
    plan->params[plan->n_params++] = p;
    return 1;
}

static int parse_row(Plan *plan, char **f, long nf, const char *path, size_t line_no)
{
    size_t i;

    if (!plan->have_inputs)
        return plan_error(path, line_no, "a u row before the inputs line");
    /* "u" or "u," is the row of a plan without inputs */
    if (!(plan->n_inputs == 0 && nf <= 2 && (nf == 1 || f[1][0] == '\0')) &&
        (size_t)(nf - 1) != plan->n_inputs)
        return plan_error(path, line_no, "the u row does not have one value per input");
    if ((plan->n_rows + 1) * plan->n_inputs > plan->u_capacity) {
        size_t capacity = plan->u_capacity > 0 ? 2 * plan->u_capacity : 64 * plan->n_inputs;
        fmi2Real *grown = realloc(plan->u, capacity * sizeof *grown);
        if (grown == NULL)
            return plan_error(path, line_no, "out of memory");
        plan->u = grown;
        plan->u_capacity = capacity;
    }
    for (i = 0; i < plan->n_inputs; i++)
        if (!parse_real(f[i + 1], &plan->u[plan->n_rows * plan->n_inputs + i]))
            return plan_error(path, line_no, "bad input value");
    plan->n_rows++;
    return 1;
}

static int parse_attempt(Plan *plan, char **f, long nf, const char *path, size_t line_no)
{
    char **grown;

    /* a file URI from the tests has its commas escaped (%2C): one field */
    if (nf != 2 || f[1][0] == '\0')
        return plan_error(path, line_no, "expected attempt,URI");
    grown = realloc(plan->attempts, (plan->n_attempts + 1) * sizeof *grown);
    if (grown == NULL)
        return plan_error(path, line_no, "out of memory");
    plan->attempts = grown;
    plan->attempts[plan->n_attempts] = copy_string(f[1]);
    if (plan->attempts[plan->n_attempts] == NULL)
        return plan_error(path, line_no, "out of memory");
    plan->n_attempts++;
    return 1;
}

static int read_plan(const char *path, Plan *plan)
{
    FILE *file;
    char *line = NULL;
    size_t line_size = 0;
    char **fields = NULL;
    size_t max_fields = 0;
    size_t line_no = 0;
    long length;
    int ok = 1;

    memset(plan, 0, sizeof *plan);
    file = open_file(path, "r");
    if (file == NULL) {
        fprintf(stderr, "fmi_host: cannot open the plan %s: %s\n", path, strerror(errno));
        return 0;
    }
    while (ok && (length = read_line(&line, &line_size, file)) != -1) {
        long nf;
        line_no++;
        while (length > 0 && (line[length - 1] == '\n' || line[length - 1] == '\r'))
            line[--length] = '\0';
        if (length == 0 || line[0] == '#')
            continue;
        if ((size_t)length + 1 > max_fields) {
            /* a line of length L has at most L + 1 fields */
            char **grown = realloc(fields, ((size_t)length + 1) * sizeof *grown);
            if (grown == NULL) {
                ok = plan_error(path, line_no, "out of memory");
                break;
            }
            fields = grown;
            max_fields = (size_t)length + 1;
        }
        nf = split_fields(line, fields, max_fields);
        if (nf < 1) {
            ok = plan_error(path, line_no, "cannot split the line");
        } else if (strcmp(fields[0], "u") == 0) {
            ok = parse_row(plan, fields, nf, path, line_no);
        } else if (strcmp(fields[0], "param") == 0) {
            ok = parse_param(plan, fields, nf, path, line_no);
        } else if (strcmp(fields[0], "step") == 0) {
            long long n;
            if (plan->have_step)
                ok = plan_error(path, line_no, "a second step line");
            else if (nf != 3 || !parse_real(fields[1], &plan->h) || !(plan->h > 0.0) ||
                     !parse_long(fields[2], 0, LONG_MAX, &n))
                ok = plan_error(path, line_no, "expected step,H,N with H > 0 and N >= 0");
            else {
                plan->n_steps = (size_t)n;
                plan->have_step = 1;
            }
        } else if (strcmp(fields[0], "inputs") == 0) {
            if (plan->have_inputs)
                ok = plan_error(path, line_no, "a second inputs line");
            else if (!parse_vr_list(fields, nf, &plan->inputs, &plan->n_inputs))
                ok = plan_error(path, line_no, "bad input value reference");
            else
                plan->have_inputs = 1;
        } else if (strcmp(fields[0], "outputs") == 0) {
            if (plan->have_outputs)
                ok = plan_error(path, line_no, "a second outputs line");
            else if (!parse_vr_list(fields, nf, &plan->outputs, &plan->n_outputs))
                ok = plan_error(path, line_no, "bad output value reference");
            else
                plan->have_outputs = 1;
        } else if (strcmp(fields[0], "attempt") == 0) {
            ok = parse_attempt(plan, fields, nf, path, line_no);
        } else if (strcmp(fields[0], "expect") == 0) {
            if (nf != 2 || strcmp(fields[1], "no-instance") != 0)
                ok = plan_error(path, line_no, "expected expect,no-instance");
            else
                plan->expect_no_instance = 1;
        } else if (strcmp(fields[0], "record") == 0) {
            if (nf != 2 || strcmp(fields[1], "lastSuccessfulTime") != 0)
                ok = plan_error(path, line_no, "expected record,lastSuccessfulTime");
            else
                plan->record_last_successful_time = 1;
        } else {
            ok = plan_error(path, line_no, "unknown line kind (param, step, inputs, outputs, u, "
                            "attempt, expect, record)");
        }
    }
    if (ok && ferror(file))
        ok = plan_error(path, line_no, "read error");
    free(line);
    free(fields);
    fclose(file);
    if (ok && !plan->have_step)
        ok = plan_error(path, line_no, "no step line");
    if (ok && !plan->have_inputs)
        ok = plan_error(path, line_no, "no inputs line");
    if (ok && !plan->have_outputs)
        ok = plan_error(path, line_no, "no outputs line");
    if (ok && plan->n_rows != plan->n_steps) {
        fprintf(stderr, "fmi_host: %s: %zu u rows for %zu steps\n", path, plan->n_rows,
                plan->n_steps);
        ok = 0;
    }
    return ok;
}

/* ------------------------------------------------------------------------------------------ */
/* the run                                                                                     */

static int status_ok(const char *function, fmi2Status status)
{
    if (status == fmi2OK || status == fmi2Warning)
        return 1;
    fprintf(stderr, "fmi_host: %s returned %s\n", function, status_name(status));
    return 0;
}

/* One CSV row: t, the outputs and, if the plan records it, fmi2LastSuccessfulTime; 0 if the FMU
 * did not answer that. */
static int write_row(const FmiApi *api, fmi2Component c, const Plan *plan, FILE *out, double t,
                     const fmi2Real *y)
{
    size_t i;
    fmi2Real last = 0.0;

    if (plan->record_last_successful_time &&
        !status_ok("fmi2GetRealStatus(fmi2LastSuccessfulTime)",
                   api->getRealStatus(c, fmi2LastSuccessfulTime, &last)))
        return 0;
    fprintf(out, "%.17g", t);
    for (i = 0; i < plan->n_outputs; i++)
        fprintf(out, ",%.17g", y[i]);
    if (plan->record_last_successful_time)
        fprintf(out, ",%.17g", last);
    fputc('\n', out);
    return 1;
}

/* After a failed step: where the FMU says it stands. */
static void report_last_successful_time(const FmiApi *api, fmi2Component c)
{
    fmi2Real last = 0.0;
    fmi2Status status = api->getRealStatus(c, fmi2LastSuccessfulTime, &last);

    if (status == fmi2OK)
        fprintf(stderr, "fmi_host: fmi2GetRealStatus(fmi2LastSuccessfulTime) = %.17g\n", last);
    else
        fprintf(stderr, "fmi_host: fmi2GetRealStatus(fmi2LastSuccessfulTime) returned %s\n",
                status_name(status));
}

static int set_param(const FmiApi *api, fmi2Component c, const Param *p)
{
    char what[64];
    fmi2Status status = fmi2OK;

    switch (p->type) {
    case PARAM_REAL:
        status = api->setReal(c, &p->vr, 1, &p->real_value);
        snprintf(what, sizeof what, "fmi2SetReal(vr=%u)", (unsigned)p->vr);
        break;
    case PARAM_INTEGER:
        status = api->setInteger(c, &p->vr, 1, &p->integer_value);
        snprintf(what, sizeof what, "fmi2SetInteger(vr=%u)", (unsigned)p->vr);
        break;
    case PARAM_BOOLEAN:
        status = api->setBoolean(c, &p->vr, 1, &p->boolean_value);
        snprintf(what, sizeof what, "fmi2SetBoolean(vr=%u)", (unsigned)p->vr);
        break;
    }
    return status_ok(what, status);
}

/* Everything from fmi2SetupExperiment to fmi2Terminate; returns 0 or EXIT_FMI_STATUS, or
 * EXIT_USAGE on an output-file error. */
static int simulate(const FmiApi *api, fmi2Component c, const Plan *plan, FILE *out)
{
    fmi2Real *y;
    size_t i, k;
    int result = EXIT_FMI_STATUS;

    y = calloc(plan->n_outputs > 0 ? plan->n_outputs : 1, sizeof *y);
    if (y == NULL) {
        fprintf(stderr, "fmi_host: out of memory\n");
        return EXIT_USAGE;
    }
    if (!status_ok("fmi2SetupExperiment",
                   api->setupExperiment(c, fmi2False, 0.0, 0.0, fmi2False, 0.0)))
        goto done;
    if (!status_ok("fmi2EnterInitializationMode", api->enterInitializationMode(c)))
        goto done;
    for (i = 0; i < plan->n_params; i++)
        if (!set_param(api, c, &plan->params[i]))
            goto done;
    if (!status_ok("fmi2ExitInitializationMode", api->exitInitializationMode(c)))
        goto done;

    fputs("time", out);
    for (i = 0; i < plan->n_outputs; i++)
        fprintf(out, ",%u", (unsigned)plan->outputs[i]);
    if (plan->record_last_successful_time)
        fputs(",lastSuccessfulTime", out);
    fputc('\n', out);
    if (plan->n_outputs > 0 &&
        !status_ok("fmi2GetReal", api->getReal(c, plan->outputs, plan->n_outputs, y)))
        goto done;
    if (!write_row(api, c, plan, out, 0.0, y))
        goto done;

    for (k = 0; k < plan->n_steps; k++) {
        double t = (double)k * plan->h;
        if (plan->n_inputs > 0 &&
            !status_ok("fmi2SetReal", api->setReal(c, plan->inputs, plan->n_inputs,
                                                   &plan->u[k * plan->n_inputs])))
            goto done;
        if (!status_ok("fmi2DoStep", api->doStep(c, t, plan->h, fmi2True))) {
            fprintf(stderr, "fmi_host: the failed step: k=%zu, t=%.17g, h=%.17g\n", k, t, plan->h);
            report_last_successful_time(api, c);
            goto done;
        }
        if (plan->n_outputs > 0 &&
            !status_ok("fmi2GetReal", api->getReal(c, plan->outputs, plan->n_outputs, y)))
            goto done;
        if (!write_row(api, c, plan, out, (double)(k + 1) * plan->h, y))
            goto done;
    }
    if (!status_ok("fmi2Terminate", api->terminate(c)))
        goto done;
    result = 0;
done:
    free(y);
    return result;
}

static const char *instance_name_of(const char *binary, char *buffer, size_t size)
{
    const char *base = strrchr(binary, '/');
    char *dot;

#ifdef _WIN32
    const char *backslash = strrchr(binary, '\\');
    if (backslash != NULL && (base == NULL || backslash > base))
        base = backslash;
#endif
    base = base != NULL ? base + 1 : binary;
    snprintf(buffer, size, "%s", base);
    dot = strrchr(buffer, '.');
    if (dot != NULL && dot != buffer)
        *dot = '\0';
    return buffer;
}

static int run(int argc, char **argv)
{
    /* the FMU may keep the pointer to the callbacks: they must outlive the instance */
    static fmi2CallbackFunctions callbacks;
    const char *binary, *guid, *resource_uri, *plan_path, *out_path;
    char instance_name[256];
    const char *version;
    Library library;
    FmiApi api;
    Plan plan;
    FILE *out;
    fmi2Component c;
    size_t i;
    int result;

    if (argc != 6) {
        fprintf(stderr, "usage: %s BINARY GUID RESOURCE_URI PLAN_CSV OUT_CSV\n",
                argc > 0 ? argv[0] : "fmi_host");
        return EXIT_USAGE;
    }
    binary = argv[1];
    guid = argv[2];
    resource_uri = argv[3];
    plan_path = argv[4];
    out_path = argv[5];

    if (!read_plan(plan_path, &plan)) {
        plan_free(&plan);
        return EXIT_USAGE;
    }

    library = library_open(binary);
    if (library == NULL) {
        fprintf(stderr, "fmi_host: cannot load %s: %s\n", binary, library_error());
        plan_free(&plan);
        return EXIT_LOAD;
    }
    memset(&api, 0, sizeof api);
    if (!resolve_api(library, &api)) {
        library_close(library);
        plan_free(&plan);
        return EXIT_LOAD;
    }
    version = api.getVersion();
    if (version == NULL || strcmp(version, fmi2Version) != 0) {
        fprintf(stderr, "fmi_host: fmi2GetVersion returned \"%s\", expected \"%s\"\n",
                version != NULL ? version : "(null)", fmi2Version);
        library_close(library);
        plan_free(&plan);
        return EXIT_LOAD;
    }

    /* binary: the same bytes (line ends) on every platform */
    out = open_file(out_path, "wb");
    if (out == NULL) {
        fprintf(stderr, "fmi_host: cannot create %s: %s\n", out_path, strerror(errno));
        library_close(library);
        plan_free(&plan);
        return EXIT_USAGE;
    }

    callbacks.logger = log_message;
    callbacks.allocateMemory = calloc;
    callbacks.freeMemory = free;
    callbacks.stepFinished = NULL;
    callbacks.componentEnvironment = NULL;
    instance_name_of(binary, instance_name, sizeof instance_name);
    for (i = 0; i < plan.n_attempts; i++) {
        c = api.instantiate(instance_name, fmi2CoSimulation, guid, plan.attempts[i], &callbacks,
                            fmi2False, fmi2True);
        fprintf(stderr, "fmi_host: attempt %zu (%s): fmi2Instantiate returned %s\n", i + 1,
                plan.attempts[i], c != NULL ? "an instance" : "NULL");
        if (c != NULL)
            api.freeInstance(c);
    }
    c = api.instantiate(instance_name, fmi2CoSimulation, guid, resource_uri, &callbacks,
                        fmi2False, fmi2True);
    if (c == NULL && plan.expect_no_instance) {
        fprintf(stderr, "fmi_host: fmi2Instantiate returned NULL, as the plan expects\n");
        result = 0;
    } else if (c == NULL) {
        fprintf(stderr, "fmi_host: fmi2Instantiate returned NULL\n");
        result = EXIT_FMI_STATUS;
    } else if (plan.expect_no_instance) {
        fprintf(stderr, "fmi_host: fmi2Instantiate returned an instance; the plan expects NULL\n");
        api.freeInstance(c);
        result = EXIT_FMI_STATUS;
    } else {
        result = simulate(&api, c, &plan, out);
        api.freeInstance(c);
    }
    if (fclose(out) != 0 && result == 0) {
        fprintf(stderr, "fmi_host: error writing %s: %s\n", out_path, strerror(errno));
        result = EXIT_USAGE;
    }
    library_close(library);
    plan_free(&plan);
    return result;
}

#ifdef _WIN32
/* The arguments as UTF-16 (the char argv of Windows is in the ANSI code page, which cannot
 * hold every path), converted to UTF-8 for run. */
int main(void)
{
    int argc = 0, i, result;
    wchar_t **wide = CommandLineToArgvW(GetCommandLineW(), &argc);
    char **argv;

    if (wide == NULL) {
        fprintf(stderr, "fmi_host: cannot read the command line\n");
        return EXIT_USAGE;
    }
    argv = calloc((size_t)argc + 1, sizeof *argv);
    for (i = 0; argv != NULL && i < argc; i++) {
        argv[i] = utf8_of(wide[i]);
        if (argv[i] == NULL) {
            fprintf(stderr, "fmi_host: argument %d is not valid UTF-16\n", i);
            break;
        }
    }
    LocalFree(wide);
    result = argv != NULL && i == argc ? run(argc, argv) : EXIT_USAGE;
    for (i = 0; argv != NULL && i < argc; i++)
        free(argv[i]);
    free(argv);
    return result;
}
#else
int main(int argc, char **argv)
{
    return run(argc, argv);
}
#endif
