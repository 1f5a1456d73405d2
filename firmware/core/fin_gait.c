/* Gait generator: raised-cosine ramp-in, steady cycles, retargets blended at cycle boundaries, Hermite ramp-out. */
#include "fin_gait.h"

#include <math.h>

#define GAIT_PI 3.14159265358979323846
#define DEG2RAD (GAIT_PI / 180.0)

/* Zero of the stroke-pitch offset (SPO): at SPO 0 the pitch leads the stroke by a quarter cycle (the feathering
 * gait: plate flattest at mid-stroke, where it moves fastest), so delta = 90 deg + SPO (+ 180 deg backward).
 * The one place in the firmware that fixes the paper's undefined SPO zero; docs/architecture.md, "Kinematics and
 * the meaning of the stroke-pitch offset"; Python twin: analysis.kinematics.PITCH_LEAD_AT_ZERO_SPO_DEG. */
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

static double delta_of(const fin_gait_params_t *p)
{
    return (FIN_GAIT_PITCH_LEAD_AT_ZERO_SPO_DEG + (double)p->stroke_pitch_offset_deg) * DEG2RAD +
           (p->direction == FIN_GAIT_BACKWARD ? GAIT_PI : 0.0);
}

/* x wrapped into [-pi, pi) */
static double wrap_pi(double x)
{
    return x - 2.0 * GAIT_PI * floor((x + GAIT_PI) / (2.0 * GAIT_PI));
}

static uint32_t last_steady_of(uint32_t first, uint16_t cycles)
{
    return cycles == 0 ? 0u : first + (uint32_t)cycles - 1u;
}

fin_status_t fin_gait_start(fin_gait_t *g, const fin_gait_params_t *p, uint64_t t_us)
{
    if (g == 0 || p == 0 || !param_ok(p)) return FIN_ERR_ARG;
    *g = (fin_gait_t){0};
    g->p = *p;
    g->t_start_us = t_us;
    g->ramp_s = ramp_cycles_of(p) / (double)p->frequency_hz;
    double w = 2.0 * GAIT_PI * (double)p->frequency_hz, d = delta_of(p);
    g->seg = (fin_gait_segment_t){g->ramp_s, 0.0, 0.0, w, w, (double)p->stroke_amplitude_deg,
                                  (double)p->stroke_amplitude_deg, (double)p->pitch_amplitude_deg,
                                  (double)p->pitch_amplitude_deg, d, d, 1u};
    g->last_steady = last_steady_of(1u, p->cycles);
    g->phase = FIN_GAIT_RAMP_IN;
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
    double T = g->stop_ramp_s;
    double u = s / T;
    double e0 = g->stop_env, d0 = g->stop_env_rate;
    *e = e0 * (2.0 * u * u * u - 3.0 * u * u + 1.0) + T * d0 * (u * u * u - 2.0 * u * u + u);
    *de = (e0 * (6.0 * u * u - 6.0 * u) + T * d0 * (3.0 * u * u - 4.0 * u + 1.0)) / T;
}

static double tau_of(const fin_gait_t *g, uint64_t t_us)
{
    return t_us > g->t_start_us ? (double)(t_us - g->t_start_us) * 1e-6 : 0.0;
}

/* Carrier and blended kinematics of the current segment at tau. */
typedef struct {
    double psi, w;         /* carrier phase (rad) and rate (rad/s) */
    double as, das;        /* stroke amplitude (deg) and its rate (deg/s) */
    double ap, dap;        /* pitch amplitude and its rate */
    double d, dd;          /* pitch phase (rad) and its rate (rad/s) */
} kin_t;

static kin_t seg_kin(const fin_gait_segment_t *s, double tau)
{
    double t = tau - s->t0;
    kin_t k;
    if (s->blend_s > 0.0 && t < s->blend_s) {
        if (t < 0.0) t = 0.0;
        double u = t / s->blend_s;
        double b = 0.5 * (1.0 - cos(GAIT_PI * u)), db = 0.5 * GAIT_PI * sin(GAIT_PI * u) / s->blend_s;
        k.w = s->w0 + (s->w1 - s->w0) * b;
        k.psi = s->psi0 + s->w0 * t + (s->w1 - s->w0) * (0.5 * t - s->blend_s / (2.0 * GAIT_PI) * sin(GAIT_PI * u));
        k.as = s->as0 + (s->as1 - s->as0) * b;
        k.das = (s->as1 - s->as0) * db;
        k.ap = s->ap0 + (s->ap1 - s->ap0) * b;
        k.dap = (s->ap1 - s->ap0) * db;
        k.d = s->d0 + (s->d1 - s->d0) * b;
        k.dd = (s->d1 - s->d0) * db;
        return k;
    }
    k.w = s->w1;
    k.psi = s->psi0 + 0.5 * (s->w0 + s->w1) * s->blend_s + s->w1 * (t - s->blend_s);
    k.as = s->as1;
    k.ap = s->ap1;
    k.d = s->d1;
    k.das = k.dap = k.dd = 0.0;
    return k;
}

/* The time at which the segment's carrier reaches psi (psi at or after the end of its blend). */
static double seg_time_of(const fin_gait_segment_t *s, double psi)
{
    double psi_end = s->psi0 + 0.5 * (s->w0 + s->w1) * s->blend_s;
    return s->t0 + s->blend_s + (psi - psi_end) / s->w1;
}

/* Steady cycle index at carrier phase psi (psi >= segment start). */
static uint32_t seg_cycle_at(const fin_gait_segment_t *s, double psi)
{
    double k = floor((psi - s->psi0) / (2.0 * GAIT_PI));
    if (k < 0.0) k = 0.0;
    if (k > 4.0e9) k = 4.0e9;
    return s->cycle + (uint32_t)k;
}

static void apply_next(fin_gait_t *g)
{
    const fin_gait_params_t *p = &g->next;
    fin_gait_segment_t o = g->seg, n;
    double d1 = delta_of(p), d0 = wrap_pi(o.d1);
    n.t0 = g->next_tau_s;
    n.psi0 = 2.0 * GAIT_PI * (double)(g->next_cycle - 1u);
    n.blend_s = 2.0 * FIN_GAIT_BLEND_CYCLES / ((double)g->p.frequency_hz + (double)p->frequency_hz);
    n.w0 = o.w1;
    n.w1 = 2.0 * GAIT_PI * (double)p->frequency_hz;
    n.as0 = o.as1;
    n.as1 = (double)p->stroke_amplitude_deg;
    n.ap0 = o.ap1;
    n.ap1 = (double)p->pitch_amplitude_deg;
    n.d0 = d0;
    n.d1 = d0 + wrap_pi(d1 - d0);
    if (n.d1 - d0 < -GAIT_PI + 1e-12) n.d1 = d0 + GAIT_PI; /* exactly half a cycle: always forwards */
    n.cycle = g->next_cycle;
    g->seg = n;
    g->p = *p;
    g->last_steady = last_steady_of(g->next_cycle, p->cycles);
    g->has_next = 0u;
    g->changed = 1u;
}

static void begin_ramp_out(fin_gait_t *g, double tau, uint32_t cycle)
{
    double e, de;
    envelope_in(g, tau, &e, &de);
    g->stop_tau_s = tau;
    g->stop_env = e;
    g->stop_env_rate = de;
    g->stop_ramp_s = ramp_cycles_of(&g->p) / (double)g->p.frequency_hz;
    g->stop_cycle = cycle;
    g->stopping = 1u;
    g->has_next = 0u;
}

/* Brings the state up to tau: a pending change whose boundary has come, the automatic ramp-out after the last
 * steady cycle. */
static void advance(fin_gait_t *g, double tau)
{
    if (g->stopping) return;
    if (g->has_next && tau >= g->next_tau_s) apply_next(g);
    if (g->last_steady > 0u) {
        double t_end = seg_time_of(&g->seg, 2.0 * GAIT_PI * (double)g->last_steady);
        if (tau >= t_end) begin_ramp_out(g, t_end, g->last_steady + 1u);
    }
}

fin_status_t fin_gait_retarget(fin_gait_t *g, const fin_gait_params_t *p, uint64_t t_us)
{
    if (g == 0 || p == 0 || !param_ok(p)) return FIN_ERR_ARG;
    if (g->phase == FIN_GAIT_IDLE || g->phase == FIN_GAIT_DONE) return FIN_ERR_STATE;
    double tau = tau_of(g, t_us);
    advance(g, tau);
    if (g->stopping) return FIN_ERR_STATE;
    double psi = seg_kin(&g->seg, tau).psi;
    double n = psi <= 0.0 ? 1.0 : ceil(psi / (2.0 * GAIT_PI)) + 1.0; /* the cycle starting at the next boundary */
    if (n > 4.0e9) return FIN_ERR_STATE;
    g->next = *p;
    g->next_cycle = (uint32_t)n;
    g->next_tau_s = seg_time_of(&g->seg, 2.0 * GAIT_PI * (n - 1.0));
    g->has_next = 1u;
    return FIN_OK;
}

fin_status_t fin_gait_stop(fin_gait_t *g, uint64_t t_us)
{
    if (g == 0) return FIN_ERR_ARG;
    if (g->phase == FIN_GAIT_IDLE || g->phase == FIN_GAIT_DONE) return FIN_ERR_STATE;
    double tau = tau_of(g, t_us);
    advance(g, tau);
    if (g->stopping) return FIN_OK; /* already ramping out */
    uint32_t cycle = tau < g->ramp_s ? 0u : seg_cycle_at(&g->seg, seg_kin(&g->seg, tau).psi);
    begin_ramp_out(g, tau, cycle + 1u);
    return FIN_OK;
}

static uint16_t clamp16(uint32_t c)
{
    return c > 65535u ? (uint16_t)65535u : (uint16_t)c;
}

static void fill(const kin_t *k, double e, double de, fin_gait_setpoint_t *out)
{
    double ss = sin(k->psi), cs = cos(k->psi);
    double sp = sin(k->psi + k->d), cp = cos(k->psi + k->d);
    out->stroke_deg = (float)(e * k->as * ss);
    out->pitch_deg = (float)(e * k->ap * sp);
    out->stroke_rate_dps = (float)(de * k->as * ss + e * k->das * ss + e * k->as * k->w * cs);
    out->pitch_rate_dps = (float)(de * k->ap * sp + e * k->dap * sp + e * k->ap * (k->w + k->dd) * cp);
    double frac = k->psi / (2.0 * GAIT_PI);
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
    advance(g, tau);
    kin_t k = seg_kin(&g->seg, tau);
    uint16_t cycle;
    if (g->stopping && tau >= g->stop_tau_s) {
        double s = tau - g->stop_tau_s;
        cycle = clamp16(g->stop_cycle);
        if (s >= g->stop_ramp_s) {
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
        cycle = tau < g->ramp_s ? 0u : clamp16(seg_cycle_at(&g->seg, k.psi));
        g->phase = cycle == 0 ? FIN_GAIT_RAMP_IN : FIN_GAIT_STEADY;
    }
    fill(&k, e, de, out);
    out->phase = g->phase;
    out->cycle = cycle;
    out->cycle_boundary = (cycle != g->last_cycle || g->phase != g->last_phase) && cycle != 0 ? 1u : 0u;
    out->gait_changed = g->changed;
    g->changed = 0u;
    g->last_cycle = cycle;
    g->last_phase = g->phase;
    return FIN_OK;
}
