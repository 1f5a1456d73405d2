/* Simulated fin plant: couples the blade-element fin, the two servos and the sensor board at a fixed step. */
#include "fin_plant.h"

#include <math.h>
#include <stdio.h>
#include <string.h>

#define PL_PI 3.14159265358979323846
#define RAD2DEG (180.0 / PL_PI)
#define MAX_SUBSTEP_S 0.001
#define JITTER_TAU_S 0.05

static void stem_of(const char *path, char *name, size_t n)
{
    const char *base = strrchr(path, '/');
    base = base ? base + 1 : path;
    size_t len = strcspn(base, ".");
    if (len >= n) len = n - 1;
    memcpy(name, base, len);
    name[len] = '\0';
}

fin_status_t fin_plant_load_material(const char *path, fin_material_t *out)
{
    if (path == 0 || out == 0) return FIN_ERR_ARG;
    *out = (fin_material_t){0};
    fin_status_t st = fin_params_load_material(path, &out->m);
    if (st != FIN_OK) return st;
    char sensors[1024];
    const char *slash = strrchr(path, '/');
    int dir_len = slash ? (int)(slash - path) : 1;
    const char *dir = slash ? path : ".";
    if (snprintf(sensors, sizeof sensors, "%.*s/../sensors.toml", dir_len, dir) >= (int)sizeof sensors)
        return FIN_ERR_NOSPACE;
    st = fin_params_load_sensors(sensors, &out->s);
    if (st != FIN_OK) return st;
    stem_of(path, out->name, sizeof out->name);
    return FIN_OK;
}

fin_status_t fin_plant_init(fin_plant_t *p, const fin_material_t *m, uint64_t seed)
{
    if (p == 0 || m == 0) return FIN_ERR_ARG;
    memset(p, 0, sizeof *p);
    p->m = *m;
    const fin_material_params_t *mp = &p->m.m;
    fin_status_t st = fin_hydro_init(&p->hydro, mp);
    if (st != FIN_OK) return st;
    double j_pitch = mp->pitch_j + (p->hydro.flexible ? 0.0 : p->hydro.j_pitch_extra);
    st = fin_servo_init(&p->servo[0], mp->stroke_km, mp->stroke_r_ohm, mp->stroke_eff,
                        mp->stroke_j + mp->stroke_arm_j + p->hydro.j_stroke_extra, mp->stroke_inl_a,
                        mp->stroke_wnl_rad_s, mp->stroke_coulomb_frac);
    if (st == FIN_OK)
        st = fin_servo_init(&p->servo[1], mp->pitch_km, mp->pitch_r_ohm, mp->pitch_eff, j_pitch, mp->pitch_inl_a,
                            mp->pitch_wnl_rad_s, mp->pitch_coulomb_frac);
    if (st != FIN_OK) return st;
    p->servo[0].supply_sinks = p->servo[1].supply_sinks = mp->supply_sinks_current > 0.5;
    p->servo[0].i_limit = mp->stroke_i_limit_a;
    p->servo[1].i_limit = mp->pitch_i_limit_a;
    fin_rng_t board;
    fin_rng_seed(&board, seed ^ 0xB0A4Du);
    st = fin_sensors_init(&p->sensors, &p->m.s, &board);
    if (st != FIN_OK) return st;
    fin_rng_seed(&p->rng, seed);
    p->supply_v = mp->supply_v;
    p->force_scale = 1.0;
    return FIN_OK;
}

fin_status_t fin_plant_seed_noise(fin_plant_t *p, uint64_t stream)
{
    if (p == 0) return FIN_ERR_ARG;
    fin_rng_seed(&p->rng, stream * 0x9E3779B97F4A7C15ull + 0x5EEDu);
    return FIN_OK;
}

fin_status_t fin_plant_set_drive(fin_plant_t *p, float v_stroke, float v_pitch)
{
    if (p == 0 || !isfinite(v_stroke) || !isfinite(v_pitch)) return FIN_ERR_ARG;
    double lim = p->m.m.supply_v;
    p->servo[0].v_cmd = fmax(-lim, fmin(lim, (double)v_stroke));
    p->servo[1].v_cmd = fmax(-lim, fmin(lim, (double)v_pitch));
    return FIN_OK;
}

/* Cycle-to-cycle variability (new factor at each upward stroke zero crossing) and low-speed jitter. */
static void update_noise(fin_plant_t *p, double dt)
{
    const fin_material_params_t *mp = &p->m.m;
    double phi = p->servo[0].angle;
    if (p->prev_phi < 0.0 && phi >= 0.0)
        p->force_scale = 1.0 + mp->cycle_variability * fmax(-3.0, fmin(3.0, fin_rng_normal(&p->rng)));
    p->prev_phi = phi;
    double tip = fabs(p->servo[0].rate) * mp->r_tip_m;
    p->tip_speed_filt += (dt / 0.5) * (tip - p->tip_speed_filt);
    double sigma = mp->low_speed_jitter_n * exp(-p->tip_speed_filt / mp->low_speed_ref_m_s);
    double a = dt / JITTER_TAU_S;
    for (int k = 0; k < 2; k++)
        p->jitter[k] += -a * p->jitter[k] + sigma * sqrt(2.0 * a) * fin_rng_normal(&p->rng);
}

static void sensor_inputs(const fin_plant_t *p, fin_sensor_in_t *in)
{
    in->stroke_deg = p->servo[0].angle * RAD2DEG;
    in->pitch_deg = p->servo[1].angle * RAD2DEG;
    for (int a = 0; a < 3; a++) in->force[a] = p->forces[a];
    for (int k = 0; k < 2; k++) {
        in->i_supply[k] = p->servo[k].i_supply + p->m.m.quiescent_a;
        in->duty[k] = fabs(p->servo[k].v_cmd) / p->supply_v;
    }
    in->supply_v = p->supply_v;
}

static fin_status_t substep(fin_plant_t *p, double dt)
{
    fin_hydro_in_t hin = {p->servo[0].angle, p->servo[0].rate, p->servo[0].acc,
                          p->servo[1].angle, p->servo[1].rate, p->servo[1].acc, p->force_scale};
    fin_hydro_out_t h;
    fin_status_t st = fin_hydro_step(&p->hydro, &hin, dt, &h);
    if (st != FIN_OK) return st;
    const fin_material_params_t *mp = &p->m.m;
    /* added mass resists only the plate-normal acceleration: stroke inertia follows the plate angle (implicit) */
    p->servo[0].j = mp->stroke_j + mp->stroke_arm_j + fin_hydro_stroke_inertia(&p->hydro, p->servo[1].angle);
    double i_total = p->servo[0].i_supply + p->servo[1].i_supply + 2.0 * mp->quiescent_a;
    p->supply_v = mp->supply_v - mp->source_r_ohm * i_total;
    if (p->supply_v < 0.5) p->supply_v = 0.5;
    st = fin_servo_step(&p->servo[0], h.tau_stroke, p->supply_v, dt);
    if (st == FIN_OK) st = fin_servo_step(&p->servo[1], h.tau_pitch, p->supply_v, dt);
    if (st != FIN_OK) return st;
    update_noise(p, dt);
    p->forces[0] = h.fx + p->jitter[0];
    p->forces[1] = h.lift + p->jitter[1];
    p->forces[2] = h.side;
    fin_sensor_in_t sin_;
    sensor_inputs(p, &sin_);
    p->time_s += dt;
    return fin_sensors_step(&p->sensors, &sin_, dt, &p->rng);
}

fin_status_t fin_plant_step(fin_plant_t *p, double dt_s)
{
    if (p == 0 || !(dt_s > 0.0) || dt_s > 1.0) return FIN_ERR_ARG;
    int n = (int)ceil(dt_s / MAX_SUBSTEP_S - 1e-9);
    double h = dt_s / (double)n;
    for (int i = 0; i < n; i++) {
        fin_status_t st = substep(p, h);
        if (st != FIN_OK) return st;
    }
    return FIN_OK;
}

fin_status_t fin_plant_read_adc(fin_plant_t *p, uint16_t out[FIN_ADC_CHANNELS])
{
    if (p == 0 || out == 0) return FIN_ERR_ARG;
    fin_sensor_in_t in;
    sensor_inputs(p, &in);
    return fin_sensors_sample(&p->sensors, &in, &p->rng, out);
}

fin_status_t fin_plant_truth(const fin_plant_t *p, fin_plant_truth_t *t)
{
    if (p == 0 || t == 0) return FIN_ERR_ARG;
    double q = p->m.m.quiescent_a;
    t->stroke_deg = p->servo[0].angle * RAD2DEG;
    t->pitch_deg = p->servo[1].angle * RAD2DEG;
    t->stroke_rate_rad_s = p->servo[0].rate;
    t->pitch_rate_rad_s = p->servo[1].rate;
    t->thrust_n = p->forces[0];
    t->lift_n = p->forces[1];
    t->side_n = p->forces[2];
    t->stroke_current_a = p->servo[0].i_supply + q;
    t->pitch_current_a = p->servo[1].i_supply + q;
    t->stroke_motor_a = p->servo[0].i_motor;
    t->pitch_motor_a = p->servo[1].i_motor;
    t->supply_v = p->supply_v;
    t->power_w = p->supply_v * (t->stroke_current_a + t->pitch_current_a);
    t->time_s = p->time_s;
    return FIN_OK;
}
