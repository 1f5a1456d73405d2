/* Position control of both actuators: ADC counts -> angles, gait set-point -> PID -> motor volts. */
#include "fin_control.h"

#include <stddef.h>
#include <string.h>

#include "fin_domain.h"

#define DEG2RAD 0.017453292519943295f

static float scaled(const fin_scale_t *s, uint16_t counts) { return ((float)counts - s->zero_counts) * s->per_count; }

fin_status_t fin_control_default_calib(fin_calib_t *cal)
{
    if (cal == NULL) return FIN_ERR_ARG;
#define NOMINAL(ch) ((fin_scale_t){(float)FIN_NOMINAL_##ch##_ZERO_COUNTS, (float)FIN_NOMINAL_##ch##_PER_COUNT})
    cal->stroke_pot_deg = NOMINAL(STROKE_POT);
    cal->pitch_pot_deg = NOMINAL(PITCH_POT);
    cal->stroke_current_a = NOMINAL(STROKE_CURRENT);
    cal->pitch_current_a = NOMINAL(PITCH_CURRENT);
#undef NOMINAL
    return FIN_OK;
}

fin_status_t fin_control_init(fin_control_t *c, const fin_calib_t *cal, const fin_pid_config_t *stroke,
                              const fin_pid_config_t *pitch)
{
    if (c == NULL || cal == NULL || stroke == NULL || pitch == NULL) return FIN_ERR_ARG;
    memset(c, 0, sizeof *c);
    c->cal = *cal;
    fin_status_t st = fin_pid_init(&c->pid[FIN_PORT_ACT_STROKE], stroke);
    if (st == FIN_OK) st = fin_pid_init(&c->pid[FIN_PORT_ACT_PITCH], pitch);
    return st;
}

fin_status_t fin_control_reset(fin_control_t *c)
{
    if (c == NULL) return FIN_ERR_ARG;
    fin_status_t st = fin_pid_reset(&c->pid[FIN_PORT_ACT_STROKE]);
    if (st == FIN_OK) st = fin_pid_reset(&c->pid[FIN_PORT_ACT_PITCH]);
    return st;
}

fin_status_t fin_control_step(fin_control_t *c, const fin_gait_setpoint_t *sp,
                              const uint16_t adc[FIN_PORT_ADC_CHANNELS], float *v_stroke, float *v_pitch)
{
    if (c == NULL || sp == NULL || adc == NULL || v_stroke == NULL || v_pitch == NULL) return FIN_ERR_ARG;
    float stroke = scaled(&c->cal.stroke_pot_deg, adc[FIN_PORT_ADC_STROKE_POT]) * DEG2RAD;
    float pitch = scaled(&c->cal.pitch_pot_deg, adc[FIN_PORT_ADC_PITCH_POT]) * DEG2RAD;
    fin_status_t st = fin_pid_update(&c->pid[FIN_PORT_ACT_STROKE], sp->stroke_deg * DEG2RAD, stroke,
                                     sp->stroke_rate_dps * DEG2RAD, v_stroke);
    if (st == FIN_OK)
        st = fin_pid_update(&c->pid[FIN_PORT_ACT_PITCH], sp->pitch_deg * DEG2RAD, pitch,
                            sp->pitch_rate_dps * DEG2RAD, v_pitch);
    if (st != FIN_OK) {
        *v_stroke = 0.0f;
        *v_pitch = 0.0f;
    }
    return st;
}

fin_status_t fin_control_currents(const fin_control_t *c, const uint16_t adc[FIN_PORT_ADC_CHANNELS],
                                  float *i_stroke_a, float *i_pitch_a)
{
    if (c == NULL || adc == NULL || i_stroke_a == NULL || i_pitch_a == NULL) return FIN_ERR_ARG;
    *i_stroke_a = scaled(&c->cal.stroke_current_a, adc[FIN_PORT_ADC_STROKE_CURRENT]);
    *i_pitch_a = scaled(&c->cal.pitch_current_a, adc[FIN_PORT_ADC_PITCH_CURRENT]);
    return FIN_OK;
}
