/* The device configuration a simulated board gets from its material file (PID gains, ids; nominal ADC scaling). */
#include "host_config.h"

#include <stdio.h>

fin_status_t host_config_device(const fin_material_t *m, const char *build_id, const char *device_id,
                                fin_device_config_t *cfg)
{
    if (m == NULL || build_id == NULL || device_id == NULL || cfg == NULL) return FIN_ERR_ARG;
    fin_device_config_default(cfg);
    const fin_material_params_t *p = &m->m;
    float v = (float)p->supply_v;
    fin_pid_config_t ps = {(float)p->stroke_kp, (float)p->stroke_ki, (float)p->stroke_kd, (float)p->stroke_kff,
                           0.001f, 0.002f, v, v};
    fin_pid_config_t pp = {(float)p->pitch_kp, (float)p->pitch_ki, (float)p->pitch_kd, (float)p->pitch_kff,
                           0.001f, 0.002f, v, v};
    cfg->pid_stroke = ps;
    cfg->pid_pitch = pp;
    /* cfg->calib stays fin_device_config_default's: the nominal scaling (FIN_NOMINAL_*, fin_control_default_calib),
       which the simulated board's counts are drawn around (sim/fin_sensors.c), so there is nothing to override. */
    snprintf(cfg->build_id, sizeof cfg->build_id, "%s", build_id);
    snprintf(cfg->device_id, sizeof cfg->device_id, "%s", device_id);
    return FIN_OK;
}
