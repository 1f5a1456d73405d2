/* PID position controller with derivative on measurement, first-order derivative filter and anti-windup. */
#include "fin_pid.h"

#include <math.h>

static float clampf(float x, float lim)
{
    return x > lim ? lim : (x < -lim ? -lim : x);
}

fin_status_t fin_pid_init(fin_pid_t *pid, const fin_pid_config_t *cfg)
{
    if (pid == 0 || cfg == 0) return FIN_ERR_ARG;
    if (!(cfg->dt_s > 0.0f) || !(cfg->out_limit > 0.0f) || !(cfg->i_limit >= 0.0f)) return FIN_ERR_ARG;
    if (!(cfg->d_filter_tau_s >= 0.0f) || !isfinite(cfg->kp) || !isfinite(cfg->ki)) return FIN_ERR_ARG;
    if (!isfinite(cfg->kd) || !isfinite(cfg->kff) || !isfinite(cfg->out_limit)) return FIN_ERR_ARG;
    pid->c = *cfg;
    return fin_pid_reset(pid);
}

fin_status_t fin_pid_reset(fin_pid_t *pid)
{
    if (pid == 0) return FIN_ERR_ARG;
    pid->integral = 0.0f;
    pid->d_filtered = 0.0f;
    pid->prev_measured = 0.0f;
    pid->primed = 0;
    pid->saturated = 0;
    return FIN_OK;
}

fin_status_t fin_pid_update(fin_pid_t *pid, float setpoint, float measured, float setpoint_rate, float *out)
{
    if (pid == 0 || out == 0) return FIN_ERR_ARG;
    if (!isfinite(setpoint) || !isfinite(measured) || !isfinite(setpoint_rate)) return FIN_ERR_ARG;
    const fin_pid_config_t *c = &pid->c;
    float rate = pid->primed ? (measured - pid->prev_measured) / c->dt_s : 0.0f;
    float a = c->dt_s / (c->d_filter_tau_s + c->dt_s);
    pid->d_filtered += a * (rate - pid->d_filtered);
    pid->prev_measured = measured;
    pid->primed = 1;

    float err = setpoint - measured;
    float u_no_i = c->kp * err - c->kd * pid->d_filtered + c->kff * setpoint_rate;
    float u = u_no_i + pid->integral;
    /* Conditional integration: integrate unless saturated and the error pushes further into saturation. */
    int sat_hi = u >= c->out_limit, sat_lo = u <= -c->out_limit;
    if (!((sat_hi && err > 0.0f) || (sat_lo && err < 0.0f))) {
        pid->integral = clampf(pid->integral + c->ki * err * c->dt_s, c->i_limit);
        u = u_no_i + pid->integral;
    }
    float y = clampf(u, c->out_limit);
    pid->saturated = (unsigned char)(y != u);
    *out = y;
    return FIN_OK;
}
