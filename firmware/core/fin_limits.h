/* Hard limits: gait and configuration ranges (FIN_LIMIT_* from the protocol definition) and sustained overcurrent. */
#ifndef FIN_LIMITS_H
#define FIN_LIMITS_H

#include <stdbool.h>
#include <stdint.h>

#include "fin_messages.h"
#include "fin_status.h"

/* FIN_ERR_RANGE if any field is outside its limit (NaN included) or the direction is unknown. */
fin_status_t fin_limits_check_gait(const fin_msg_set_gait_t *g);
fin_status_t fin_limits_check_configure(const fin_msg_configure_t *c);
fin_status_t fin_limits_check_tare(const fin_msg_tare_t *t);

/* Overcurrent: trips when |current| of either actuator exceeds limit_a for hold_steps consecutive control steps. */
typedef struct {
    float limit_a;
    uint16_t hold_steps;
    uint16_t over;
} fin_overcurrent_t;

fin_status_t fin_limits_current_init(fin_overcurrent_t *oc, float limit_a, uint16_t hold_steps);
fin_status_t fin_limits_current_update(fin_overcurrent_t *oc, float i_stroke_a, float i_pitch_a, bool *trip);

#endif /* FIN_LIMITS_H */
