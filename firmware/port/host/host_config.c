/* The device configuration a simulated board gets from its material file (PID gains, ADC scaling, ids). */
#include "host_config.h"

#include <stdio.h>

fin_status_t host_config_device(const fin_material_t *m, const char *build_id, const char *device_id,
                                fin_device_config_t *cfg)
{
    if (m == NULL || build_id == NULL || device_id == NULL || cfg == NULL) return FIN_ERR_ARG;
    fin_device_config_default(cfg);
    const fin_material_params_t *p = &m->m;
    const fin_sensor_params_t *s = &m->s;
    float v = (float)p->supply_v;
    fin_pid_config_t ps = {(float)p->stroke_kp, (float)p->stroke_ki, (float)p->stroke_kd, (float)p->stroke_kff,
                           0.001f, 0.002f, v, v};
    fin_pid_config_t pp = {(float)p->pitch_kp, (float)p->pitch_ki, (float)p->pitch_kd, (float)p->pitch_kff,
                           0.001f, 0.002f, v, v};
    cfg->pid_stroke = ps;
    cfg->pid_pitch = pp;
    fin_scale_t pot = {(float)s->pot_zero_counts, (float)s->pot_deg_per_count};
    fin_scale_t cur = {(float)s->current_zero_counts, (float)s->current_a_per_count};
    cfg->calib.stroke_pot_deg = cfg->calib.pitch_pot_deg = pot;
    cfg->calib.stroke_current_a = cfg->calib.pitch_current_a = cur;
    snprintf(cfg->build_id, sizeof cfg->build_id, "%s", build_id);
    snprintf(cfg->device_id, sizeof cfg->device_id, "%s", device_id);
    return FIN_OK;
}
