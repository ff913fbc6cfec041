/* A minimal C co-simulation host that times one FMU's set / doStep / get cycle.
 *
 *   native_step_loop BINARY GUID RESOURCE_URI H N WARM [SPEC ...]
 *
 * WARM untimed steps come first (the one-off work of a new step size), then N timed ones.
 * SPEC is one of
 *   r:VR=VALUE   a Real start value (set in initialisation mode)
 *   i:VR=VALUE   an Integer start value
 *   b:VR=VALUE   a Boolean start value (0 or 1)
 *   u:VR:A:F     a Real input set before every step to A sin(2 pi F t) + A t / (N H) (a value
 *                that changes at every step)
 *   y:VR         a Real output read after every step (not written anywhere)
 * The steps have the constant size H [s]. Prints one JSON line: the number of steps, the wall
 * time of the loop [s], steps per second and simulated seconds per wall second, and a checksum
 * of the outputs read (so that the reads are not optimised away).
 */
#define _POSIX_C_SOURCE 199309L
#include <dlfcn.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

#include "fmi2Functions.h"

#define MAX_SPECS 64

static void logger(fmi2ComponentEnvironment env, fmi2String name, fmi2Status status,
                   fmi2String category, fmi2String message, ...) {
    (void)env;
    (void)category;
    if (status != fmi2OK) fprintf(stderr, "%s: %s\n", name, message);
}

static void *symbol(void *library, const char *name) {
    void *p = dlsym(library, name);
    if (p == NULL) {
        fprintf(stderr, "missing %s\n", name);
        exit(3);
    }
    return p;
}

int main(int argc, char **argv) {
    fmi2CallbackFunctions cb = {logger, calloc, free, NULL, NULL};
    fmi2ValueReference real_vr[MAX_SPECS], int_vr[MAX_SPECS], bool_vr[MAX_SPECS];
    fmi2ValueReference in_vr[MAX_SPECS], out_vr[MAX_SPECS];
    fmi2Real real_v[MAX_SPECS], in_a[MAX_SPECS], in_f[MAX_SPECS], in_v[MAX_SPECS];
    fmi2Real out_v[MAX_SPECS];
    fmi2Integer int_v[MAX_SPECS];
    fmi2Boolean bool_v[MAX_SPECS];
    size_t n_real = 0, n_int = 0, n_bool = 0, n_in = 0, n_out = 0;
    double h, sum = 0.0, wall;
    long n, warm;
    struct timespec t0, t1;
    void *library;
    fmi2Component c;

    if (argc < 7) {
        fprintf(stderr, "usage: %s BINARY GUID RESOURCE_URI H N WARM [SPEC ...]\n", argv[0]);
        return 1;
    }
    h = atof(argv[4]);
    n = atol(argv[5]);
    warm = atol(argv[6]);
    for (int i = 7; i < argc && i < 7 + MAX_SPECS; i++) {
        const char *s = argv[i];
        unsigned vr;
        double a, f, v;
        if (sscanf(s, "r:%u=%lf", &vr, &v) == 2) {
            real_vr[n_real] = vr;
            real_v[n_real++] = v;
        } else if (sscanf(s, "i:%u=%lf", &vr, &v) == 2) {
            int_vr[n_int] = vr;
            int_v[n_int++] = (fmi2Integer)v;
        } else if (sscanf(s, "b:%u=%lf", &vr, &v) == 2) {
            bool_vr[n_bool] = vr;
            bool_v[n_bool++] = v != 0.0;
        } else if (sscanf(s, "u:%u:%lf:%lf", &vr, &a, &f) == 3) {
            in_vr[n_in] = vr;
            in_a[n_in] = a;
            in_f[n_in++] = f;
        } else if (sscanf(s, "y:%u", &vr) == 1) {
            out_vr[n_out++] = vr;
        } else {
            fprintf(stderr, "bad spec %s\n", s);
            return 1;
        }
    }
    library = dlopen(argv[1], RTLD_NOW | RTLD_LOCAL);
    if (library == NULL) {
        fprintf(stderr, "%s\n", dlerror());
        return 3;
    }
    {
        fmi2InstantiateTYPE *instantiate = symbol(library, "fmi2Instantiate");
        fmi2SetupExperimentTYPE *setup = symbol(library, "fmi2SetupExperiment");
        fmi2EnterInitializationModeTYPE *enter = symbol(library, "fmi2EnterInitializationMode");
        fmi2ExitInitializationModeTYPE *leave = symbol(library, "fmi2ExitInitializationMode");
        fmi2SetRealTYPE *set_real = symbol(library, "fmi2SetReal");
        fmi2SetIntegerTYPE *set_integer = symbol(library, "fmi2SetInteger");
        fmi2SetBooleanTYPE *set_boolean = symbol(library, "fmi2SetBoolean");
        fmi2GetRealTYPE *get_real = symbol(library, "fmi2GetReal");
        fmi2DoStepTYPE *do_step = symbol(library, "fmi2DoStep");
        fmi2TerminateTYPE *terminate = symbol(library, "fmi2Terminate");
        fmi2FreeInstanceTYPE *free_instance = symbol(library, "fmi2FreeInstance");

        c = instantiate("bench", fmi2CoSimulation, argv[2], argv[3], &cb, fmi2False, fmi2False);
        if (c == NULL) return 2;
        if (setup(c, fmi2False, 0.0, 0.0, fmi2False, 0.0) > fmi2Warning
            || enter(c) > fmi2Warning
            || set_real(c, real_vr, n_real, real_v) > fmi2Warning
            || set_integer(c, int_vr, n_int, int_v) > fmi2Warning
            || set_boolean(c, bool_vr, n_bool, bool_v) > fmi2Warning
            || leave(c) > fmi2Warning) return 2;
        for (long k = 0; k < warm + n; k++) {
            double t = (double)k * h;
            if (k == warm) clock_gettime(CLOCK_MONOTONIC, &t0);
            for (size_t i = 0; i < n_in; i++)
                in_v[i] = in_a[i] * (sin(6.283185307179586 * in_f[i] * t)
                                     + t / ((double)(warm + n) * h));
            if (set_real(c, in_vr, n_in, in_v) > fmi2Warning) return 2;
            if (do_step(c, t, h, fmi2True) != fmi2OK) return 2;
            if (get_real(c, out_vr, n_out, out_v) > fmi2Warning) return 2;
            sum += out_v[0];
        }
        clock_gettime(CLOCK_MONOTONIC, &t1);
        terminate(c);
        free_instance(c);
    }
    wall = (double)(t1.tv_sec - t0.tv_sec) + 1e-9 * (double)(t1.tv_nsec - t0.tv_nsec);
    printf("{\"steps\": %ld, \"wall_s\": %.6g, \"steps_per_s\": %.6g, "
           "\"simulated_s_per_wall_s\": %.6g, \"checksum\": %.17g}\n",
           n, wall, (double)n / wall, (double)n * h / wall, isfinite(sum) ? sum : 0.0);
    return 0;
}
