/* fin-sim's SIM_FIXTURE handling: the frame is taken out of the input before the core, applied to the plant, answered. */
#ifndef HOST_FIXTURE_H
#define HOST_FIXTURE_H

#include "fin_device.h"
#include "fin_fixture.h"
#include "host_input.h"

/* Call right after host_input_release_next returned FIN_MSG_SIM_FIXTURE: cuts the frame from the input, applies it
   (IDLE only; RELEASE in any state) and queues ACK, or NACK BAD_STATE / FAULT_LATCHED / OUT_OF_RANGE. */
fin_status_t host_fixture_take(host_input_t *l, fin_device_t *dev, fin_fixture_t *fx, fin_plant_t *plant);

#endif /* HOST_FIXTURE_H */
