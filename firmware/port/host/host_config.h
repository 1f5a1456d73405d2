/* The device configuration a simulated board gets from its material file (PID gains, ids; nominal ADC scaling). */
#ifndef HOST_CONFIG_H
#define HOST_CONFIG_H

#include "fin_device.h"
#include "fin_plant.h"

/* Fills `cfg` from the material's servo parameters; `device_id` is copied (truncated to fit). */
fin_status_t host_config_device(const fin_material_t *m, const char *build_id, const char *device_id,
                                fin_device_config_t *cfg);

#endif /* HOST_CONFIG_H */
