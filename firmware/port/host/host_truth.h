/* SIM_TRUTH: per-cycle true means from the plant, sent by the host build at each gait cycle boundary. */
#ifndef HOST_TRUTH_H
#define HOST_TRUTH_H

#include <stdbool.h>
#include <stdint.h>

#include "fin_device.h"
#include "fin_plant.h"

typedef struct {
    bool open;                   /* accumulating a cycle */
    uint16_t cycle;
    uint32_t n;
    double thrust, lift, side, power;
    double stroke_min, stroke_max, pitch_min, pitch_max;
} host_truth_t;

/* One control step: accumulates the truth into the device's current gait cycle; when the cycle changes or the
   gait ends, queues SIM_TRUTH for the finished cycle through fin_device_send. */
fin_status_t host_truth_step(host_truth_t *h, fin_device_t *dev, const fin_device_info_t *info,
                             const fin_plant_t *plant);

#endif /* HOST_TRUTH_H */
