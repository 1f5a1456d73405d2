/* Flat-TOML reader for plant parameter files: numbers only, unknown or missing keys are errors naming the key. */
#include "fin_params.h"

#include <ctype.h>
#include <errno.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#define FIN_MAX_KEYS 96

#define FIN_KEY_ENTRY(T, k) {#k, offsetof(T, k)},
#define FIN_MAT_ENTRY(k) FIN_KEY_ENTRY(fin_material_params_t, k)
#define FIN_SEN_ENTRY(k) FIN_KEY_ENTRY(fin_sensor_params_t, k)
static const fin_param_key_t material_keys[] = {FIN_MATERIAL_KEYS(FIN_MAT_ENTRY)};
static const fin_param_key_t sensor_keys[] = {FIN_SENSOR_KEYS(FIN_SEN_ENTRY)};

static char *trim(char *s)
{
    while (isspace((unsigned char)*s)) s++;
    size_t n = strlen(s);
    while (n > 0 && isspace((unsigned char)s[n - 1])) s[--n] = '\0';
    return s;
}

static long find_key(const fin_param_key_t *keys, size_t n, const char *k)
{
    for (size_t i = 0; i < n; i++)
        if (strcmp(keys[i].key, k) == 0) return (long)i;
    return -1;
}

static fin_status_t parse_line(const char *path, int ln, char *line, const fin_param_key_t *keys, size_t n,
                               void *base, unsigned char *seen)
{
    char *hash = strchr(line, '#');
    if (hash) *hash = '\0';
    char *s = trim(line);
    if (*s == '\0') return FIN_OK;
    char *eq = strchr(s, '=');
    if (eq == 0 || *s == '[') {
        fprintf(stderr, "fin-sim: %s:%d: expected `key = number` (flat TOML, no tables)\n", path, ln);
        return FIN_ERR_ARG;
    }
    *eq = '\0';
    char *k = trim(s), *v = trim(eq + 1), *end = 0;
    if (strcmp(k, "label") == 0 && *v == '"') return FIN_OK; /* a material's name for people (domain.materials) */
    long idx = find_key(keys, n, k);
    if (idx < 0) {
        fprintf(stderr, "fin-sim: %s:%d: unknown key '%s'\n", path, ln, k);
        return FIN_ERR_ARG;
    }
    errno = 0;
    double x = strtod(v, &end);
    if (end == v || *trim(end) != '\0' || errno != 0 || !isfinite(x)) {
        fprintf(stderr, "fin-sim: %s:%d: key '%s': '%s' is not a finite number\n", path, ln, k, v);
        return FIN_ERR_ARG;
    }
    if (seen[idx]) {
        fprintf(stderr, "fin-sim: %s:%d: key '%s' given twice\n", path, ln, k);
        return FIN_ERR_ARG;
    }
    seen[idx] = 1;
    memcpy((char *)base + keys[idx].offset, &x, sizeof x);
    return FIN_OK;
}

fin_status_t fin_params_load(const char *path, const fin_param_key_t *keys, size_t n_keys, void *base)
{
    if (path == 0 || keys == 0 || base == 0 || n_keys > FIN_MAX_KEYS) return FIN_ERR_ARG;
    FILE *f = fopen(path, "r");
    if (f == 0) {
        fprintf(stderr, "fin-sim: %s: cannot open (%s)\n", path, strerror(errno));
        return FIN_ERR_IO;
    }
    unsigned char seen[FIN_MAX_KEYS] = {0};
    char line[512];
    int ln = 0;
    fin_status_t st = FIN_OK;
    while (st == FIN_OK && fgets(line, sizeof line, f) != 0) {
        ln++;
        st = parse_line(path, ln, line, keys, n_keys, base, seen);
    }
    fclose(f);
    for (size_t i = 0; st == FIN_OK && i < n_keys; i++) {
        if (!seen[i]) {
            fprintf(stderr, "fin-sim: %s: missing key '%s'\n", path, keys[i].key);
            st = FIN_ERR_ARG;
        }
    }
    return st;
}

fin_status_t fin_params_load_sensors(const char *path, fin_sensor_params_t *out)
{
    return fin_params_load(path, sensor_keys, sizeof sensor_keys / sizeof sensor_keys[0], out);
}

fin_status_t fin_params_load_material(const char *path, fin_material_params_t *out)
{
    return fin_params_load(path, material_keys, sizeof material_keys / sizeof material_keys[0], out);
}

fin_status_t fin_params_set_material(fin_material_params_t *m, const char *key, double value)
{
    if (m == 0 || key == 0 || !isfinite(value)) return FIN_ERR_ARG;
    long idx = find_key(material_keys, sizeof material_keys / sizeof material_keys[0], key);
    if (idx < 0) {
        fprintf(stderr, "fin-sim: unknown material key '%s'\n", key);
        return FIN_ERR_ARG;
    }
    memcpy((char *)m + material_keys[idx].offset, &value, sizeof value);
    return FIN_OK;
}
