/* PID position controller: derivative on measurement (low-passed), conditional-integration anti-windup, clipped output. */
#ifndef FIN_PID_H
#define FIN_PID_H

#include "fin_status.h"

typedef struct {
    float kp;            /* V per unit of error (e.g. V/rad) */
    float ki;            /* V per unit error per second */
    float kd;            /* V per unit/s, applied to the measurement rate */
    float kff;           /* V per unit/s of set-point rate (feed-forward, e.g. back-EMF constant) */
    float dt_s;          /* fixed control period, > 0 */
    float d_filter_tau_s;/* derivative low-pass time constant, >= 0 (0 = no filter) */
    float out_limit;     /* output clipped to +/- out_limit (e.g. supply volts), > 0 */
    float i_limit;       /* integral term clipped to +/- i_limit volts, >= 0 */
} fin_pid_config_t;

typedef struct {
    fin_pid_config_t c;
    float integral;      /* integral term in output units */
    float d_filtered;    /* filtered measurement rate */
    float prev_measured;
    unsigned char primed;/* 0 until the first update (no derivative kick) */
    unsigned char saturated; /* 1 if the last output was clipped */
} fin_pid_t;

fin_status_t fin_pid_init(fin_pid_t *pid, const fin_pid_config_t *cfg);
fin_status_t fin_pid_reset(fin_pid_t *pid);
/* One control step; *out is the clipped command. FIN_ERR_ARG for NULL or non-finite inputs. */
fin_status_t fin_pid_update(fin_pid_t *pid, float setpoint, float measured, float setpoint_rate, float *out);

#endif /* FIN_PID_H */
