/* fin-calib: runs the paper's 864-gait table (optionally with backward twins) on the simulated plant, writes a CSV. */
#include <errno.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

#include "fin_calib_gait.h"
#include "fin_domain.h"
#include "host_config.h"

static const float STROKES[] = {0.0f, 15.0f, 25.0f, 32.5f, 40.0f, 55.0f};
static const float PITCHES[] = {0.0f, 15.0f, 25.0f, 32.0f, 38.0f, 55.0f};
static const float FREQS[] = {0.75f, 1.0f, 1.25f, 1.5f, 1.75f, 2.0f};
static const float OFFSETS[] = {-22.5f, 0.0f, 22.5f, 45.0f};
#define N_GAITS 864
#define MAX_SETS 32
#define MAX_CUSTOM 64

typedef struct {
    const char *material, *out;
    unsigned long long seed;
    int backward, limit, hinge_hz;
    const char *sets[MAX_SETS];
    int index[N_GAITS], n_index;  /* --index: only these gait indices (0..863) */
    float custom[MAX_CUSTOM][4];  /* --gait S,P,F,O: gaits outside the table (index -1 in the CSV) */
    int n_custom;
    int n_sets;
} args_t;

static int usage_error(const char *msg, const char *arg)
{
    fprintf(stderr, "fin-calib: %s%s%s (usage: fin-calib --material FILE.toml [--seed N] [--backward] "
                    "[--limit N | --index I,J,.. | --gait S,P,F,O ..] [--set key=value] -o OUT.csv | --hinge-hz)\n", msg, arg ? ": " : "", arg ? arg : "");
    return 2;
}

static int parse_uint(const char *s, unsigned long long *out)
{
    char *end = 0;
    errno = 0;
    if (s == 0 || *s == '\0' || *s == '-') return 0;
    *out = strtoull(s, &end, 10);
    return errno == 0 && *end == '\0';
}

static int parse_index(const char *s, args_t *a)
{
    char *end = 0;
    a->n_index = 0;
    for (const char *p = s; *p != '\0'; p = end + (*end == ',')) {
        errno = 0;
        long i = strtol(p, &end, 10);
        if (end == p || errno != 0 || i < 0 || i >= N_GAITS || (*end != ',' && *end != '\0') ||
            a->n_index >= N_GAITS)
            return 0;
        a->index[a->n_index++] = (int)i;
    }
    return a->n_index > 0;
}

static int parse_args(int argc, char **argv, args_t *a)
{
    memset(a, 0, sizeof *a);
    a->seed = 1;
    for (int i = 1; i < argc; i++) {
        const char *k = argv[i], *v = i + 1 < argc ? argv[i + 1] : 0;
        unsigned long long n = 0;
        if (strcmp(k, "--backward") == 0) { a->backward = 1; continue; }
        if (strcmp(k, "--hinge-hz") == 0) { a->hinge_hz = 1; continue; }
        if (v == 0) return usage_error("missing value after", k);
        if (strcmp(k, "--material") == 0) a->material = v;
        else if (strcmp(k, "-o") == 0 || strcmp(k, "--output") == 0) a->out = v;
        else if (strcmp(k, "--seed") == 0) { if (!parse_uint(v, &a->seed)) return usage_error("bad --seed", v); }
        else if (strcmp(k, "--limit") == 0) {
            if (!parse_uint(v, &n) || n == 0 || n > N_GAITS) return usage_error("bad --limit (1..864)", v);
            a->limit = (int)n;
        } else if (strcmp(k, "--index") == 0) {
            if (!parse_index(v, a)) return usage_error("bad --index (comma-separated gait indices 0..863)", v);
        } else if (strcmp(k, "--gait") == 0) {
            float *c = a->custom[a->n_custom];
            char tail = 0;
            if (a->n_custom >= MAX_CUSTOM || sscanf(v, "%f,%f,%f,%f%c", &c[0], &c[1], &c[2], &c[3], &tail) != 4 ||
                !(c[2] > 0.0f))
                return usage_error("bad --gait (stroke,pitch,frequency,offset)", v);
            a->n_custom++;
        } else if (strcmp(k, "--set") == 0) {
            if (a->n_sets >= MAX_SETS || strchr(v, '=') == 0) return usage_error("bad --set (key=value)", v);
            a->sets[a->n_sets++] = v;
        } else return usage_error("unknown argument", k);
        i++;
    }
    if (a->material == 0) return usage_error("--material is required", 0);
    if (a->out == 0 && !a->hinge_hz) return usage_error("-o OUT.csv is required", 0);
    return 0;
}

static int apply_sets(const args_t *a, fin_material_t *m)
{
    for (int i = 0; i < a->n_sets; i++) {
        char key[128];
        const char *eq = strchr(a->sets[i], '=');
        size_t n = (size_t)(eq - a->sets[i]);
        if (n >= sizeof key) return usage_error("key too long", a->sets[i]);
        memcpy(key, a->sets[i], n);
        key[n] = '\0';
        char *end = 0;
        double x = strtod(eq + 1, &end);
        if (end == eq + 1 || *end != '\0') return usage_error("bad --set value", a->sets[i]);
        if (fin_params_set_material(&m->m, key, x) != FIN_OK) return 2;
    }
    return 0;
}

static fin_gait_params_t gait_of(int idx, int dir)
{
    fin_gait_params_t g = {0};
    g.stroke_amplitude_deg = STROKES[idx / 144];
    g.pitch_amplitude_deg = PITCHES[(idx / 24) % 6];
    g.frequency_hz = FREQS[(idx / 4) % 6];
    g.stroke_pitch_offset_deg = OFFSETS[idx % 4];
    g.cycles = 10;
    g.direction = (uint8_t)dir;
    return g;
}

static void write_header(FILE *f)
{
    fputs("material,seed,index,direction,stroke_cmd_deg,pitch_cmd_deg,frequency_hz,offset_deg,attainable_eq1,"
          "stroke_amp_true_deg,pitch_amp_true_deg,stroke_amp_pot_deg,pitch_amp_pot_deg,thrust_mean_n,lift_mean_n,"
          "side_mean_n,power_mean_w,thrust_cycle_std_n,power_cycle_std_w,thrust_adc_mean_n,power_adc_mean_w,"
          "stroke_current_peak_a,pitch_current_peak_a,stroke_rate_peak_rad_s,pitch_rate_peak_rad_s,fom,stroke_power_mean_w,pitch_power_mean_w\n", f);
}

static void write_row(FILE *f, const char *mat, unsigned long long seed, int idx, const fin_gait_params_t *g,
                      const fin_calib_result_t *r)
{
    double fr = (double)g->frequency_hz;
    int att = fin_domain_attainable(fr, (double)g->stroke_amplitude_deg, (double)g->pitch_amplitude_deg);
    fprintf(f, "%s,%llu,%d,%s,%.1f,%.1f,%.2f,%.1f,%d,%.3f,%.3f,%.3f,%.3f,%.5f,%.5f,%.5f,%.4f,%.5f,%.4f,%.5f,%.4f,"
               "%.4f,%.4f,%.3f,%.3f,%.5f,%.4f,%.4f\n",
            mat, seed, idx, g->direction ? "backward" : "forward", (double)g->stroke_amplitude_deg,
            (double)g->pitch_amplitude_deg, fr, (double)g->stroke_pitch_offset_deg, att, r->stroke_amp_true_deg,
            r->pitch_amp_true_deg, r->stroke_amp_pot_deg, r->pitch_amp_pot_deg, r->thrust_n, r->lift_n, r->side_n,
            r->power_w, r->thrust_std_n, r->power_std_w, r->thrust_adc_n, r->power_adc_w, r->stroke_i_peak_a,
            r->pitch_i_peak_a, r->stroke_rate_peak, r->pitch_rate_peak, r->fom, r->stroke_power_w, r->pitch_power_w);
}

int main(int argc, char **argv)
{
    args_t a;
    int rc = parse_args(argc, argv, &a);
    if (rc != 0) return rc;
    static fin_material_t mat;
    if (fin_plant_load_material(a.material, &mat) != FIN_OK) return 1;
    if ((rc = apply_sets(&a, &mat)) != 0) return rc;
    /* the device configuration fin-sim and fin-bus give the core: the same controller runs every gait here */
    fin_device_config_t cfg;
    if (host_config_device(&mat, "fin-calib", "calib", &cfg) != FIN_OK || fin_calib_control_period_us(&cfg) == 0) {
        fprintf(stderr, "fin-calib: %s: no device configuration for the material\n", a.material);
        return 1;
    }
    static fin_plant_t plant;
    if (fin_plant_init(&plant, &mat, a.seed) != FIN_OK) {
        fprintf(stderr, "fin-calib: %s: parameters out of range for the plant\n", a.material);
        return 1;
    }
    if (a.hinge_hz) { /* the hinge's natural frequency in water (0 for a rigid fin), then exit */
        printf("%s hinge_natural_hz %.3f\n", mat.name, fin_hydro_hinge_natural_hz(&plant.hydro));
        return 0;
    }
    char tmp[4096];
    if (snprintf(tmp, sizeof tmp, "%s.tmp", a.out) >= (int)sizeof tmp) return usage_error("output path too long", a.out);
    FILE *f = fopen(tmp, "w");
    if (f == 0) {
        fprintf(stderr, "fin-calib: %s: cannot write (%s)\n", tmp, strerror(errno));
        return 1;
    }
    write_header(f);
    fin_calib_opts_t o = {10, 3, 7, (double)fin_calib_control_period_us(&cfg) * 1e-6, 0.2};
    int n = a.n_custom ? a.n_custom : (a.n_index ? a.n_index : (a.limit ? a.limit : N_GAITS));
    clock_t c0 = clock();
    double sim_s = 0.0; /* simulated seconds, tare included */
    for (int dir = 0; dir <= a.backward; dir++) {
        for (int k = 0; k < n; k++) {
            int i = a.n_custom ? -1 : (a.n_index ? a.index[k] : k);
            fin_gait_params_t g = gait_of(i < 0 ? 0 : i, dir);
            if (i < 0) {
                g.stroke_amplitude_deg = a.custom[k][0];
                g.pitch_amplitude_deg = a.custom[k][1];
                g.frequency_hz = a.custom[k][2];
                g.stroke_pitch_offset_deg = a.custom[k][3];
            }
            fin_calib_result_t r;
            fin_plant_init(&plant, &mat, a.seed);
            fin_plant_seed_noise(&plant, a.seed * 4096u + (unsigned long long)((i < 0 ? N_GAITS * 2 + k : i) + dir * N_GAITS));
            if (fin_calib_run_gait(&plant, &cfg, &g, &o, &r) != FIN_OK) {
                fprintf(stderr, "fin-calib: gait %d failed in the plant\n", i);
                fclose(f);
                remove(tmp);
                return 1;
            }
            sim_s += plant.time_s;
            write_row(f, mat.name, a.seed, i, &g, &r);
        }
    }
    if (fclose(f) != 0 || rename(tmp, a.out) != 0) {
        fprintf(stderr, "fin-calib: %s: cannot write (%s)\n", a.out, strerror(errno));
        return 1;
    }
    double cpu_s = (double)(clock() - c0) / CLOCKS_PER_SEC;
    fprintf(stderr, "fin-calib: %s: %d gaits in %.2f s CPU (%.0f s simulated, %.0fx real time) -> %s\n", mat.name,
            n * (1 + a.backward), cpu_s, sim_s, cpu_s > 0.0 ? sim_s / cpu_s : 0.0, a.out);
    return 0;
}
