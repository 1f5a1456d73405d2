/* Output queue: frames encoded with the device's sequence numbers into a ring buffer drained into the port. */
#ifndef FIN_TX_H
#define FIN_TX_H

#include <stddef.h>
#include <stdint.h>

#include "fin_messages.h"
#include "fin_status.h"
#include "port.h"

#define FIN_TX_RING_SIZE 4096u   /* bytes; holds several SAMPLES blocks plus control frames */

typedef struct {
    uint8_t ring[FIN_TX_RING_SIZE];
    size_t head;                 /* index of the oldest queued byte */
    size_t len;                  /* queued bytes */
    uint8_t scratch[FIN_MAX_ENCODED + 1];
    uint8_t seq;                 /* sequence number of the next frame queued */
    uint32_t frames;             /* frames queued */
    uint32_t refused;            /* frames refused for lack of space */
} fin_tx_t;

fin_status_t fin_tx_init(fin_tx_t *tx);
/* Encodes and queues msg if it fits while leaving `reserve` bytes free (FIN_ERR_NOSPACE otherwise; nothing queued
   and the sequence number not used, so the host sees no gap for refused frames). */
fin_status_t fin_tx_send(fin_tx_t *tx, const fin_msg_t *msg, size_t reserve);
/* Hands queued bytes to the port until it takes no more. */
fin_status_t fin_tx_flush(fin_tx_t *tx, const fin_port_t *port);
/* Free bytes in the ring. */
fin_status_t fin_tx_space(const fin_tx_t *tx, size_t *space);

#endif /* FIN_TX_H */
