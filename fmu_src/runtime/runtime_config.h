/* The Python runtime an FMU of this project runs on: read from resources/gyrofmu_python.cfg
 * (written at build time by fmu_src.runtime.python_config_text) or from the file named by the
 * environment variable GYRO_FMU_PYTHON_CONFIG.
 *
 * The file holds "key=value" lines; '#' starts a comment line:
 *   version=3.11                              major.minor of the build interpreter
 *   libpython=/path/to/libpython3.11.so.1.0   the shared library a C host loads
 *   home=/path/to/prefix                      sys.base_prefix of the build interpreter
 *   executable=/path/to/venv/bin/python       sys.executable of the build interpreter
 *   site=/path/to/site-packages               one line per directory added with site.addsitedir
 *
 * A python found at run time (fmi2_loader.c) answers the same lines (resources/gyrofmu_probe.py).
 *
 * Shared by the loader (fmi2_loader.c) and the Python bridge (fmi2_bridge.c, python_start.c;
 * functions are static inline: not every file uses each).
 */
#ifndef GYROFMU_RUNTIME_CONFIG_H
#define GYROFMU_RUNTIME_CONFIG_H

#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>

#define GYROFMU_CONFIG_FILE "gyrofmu_python.cfg"
#define GYROFMU_CONFIG_ENV "GYRO_FMU_PYTHON_CONFIG"
#define GYROFMU_PYTHON_ENV "GYRO_FMU_PYTHON"
#define GYROFMU_MAX_SITE 16
#define GYROFMU_PATH_MAX 4096

typedef struct {
    char version[16]; /* "major.minor", "" if not recorded */
    char libpython[GYROFMU_PATH_MAX];
    char home[GYROFMU_PATH_MAX];
    char executable[GYROFMU_PATH_MAX];
    char site[GYROFMU_MAX_SITE][GYROFMU_PATH_MAX];
    int n_site;
    char source[GYROFMU_PATH_MAX]; /* the file it was read from */
} gyrofmu_config;

static inline void gyrofmu_copy(char *dst, const char *src, size_t cap) {
    size_t n = strlen(src);
    if (n >= cap) n = cap - 1;
    memcpy(dst, src, n);
    dst[n] = '\0';
}

/* Takes one line of a configuration (without its line end); other keys are ignored. */
static inline void gyrofmu_config_line(gyrofmu_config *cfg, char *line) {
    char *eq, *value;
    if (line[0] == '#') return;
    eq = strchr(line, '=');
    if (eq == NULL) return;
    *eq = '\0';
    value = eq + 1;
    if (strcmp(line, "version") == 0) {
        gyrofmu_copy(cfg->version, value, sizeof cfg->version);
    } else if (strcmp(line, "libpython") == 0) {
        gyrofmu_copy(cfg->libpython, value, sizeof cfg->libpython);
    } else if (strcmp(line, "home") == 0) {
        gyrofmu_copy(cfg->home, value, sizeof cfg->home);
    } else if (strcmp(line, "executable") == 0) {
        gyrofmu_copy(cfg->executable, value, sizeof cfg->executable);
    } else if (strcmp(line, "site") == 0 && cfg->n_site < GYROFMU_MAX_SITE) {
        gyrofmu_copy(cfg->site[cfg->n_site++], value, GYROFMU_PATH_MAX);
    }
    *eq = '=';
}

/* Reads the configuration file at path (cfg->source is set to it). Returns 0 on success, else
 * writes a message to err. */
static inline int gyrofmu_read_config_file(const char *path, gyrofmu_config *cfg, char *err,
                                           size_t errlen) {
    char line[GYROFMU_PATH_MAX + 32];
    FILE *f;
    memset(cfg, 0, sizeof *cfg);
    gyrofmu_copy(cfg->source, path, sizeof cfg->source);
    f = fopen(cfg->source, "r");
    if (f == NULL) {
        snprintf(err, errlen, "cannot read the Python runtime configuration %s", cfg->source);
        return -1;
    }
    while (fgets(line, sizeof line, f) != NULL) {
        size_t n = strlen(line);
        while (n > 0 && (line[n - 1] == '\n' || line[n - 1] == '\r')) line[--n] = '\0';
        gyrofmu_config_line(cfg, line);
    }
    fclose(f);
    if (cfg->libpython[0] == '\0') {
        snprintf(err, errlen, "%s names no libpython", cfg->source);
        return -1;
    }
    return 0;
}

/* <resources>/gyrofmu_python.cfg: the configuration recorded at build time. */
static inline void gyrofmu_recorded_config_path(const char *resources, char *out, size_t cap) {
    snprintf(out, cap, "%s/%s", resources, GYROFMU_CONFIG_FILE);
}

/* Reads the configuration: the file named by GYRO_FMU_PYTHON_CONFIG if set, else
 * <resources>/gyrofmu_python.cfg. Returns 0 on success, else writes a message to err. */
static inline int gyrofmu_read_config(const char *resources, gyrofmu_config *cfg, char *err,
                                      size_t errlen) {
    const char *override = getenv(GYROFMU_CONFIG_ENV);
    char path[GYROFMU_PATH_MAX];
    if (override != NULL && override[0] != '\0') gyrofmu_copy(path, override, sizeof path);
    else gyrofmu_recorded_config_path(resources, path, sizeof path);
    return gyrofmu_read_config_file(path, cfg, err, errlen);
}

/* The resources directory of an FMU: the fmuResourceLocation URI if it names an existing
 * directory (file:/path, file:///path or file://localhost/path, %XX escapes decoded), else
 * <dir of the binary>/../../resources. */
static inline void gyrofmu_resources_dir(const char *uri, const char *binary_dir, char *out,
                                         size_t cap) {
    struct stat st;
    if (uri != NULL && strncmp(uri, "file:", 5) == 0) {
        const char *p = uri + 5;
        size_t n = 0;
        if (strncmp(p, "///", 3) == 0) p += 2;
        else if (strncmp(p, "//localhost/", 12) == 0) p += 11;
        while (*p != '\0' && n + 1 < cap) {
            if (p[0] == '%' && p[1] != '\0' && p[2] != '\0') {
                char hex[3] = {p[1], p[2], '\0'};
                out[n++] = (char)strtol(hex, NULL, 16);
                p += 3;
            } else {
                out[n++] = *p++;
            }
        }
        while (n > 1 && out[n - 1] == '/') n--;
        out[n] = '\0';
        if (stat(out, &st) == 0 && S_ISDIR(st.st_mode)) return;
    }
    snprintf(out, cap, "%s/../../resources", binary_dir);
}

#endif
