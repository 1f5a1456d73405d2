/* Simulated calibration fixture: clamps the fin at reference angles, unpowers the bridges, hangs static loads. */
#include "fin_fixture.h"

#include <math.h>

#define FX_DEG2RAD (3.14159265358979323846 / 180.0)
#define FX_MAX_DEG 90.0
#define FX_MAX_N 10.0

fin_status_t fin_fixture_init(fin_fixture_t *f, const fin_plant_t *p)
{
    if (f == 0 || p == 0) return FIN_ERR_ARG;
    *f = (fin_fixture_t){0};
    f->quiescent_a = p->m.m.quiescent_a;
    return FIN_OK;
}

static bool within(double x, double lim)
{
    return isfinite(x) && fabs(x) <= lim;
}

/* The fin clamped at the pose: no motion, hence no flow and no low-speed hydrodynamic jitter on it. */
static void clamp_pose(const fin_fixture_t *f, fin_plant_t *p)
{
    const double deg[2] = {f->stroke_deg, f->pitch_deg};
    for (int k = 0; k < 2; k++) {
        p->servo[k].angle = deg[k] * FX_DEG2RAD;
        p->servo[k].rate = 0.0;
        p->servo[k].acc = 0.0;
        p->jitter[k] = 0.0;
    }
}

fin_status_t fin_fixture_apply(fin_fixture_t *f, fin_plant_t *p, uint8_t op, double stroke_deg, double pitch_deg,
                               const double force_n[3], bool motors_off)
{
    if (f == 0 || p == 0 || force_n == 0) return FIN_ERR_ARG;
    switch (op) {
    case FIN_FIXTURE_POSE:
        if (!within(stroke_deg, FX_MAX_DEG) || !within(pitch_deg, FX_MAX_DEG)) return FIN_ERR_RANGE;
        f->pose = true;
        f->motors_off = true;
        f->stroke_deg = stroke_deg;
        f->pitch_deg = pitch_deg;
        clamp_pose(f, p);
        break;
    case FIN_FIXTURE_MASS:
        for (int a = 0; a < 3; a++)
            if (!within(force_n[a], FX_MAX_N)) return FIN_ERR_RANGE;
        for (int a = 0; a < 3; a++) f->force_n[a] = force_n[a];
        f->motors_off = f->pose || motors_off;
        break;
    case FIN_FIXTURE_RELEASE:
        *f = (fin_fixture_t){.quiescent_a = f->quiescent_a};
        break;
    default:
        return FIN_ERR_RANGE;
    }
    p->m.m.quiescent_a = f->motors_off ? 0.0 : f->quiescent_a;
    return FIN_OK;
}

fin_status_t fin_fixture_step(const fin_fixture_t *f, fin_plant_t *p, double dt_s)
{
    if (f == 0 || p == 0) return FIN_ERR_ARG;
    if (f->motors_off) p->servo[0].v_cmd = p->servo[1].v_cmd = 0.0;
    if (f->pose) clamp_pose(f, p);
    fin_status_t st = fin_plant_step(p, dt_s);
    if (f->pose) clamp_pose(f, p);
    return st;
}

fin_status_t fin_fixture_read_adc(const fin_fixture_t *f, fin_plant_t *p, uint16_t out[FIN_ADC_CHANNELS])
{
    if (f == 0 || p == 0 || out == 0) return FIN_ERR_ARG;
    for (int a = 0; a < 3; a++) p->sensors.mount_pos[a] += f->force_n[a];
    fin_status_t st = fin_plant_read_adc(p, out);
    for (int a = 0; a < 3; a++) p->sensors.mount_pos[a] -= f->force_n[a];
    return st;
}
