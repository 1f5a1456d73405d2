/* The protocol's last words after a CPU fault: EVENT FAULT and STATUS (FAULT, INTERNAL), sent by polling USART2. */
#ifndef MCU_FAULT_EVENT_H
#define MCU_FAULT_EVENT_H

#include <stdint.h>

#include "fin_device.h"

/* Finishes what the transmit ring holds, then sends the two frames with the device's next sequence numbers, so the
   host's session sees the device fault (DeviceFaulted) rather than a silent link. The core's state is suspect
   after a fault, so only its sequence number and sample index are read. */
void mcu_fault_event_send(const fin_device_t *d, uint64_t now_us);

#endif /* MCU_FAULT_EVENT_H */
