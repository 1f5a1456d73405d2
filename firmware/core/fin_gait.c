/* Gait generator: raised-cosine ramp-in, N steady sinusoidal cycles, smooth (Hermite) ramp-out; time is passed in. */
#include "fin_gait.h"

#include <math.h>

#define GAIT_PI 3.14159265358979323846
#define DEG2RAD (GAIT_PI / 180.0)

/* Zero of the stroke-pitch offset (SPO): at SPO 0 the pitch leads the stroke by a quarter cycle (the feathering
 * gait: plate flattest at mid-stroke, where it moves fastest), so delta = 90 deg + SPO (+ 180 deg backward).
 * The one place in the firmware that fixes the paper's undefined SPO zero; docs/architecture.md, "Kinematics and
 * the meaning of the stroke-pitch offset"; Python twin: analysis.gait_space.PITCH_LEAD_AT_ZERO_SPO_DEG. */
#define FIN_GAIT_PITCH_LEAD_AT_ZERO_SPO_DEG 90.0

static int param_ok(const fin_gait_params_t *p)
{
    if (!(p->frequency_hz > 0.0f && p->frequency_hz <= FIN_GAIT_MAX_FREQUENCY_HZ)) return 0;
    if (!(p->stroke_amplitude_deg >= 0.0f && p->stroke_amplitude_deg <= FIN_GAIT_MAX_AMPLITUDE_DEG)) return 0;
    if (!(p->pitch_amplitude_deg >= 0.0f && p->pitch_amplitude_deg <= FIN_GAIT_MAX_AMPLITUDE_DEG)) return 0;
    if (!(p->stroke_pitch_offset_deg >= -360.0f && p->stroke_pitch_offset_deg <= 360.0f)) return 0;
    if (p->direction > FIN_GAIT_BACKWARD) return 0;
    if (!(p->ramp_cycles <= 100.0f)) return 0; /* also rejects NaN */
    return 1;
}

static double ramp_cycles_of(const fin_gait_params_t *p)
{
    return p->ramp_cycles > 0.0f ? (double)p->ramp_cycles : (double)FIN_GAIT_DEFAULT_RAMP_CYCLES;
}

fin_status_t fin_gait_duration_us(const fin_gait_params_t *p, uint64_t *out_us)
{
    if (p == 0 || out_us == 0 || !param_ok(p)) return FIN_ERR_ARG;
    if (p->cycles == 0) {
        *out_us = 0;
        return FIN_OK;
    }
    double period = 1.0 / (double)p->frequency_hz;
    double total = (2.0 * ramp_cycles_of(p) + (double)p->cycles) * period;
    *out_us = (uint64_t)ceil(total * 1e6);
    return FIN_OK;
}

fin_status_t fin_gait_start(fin_gait_t *g, const fin_gait_params_t *p, uint64_t t_us)
{
    if (g == 0 || p == 0 || !param_ok(p)) return FIN_ERR_ARG;
    g->p = *p;
    g->t_start_us = t_us;
    g->omega = 2.0 * GAIT_PI * (double)p->frequency_hz;
    g->delta = (FIN_GAIT_PITCH_LEAD_AT_ZERO_SPO_DEG + (double)p->stroke_pitch_offset_deg) * DEG2RAD +
               (p->direction == FIN_GAIT_BACKWARD ? GAIT_PI : 0.0);
    g->ramp_s = ramp_cycles_of(p) / (double)p->frequency_hz;
    g->stopping = p->cycles > 0 ? 1u : 0u;
    g->stop_tau_s = g->ramp_s + (double)p->cycles / (double)p->frequency_hz;
    g->stop_env = 1.0;
    g->stop_env_rate = 0.0;
    g->phase = FIN_GAIT_RAMP_IN;
    g->last_cycle = 0;
    g->last_phase = FIN_GAIT_RAMP_IN;
    return FIN_OK;
}

/* Envelope and its time derivative before any ramp-out (raised cosine, then 1). */
static void envelope_in(const fin_gait_t *g, double tau, double *e, double *de)
{
    if (tau < g->ramp_s) {
        double k = GAIT_PI / g->ramp_s;
        *e = 0.5 * (1.0 - cos(k * tau));
        *de = 0.5 * k * sin(k * tau);
    } else {
        *e = 1.0;
        *de = 0.0;
    }
}

/* Cubic Hermite from (stop_env, stop_env_rate) to (0, 0) over one ramp length. */
static void envelope_out(const fin_gait_t *g, double s, double *e, double *de)
{
    double T = g->ramp_s;
    double u = s / T;
    double e0 = g->stop_env, d0 = g->stop_env_rate;
    *e = e0 * (2.0 * u * u * u - 3.0 * u * u + 1.0) + T * d0 * (u * u * u - 2.0 * u * u + u);
    *de = (e0 * (6.0 * u * u - 6.0 * u) + T * d0 * (3.0 * u * u - 4.0 * u + 1.0)) / T;
}

static double tau_of(const fin_gait_t *g, uint64_t t_us)
{
    return t_us > g->t_start_us ? (double)(t_us - g->t_start_us) * 1e-6 : 0.0;
}

fin_status_t fin_gait_stop(fin_gait_t *g, uint64_t t_us)
{
    if (g == 0) return FIN_ERR_ARG;
    if (g->phase == FIN_GAIT_IDLE || g->phase == FIN_GAIT_DONE) return FIN_ERR_STATE;
    double tau = tau_of(g, t_us);
    if (g->stopping && tau >= g->stop_tau_s) return FIN_OK; /* already ramping out */
    double e, de;
    envelope_in(g, tau, &e, &de);
    g->stop_tau_s = tau;
    g->stop_env = e;
    g->stop_env_rate = de;
    g->stopping = 1u;
    return FIN_OK;
}

static uint16_t steady_cycle(const fin_gait_t *g, double tau)
{
    if (tau < g->ramp_s) return 0;
    double k = floor((tau - g->ramp_s) * (double)g->p.frequency_hz) + 1.0;
    if (k > 65535.0) k = 65535.0;
    return (uint16_t)k;
}

static void fill(fin_gait_t *g, double tau, double e, double de, fin_gait_setpoint_t *out)
{
    double psi = g->omega * (tau - g->ramp_s);
    double as = (double)g->p.stroke_amplitude_deg, ap = (double)g->p.pitch_amplitude_deg;
    double ss = sin(psi), cs = cos(psi);
    double sp = sin(psi + g->delta), cp = cos(psi + g->delta);
    out->stroke_deg = (float)(e * as * ss);
    out->pitch_deg = (float)(e * ap * sp);
    out->stroke_rate_dps = (float)(de * as * ss + e * as * g->omega * cs);
    out->pitch_rate_dps = (float)(de * ap * sp + e * ap * g->omega * cp);
    double frac = psi / (2.0 * GAIT_PI);
    frac -= floor(frac);
    out->cycle_fraction = (float)frac;
}

fin_status_t fin_gait_eval(fin_gait_t *g, uint64_t t_us, fin_gait_setpoint_t *out)
{
    if (g == 0 || out == 0) return FIN_ERR_ARG;
    *out = (fin_gait_setpoint_t){0};
    out->phase = g->phase;
    if (g->phase == FIN_GAIT_IDLE) return FIN_OK;
    if (g->phase == FIN_GAIT_DONE) {
        out->done = 1u;
        out->cycle = g->last_cycle;
        return FIN_OK;
    }
    double tau = tau_of(g, t_us), e, de;
    uint16_t cycle;
    if (g->stopping && tau >= g->stop_tau_s) {
        double s = tau - g->stop_tau_s;
        uint16_t c0 = steady_cycle(g, g->stop_tau_s - 1e-9);
        if (g->p.cycles > 0 && c0 > g->p.cycles) c0 = g->p.cycles;
        cycle = (uint16_t)(c0 + 1u);
        if (s >= g->ramp_s) {
            g->phase = FIN_GAIT_DONE;
            g->last_cycle = cycle;
            out->phase = FIN_GAIT_DONE;
            out->cycle = cycle;
            out->done = 1u;
            return FIN_OK;
        }
        envelope_out(g, s, &e, &de);
        g->phase = FIN_GAIT_RAMP_OUT;
    } else {
        envelope_in(g, tau, &e, &de);
        cycle = steady_cycle(g, tau);
        g->phase = cycle == 0 ? FIN_GAIT_RAMP_IN : FIN_GAIT_STEADY;
    }
    fill(g, tau, e, de, out);
    out->phase = g->phase;
    out->cycle = cycle;
    out->cycle_boundary = (cycle != g->last_cycle || g->phase != g->last_phase) && cycle != 0 ? 1u : 0u;
    g->last_cycle = cycle;
    g->last_phase = g->phase;
    return FIN_OK;
}
