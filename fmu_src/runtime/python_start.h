/* Starting the Python interpreter in a C host (python_start.c), for the bridge (fmi2_bridge.c);
 * both are linked into gyrofmu_python.so.
 */
#ifndef GYROFMU_PYTHON_START_H
#define GYROFMU_PYTHON_START_H

#include <stddef.h>

#include "runtime_config.h"

/* Starts the interpreter the configuration names, in a process that has none initialised.
 * Returns 0 with the interpreter running and its GIL held by the calling thread; else -1 with a
 * message in err, and the process still running (Python is never allowed to exit it). */
int gyrofmu_start_python(const gyrofmu_config *cfg, char *err, size_t errlen);

#endif
