/* One calibration gait: the device's controller (pots -> PID -> plant), cycle statistics over the analysis window. */
#include "fin_calib_gait.h"

#include <math.h>
#include <string.h>

#include "fin_domain.h"

#define CG_PI 3.14159265358979323846
#define MAX_CYCLES 64

typedef struct {
    double t_sum[MAX_CYCLES], p_sum[MAX_CYCLES];
    long n[MAX_CYCLES];
    double smin[2], smax[2], pmin[2], pmax[2];   /* [true, pot] stroke and pitch extrema */
    double thr_adc, pow_adc, tare[3];
    long n_adc;
} acc_t;

static double nominal(uint16_t c, double zero, double per)
{
    return ((double)c - zero) * per;
}

/* Channel `ch`'s counts in units with the nominal scaling (FIN_NOMINAL_*, generated from domain/channels.toml). */
#define NOMINAL(ch, counts) nominal((counts), FIN_NOMINAL_##ch##_ZERO_COUNTS, FIN_NOMINAL_##ch##_PER_COUNT)
static const double LOAD_ZERO[3] = {FIN_NOMINAL_LOAD_X_ZERO_COUNTS, FIN_NOMINAL_LOAD_Y_ZERO_COUNTS,
                                    FIN_NOMINAL_LOAD_Z_ZERO_COUNTS};
static const double LOAD_PER[3] = {FIN_NOMINAL_LOAD_X_PER_COUNT, FIN_NOMINAL_LOAD_Y_PER_COUNT,
                                   FIN_NOMINAL_LOAD_Z_PER_COUNT};

/* The controller exactly as fin_device_init builds it from the device configuration: both PIDs run at the control
   period, the pots are scaled by cfg->calib (core/fin_device.c, core/fin_control.c). */
static fin_status_t make_control(fin_control_t *c, const fin_device_config_t *cfg)
{
    fin_pid_config_t ps = cfg->pid_stroke, pp = cfg->pid_pitch;
    ps.dt_s = pp.dt_s = (float)fin_calib_control_period_us(cfg) * 1e-6f;
    return fin_control_init(c, &cfg->calib, &ps, &pp);
}

uint32_t fin_calib_control_period_us(const fin_device_config_t *cfg)
{
    return cfg != 0 && cfg->control_rate_hz > 0 ? 1000000u / cfg->control_rate_hz : 0u;
}

static void tare(fin_plant_t *pl, const fin_calib_opts_t *o, acc_t *a)
{
    long n = (long)(o->tare_s / o->dt_s);
    uint16_t adc[FIN_ADC_CHANNELS];
    for (long i = 0; i < n; i++) {
        fin_plant_step(pl, o->dt_s);
        fin_plant_read_adc(pl, adc);
        for (int k = 0; k < 3; k++) a->tare[k] += nominal(adc[FIN_ADC_LOAD_X + k], LOAD_ZERO[k], LOAD_PER[k]);
    }
    for (int k = 0; k < 3; k++) a->tare[k] = n > 0 ? a->tare[k] / (double)n : 0.0;
}

static void extrema(double *mn, double *mx, double v)
{
    if (v < *mn) *mn = v;
    if (v > *mx) *mx = v;
}

static void accumulate(acc_t *a, fin_plant_t *pl, const uint16_t *adc, int cyc, fin_calib_result_t *r)
{
    fin_plant_truth_t t;
    fin_plant_truth(pl, &t);
    a->t_sum[cyc] += t.thrust_n;
    a->p_sum[cyc] += t.power_w;
    a->n[cyc]++;
    extrema(&a->smin[0], &a->smax[0], t.stroke_deg);
    extrema(&a->pmin[0], &a->pmax[0], t.pitch_deg);
    extrema(&a->smin[1], &a->smax[1], NOMINAL(STROKE_POT, adc[FIN_ADC_STROKE_POT]));
    extrema(&a->pmin[1], &a->pmax[1], NOMINAL(PITCH_POT, adc[FIN_ADC_PITCH_POT]));
    r->stroke_power_w += t.supply_v * t.stroke_current_a;
    r->pitch_power_w += t.supply_v * t.pitch_current_a;
    r->lift_n += t.lift_n;
    r->side_n += t.side_n;
    a->thr_adc += NOMINAL(LOAD_X, adc[FIN_ADC_LOAD_X]) - a->tare[0];
    double v = NOMINAL(SUPPLY, adc[FIN_ADC_SUPPLY]);
    double is = NOMINAL(STROKE_CURRENT, adc[FIN_ADC_STROKE_CURRENT]);
    double ip = NOMINAL(PITCH_CURRENT, adc[FIN_ADC_PITCH_CURRENT]);
    a->pow_adc += v * (is + ip);
    a->n_adc++;
    r->stroke_i_peak_a = fmax(r->stroke_i_peak_a, fabs(t.stroke_current_a));
    r->pitch_i_peak_a = fmax(r->pitch_i_peak_a, fabs(t.pitch_current_a));
    r->stroke_rate_peak = fmax(r->stroke_rate_peak, fabs(t.stroke_rate_rad_s));
    r->pitch_rate_peak = fmax(r->pitch_rate_peak, fabs(t.pitch_rate_rad_s));
}

static void reduce(acc_t *a, const fin_calib_opts_t *o, double freq, fin_calib_result_t *r)
{
    int nc = 0;
    double tm[MAX_CYCLES], pm[MAX_CYCLES], ts = 0.0, ps = 0.0;
    for (int c = o->first; c <= o->last; c++) {
        if (a->n[c] == 0) continue;
        tm[nc] = a->t_sum[c] / (double)a->n[c];
        pm[nc] = a->p_sum[c] / (double)a->n[c];
        ts += tm[nc];
        ps += pm[nc];
        nc++;
    }
    if (nc == 0) return;
    r->thrust_n = ts / nc;
    r->power_w = ps / nc;
    double vt = 0.0, vp = 0.0;
    for (int c = 0; c < nc; c++) {
        vt += (tm[c] - r->thrust_n) * (tm[c] - r->thrust_n);
        vp += (pm[c] - r->power_w) * (pm[c] - r->power_w);
    }
    r->thrust_std_n = nc > 1 ? sqrt(vt / (nc - 1)) : 0.0;
    r->power_std_w = nc > 1 ? sqrt(vp / (nc - 1)) : 0.0;
    r->stroke_power_w /= (double)a->n_adc;
    r->pitch_power_w /= (double)a->n_adc;
    r->lift_n /= (double)a->n_adc;
    r->side_n /= (double)a->n_adc;
    r->thrust_adc_n = a->thr_adc / (double)a->n_adc;
    r->power_adc_w = a->pow_adc / (double)a->n_adc;
    r->stroke_amp_true_deg = 0.5 * (a->smax[0] - a->smin[0]);
    r->pitch_amp_true_deg = 0.5 * (a->pmax[0] - a->pmin[0]);
    r->stroke_amp_pot_deg = 0.5 * (a->smax[1] - a->smin[1]);
    r->pitch_amp_pot_deg = 0.5 * (a->pmax[1] - a->pmin[1]);
    double v = 2.0 * CG_PI * (4.0 * r->stroke_amp_pot_deg / 360.0) * 0.18125 * freq;
    r->fom = r->power_w > 1e-9 ? r->thrust_n * v / r->power_w : 0.0;
}

fin_status_t fin_calib_run_gait(fin_plant_t *pl, const fin_device_config_t *cfg, const fin_gait_params_t *gp,
                                const fin_calib_opts_t *o, fin_calib_result_t *res)
{
    if (pl == 0 || cfg == 0 || gp == 0 || o == 0 || res == 0 || o->last >= MAX_CYCLES || o->first < 1 ||
        o->last < o->first || !(o->dt_s > 0.0))
        return FIN_ERR_ARG;
    uint64_t dt_us = (uint64_t)llround(o->dt_s * 1e6);
    if (dt_us != fin_calib_control_period_us(cfg)) return FIN_ERR_ARG; /* one plant step per control step */
    fin_gait_t g;
    fin_control_t ctl;
    fin_status_t st = fin_gait_start(&g, gp, 0);
    if (st == FIN_OK) st = make_control(&ctl, cfg);
    if (st != FIN_OK) return st;
    acc_t a;
    memset(&a, 0, sizeof a);
    memset(res, 0, sizeof *res);
    for (int k = 0; k < 2; k++) a.smin[k] = a.pmin[k] = 1e9, a.smax[k] = a.pmax[k] = -1e9;
    tare(pl, o, &a);
    uint16_t adc[FIN_ADC_CHANNELS];
    fin_gait_setpoint_t sp;
    fin_plant_read_adc(pl, adc);
    for (uint64_t t = 0;; t += dt_us) {
        fin_gait_eval(&g, t, &sp);
        if (sp.done) break;
        float vs = 0.0f, vp = 0.0f;
        st = fin_control_step(&ctl, &sp, adc, &vs, &vp);
        if (st != FIN_OK) return st;
        fin_plant_set_drive(pl, vs, vp);
        st = fin_plant_step(pl, o->dt_s);
        if (st != FIN_OK) return st;
        fin_plant_read_adc(pl, adc); /* sampled at the end of the step; the next control step uses it too */
        if (sp.phase == FIN_GAIT_STEADY && sp.cycle >= o->first && sp.cycle <= o->last)
            accumulate(&a, pl, adc, sp.cycle, res);
    }
    reduce(&a, o, (double)gp->frequency_hz, res);
    return FIN_OK;
}
