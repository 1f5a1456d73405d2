/* Hard limits: gait and configuration ranges (FIN_LIMIT_* from the protocol definition) and sustained overcurrent. */
#include "fin_limits.h"

#include <stddef.h>

static bool in_range(float x, float lo, float hi) { return x >= lo && x <= hi; } /* false for NaN */

/* Integer limits through a function, so a generated minimum of 0 does not make a comparison always true. */
static bool in_range_u(uint32_t x, uint32_t lo, uint32_t hi) { return x >= lo && x <= hi; }

fin_status_t fin_limits_check_gait(const fin_msg_set_gait_t *g)
{
    if (g == NULL) return FIN_ERR_ARG;
    bool ok = in_range(g->frequency_hz, FIN_LIMIT_SET_GAIT_FREQUENCY_HZ_MIN, FIN_LIMIT_SET_GAIT_FREQUENCY_HZ_MAX) &&
              in_range(g->stroke_amplitude_deg, FIN_LIMIT_SET_GAIT_STROKE_AMPLITUDE_DEG_MIN,
                       FIN_LIMIT_SET_GAIT_STROKE_AMPLITUDE_DEG_MAX) &&
              in_range(g->pitch_amplitude_deg, FIN_LIMIT_SET_GAIT_PITCH_AMPLITUDE_DEG_MIN,
                       FIN_LIMIT_SET_GAIT_PITCH_AMPLITUDE_DEG_MAX) &&
              in_range(g->stroke_pitch_offset_deg, FIN_LIMIT_SET_GAIT_STROKE_PITCH_OFFSET_DEG_MIN,
                       FIN_LIMIT_SET_GAIT_STROKE_PITCH_OFFSET_DEG_MAX) &&
              in_range_u(g->cycles, FIN_LIMIT_SET_GAIT_CYCLES_MIN, FIN_LIMIT_SET_GAIT_CYCLES_MAX) &&
              (g->direction == FIN_DIRECTION_FORWARD || g->direction == FIN_DIRECTION_BACKWARD);
    return ok ? FIN_OK : FIN_ERR_RANGE;
}

fin_status_t fin_limits_check_configure(const fin_msg_configure_t *c)
{
    if (c == NULL) return FIN_ERR_ARG;
    bool ok = in_range_u(c->sample_rate_hz, FIN_LIMIT_CONFIGURE_SAMPLE_RATE_HZ_MIN,
                         FIN_LIMIT_CONFIGURE_SAMPLE_RATE_HZ_MAX) &&
              in_range_u(c->block_samples, FIN_LIMIT_CONFIGURE_BLOCK_SAMPLES_MIN, FIN_LIMIT_CONFIGURE_BLOCK_SAMPLES_MAX) &&
              in_range_u(c->watchdog_ms, FIN_LIMIT_CONFIGURE_WATCHDOG_MS_MIN, FIN_LIMIT_CONFIGURE_WATCHDOG_MS_MAX) &&
              (c->channels & ~FIN_CHANNEL_ALL) == 0;
    return ok ? FIN_OK : FIN_ERR_RANGE;
}

fin_status_t fin_limits_check_tare(const fin_msg_tare_t *t)
{
    if (t == NULL) return FIN_ERR_ARG;
    return in_range_u(t->samples, FIN_LIMIT_TARE_SAMPLES_MIN, FIN_LIMIT_TARE_SAMPLES_MAX) ? FIN_OK : FIN_ERR_RANGE;
}

fin_status_t fin_limits_current_init(fin_overcurrent_t *oc, float limit_a, uint16_t hold_steps)
{
    if (oc == NULL || !(limit_a > 0.0f) || hold_steps == 0) return FIN_ERR_ARG;
    oc->limit_a = limit_a;
    oc->hold_steps = hold_steps;
    oc->over = 0;
    return FIN_OK;
}

fin_status_t fin_limits_current_update(fin_overcurrent_t *oc, float i_stroke_a, float i_pitch_a, bool *trip)
{
    if (oc == NULL || trip == NULL) return FIN_ERR_ARG;
    bool over = !(i_stroke_a <= oc->limit_a && i_stroke_a >= -oc->limit_a) ||
                !(i_pitch_a <= oc->limit_a && i_pitch_a >= -oc->limit_a);
    oc->over = over ? (uint16_t)(oc->over < UINT16_MAX ? oc->over + 1u : oc->over) : 0u;
    *trip = oc->over >= oc->hold_steps;
    return FIN_OK;
}
