/* Position control of both actuators: ADC counts -> angles, gait set-point -> PID -> motor volts. */
#ifndef FIN_CONTROL_H
#define FIN_CONTROL_H

#include <stdint.h>

#include "fin_gait.h"
#include "fin_pid.h"
#include "fin_status.h"
#include "port.h"

/* value = (counts - zero_counts) * per_count, in the unit named by the field (deg or A). */
typedef struct {
    float zero_counts;
    float per_count;
} fin_scale_t;

typedef struct {
    fin_scale_t stroke_pot_deg, pitch_pot_deg;
    fin_scale_t stroke_current_a, pitch_current_a;
} fin_calib_t;

typedef struct {
    fin_calib_t cal;
    fin_pid_t pid[FIN_PORT_ACTUATORS];
} fin_control_t;

/* Nominal scaling of the bench's sensor board: FIN_NOMINAL_* of generated/fin_domain.h (domain/channels.toml). */
fin_status_t fin_control_default_calib(fin_calib_t *cal);
/* Stroke and pitch PID configurations share dt = control period (seconds) and the voltage limit. */
fin_status_t fin_control_init(fin_control_t *c, const fin_calib_t *cal, const fin_pid_config_t *stroke,
                              const fin_pid_config_t *pitch);
fin_status_t fin_control_reset(fin_control_t *c);
/* One control step: volts for stroke and pitch from the set-point (deg, deg/s) and the pots. */
fin_status_t fin_control_step(fin_control_t *c, const fin_gait_setpoint_t *sp,
                              const uint16_t adc[FIN_PORT_ADC_CHANNELS], float *v_stroke, float *v_pitch);
/* Both actuator currents in amperes from the current channels. */
fin_status_t fin_control_currents(const fin_control_t *c, const uint16_t adc[FIN_PORT_ADC_CHANNELS],
                                  float *i_stroke_a, float *i_pitch_a);

#endif /* FIN_CONTROL_H */
