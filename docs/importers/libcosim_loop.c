/*
 * The three native FMUs in OSP libcosim through its C API, from a C program (no Python at run
 * time), wired as docs/importers/libcosim_loop.py wires them (open-loop sense), at a 2 us step.
 *
 * libcosimpy's wheel holds libcosimc.so but not its header: the prototypes below are those of
 * libcosim's cosim.h. Build and run (50 ms: the drive loop locks and rate_2_est settles):
 *
 *   pip install libcosimpy
 *   LIB=$(python -c "import libcosimpy, os; print(os.path.dirname(libcosimpy.__file__))")/libcosimc
 *   gcc -O2 -o libcosim_loop docs/importers/libcosim_loop.c -L$LIB -lcosimc -Wl,-rpath,$LIB
 *   env -i PATH=/usr/bin:/bin ./libcosim_loop out/native 10
 *
 * Arguments: the folder of MemsGyro.fmu, DriveElectronics.fmu and SenseElectronics.fmu, the
 * rate on rate_2 [rad/s] (10), the number of steps (25000). Exit status 0, or 1 with libcosim's
 * message when a call fails.
 */
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

typedef struct cosim_execution_s cosim_execution;
typedef struct cosim_slave_s cosim_slave;
typedef struct cosim_observer_s cosim_observer;
typedef struct {
    char name[1024];
    uint32_t reference;
    int type, causality, variability;
} cosim_variable_description;

cosim_execution *cosim_execution_create(int64_t start_time, int64_t step_size); /* ns */
int cosim_execution_destroy(cosim_execution *execution);
cosim_slave *cosim_local_slave_create(const char *fmu_path, const char *instance_name);
int cosim_local_slave_destroy(cosim_slave *slave);
int cosim_execution_add_slave(cosim_execution *execution, cosim_slave *slave);
cosim_observer *cosim_last_value_observer_create(void);
int cosim_observer_destroy(cosim_observer *observer);
int cosim_execution_add_observer(cosim_execution *execution, cosim_observer *observer);
int cosim_execution_connect_real_variables(cosim_execution *execution, int output_slave,
                                           uint32_t output_ref, int input_slave,
                                           uint32_t input_ref);
int cosim_execution_set_real_initial_value(cosim_execution *execution, int slave, uint32_t ref,
                                           double value);
int cosim_execution_step(cosim_execution *execution, int64_t steps);
int cosim_slave_get_num_variables(cosim_execution *execution, int slave);
int cosim_slave_get_variables(cosim_execution *execution, int slave,
                              cosim_variable_description variables[], size_t n);
int cosim_observer_slave_get_real(cosim_observer *observer, int slave, const uint32_t refs[],
                                  size_t n, double values[]);
const char *cosim_last_error_message(void);
void cosim_log_set_output_level(int level); /* 3: warnings and errors */

enum { GYRO, DRIVE, SENSE };
static const char *const FMUS[] = {"MemsGyro", "DriveElectronics", "SenseElectronics"};
static const char *const UNITS[] = {"gyro", "drive", "sense"};
/* source unit, output -> destination unit, input */
static const struct { int from; const char *output; int to; const char *input; } WIRES[] = {
    {GYRO, "theta_1", DRIVE, "theta_1"}, {DRIVE, "torque_1", GYRO, "torque_1"},
    {GYRO, "theta_2", SENSE, "theta_2"}, {GYRO, "theta_3", SENSE, "theta_3"},
    {DRIVE, "ref_cos", SENSE, "ref_cos"}, {DRIVE, "ref_sin", SENSE, "ref_sin"},
    {DRIVE, "f_est", SENSE, "f_est"}};

static cosim_execution *ex;
static int slave_index[3];

static uint32_t ref(int unit, const char *name) {
    int n = cosim_slave_get_num_variables(ex, slave_index[unit]);
    cosim_variable_description *v = calloc((size_t)(n > 0 ? n : 1), sizeof *v);
    uint32_t r = UINT32_MAX;
    if (v && n > 0 && cosim_slave_get_variables(ex, slave_index[unit], v, (size_t)n) >= 0)
        for (int i = 0; i < n; i++)
            if (!strcmp(v[i].name, name)) { r = v[i].reference; break; }
    free(v);
    if (r == UINT32_MAX) { fprintf(stderr, "%s has no variable %s\n", FMUS[unit], name); exit(1); }
    return r;
}

#define CHECK(call)                                                                        \
    do {                                                                                   \
        if ((call) < 0) {                                                                  \
            fprintf(stderr, "%s failed: %s\n", #call, cosim_last_error_message());        \
            return 1;                                                                      \
        }                                                                                  \
    } while (0)

int main(int argc, char **argv) {
    const char *dir = argc > 1 ? argv[1] : "out/native";
    double rate = argc > 2 ? atof(argv[2]) : 10.0;
    long steps = argc > 3 ? atol(argv[3]) : 25000;
    const double step_s = 2e-6;
    char path[4096];
    cosim_slave *slaves[3];

    cosim_log_set_output_level(3);
    ex = cosim_execution_create(0, 2000);
    cosim_observer *observer = cosim_last_value_observer_create();
    if (!ex || !observer) { fprintf(stderr, "%s\n", cosim_last_error_message()); return 1; }
    CHECK(cosim_execution_add_observer(ex, observer));
    for (int u = 0; u < 3; u++) {
        snprintf(path, sizeof path, "%s/%s.fmu", dir, FMUS[u]);
        slaves[u] = cosim_local_slave_create(path, UNITS[u]);
        if (!slaves[u]) { fprintf(stderr, "%s: %s\n", path, cosim_last_error_message()); return 1; }
        CHECK(slave_index[u] = cosim_execution_add_slave(ex, slaves[u]));
    }
    CHECK(cosim_execution_set_real_initial_value(ex, slave_index[GYRO], ref(GYRO, "rate_2"), rate));
    for (size_t i = 0; i < sizeof WIRES / sizeof WIRES[0]; i++)
        CHECK(cosim_execution_connect_real_variables(
            ex, slave_index[WIRES[i].from], ref(WIRES[i].from, WIRES[i].output),
            slave_index[WIRES[i].to], ref(WIRES[i].to, WIRES[i].input)));
    CHECK(cosim_execution_step(ex, steps));

    uint32_t drive_refs[2] = {ref(DRIVE, "f_est"), ref(DRIVE, "amplitude_est")};
    uint32_t sense_ref = ref(SENSE, "rate_2_est");
    double drive[2], rate_2_est;
    CHECK(cosim_observer_slave_get_real(observer, slave_index[DRIVE], drive_refs, 2, drive));
    CHECK(cosim_observer_slave_get_real(observer, slave_index[SENSE], &sense_ref, 1, &rate_2_est));
    printf("t = %.4f s: f_est %.2f Hz, drive amplitude %.4e rad, rate_2_est %.4f rad/s (input %g)\n",
           (double)steps * step_s, drive[0], drive[1], rate_2_est, rate);

    CHECK(cosim_execution_destroy(ex));
    CHECK(cosim_observer_destroy(observer));
    for (int u = 0; u < 3; u++) CHECK(cosim_local_slave_destroy(slaves[u]));
    return 0;
}
