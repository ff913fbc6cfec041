/* NullGyro: the MemsGyro interface with a step that does nothing (the native core's own cost,
 * a benchmark baseline and the test model of the core). */
#include "native_model.h"

static int initialize(NativeInstance *inst) {
    (void)inst;
    return 0;
}

static int step(NativeInstance *inst, double t, double h) {
    (void)inst;
    (void)t;
    (void)h;
    return 0;
}

const NativeModel NATIVE_MODEL = {initialize, step, 0};
