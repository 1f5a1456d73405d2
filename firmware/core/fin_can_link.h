/* CAN link: presents a CAN port (fin_port_can_t) as the device's serial byte pair, frame by frame. */
#ifndef FIN_CAN_LINK_H
#define FIN_CAN_LINK_H

#include <stdbool.h>
#include <stddef.h>
#include <stdint.h>

#include "fin_can.h"
#include "fin_frame.h"
#include "port.h"

/* Output bytes of the device (0x00 COBS(frame) 0x00) are un-stuffed and segmented onto CAN with this node's id;
   CAN frames for this node (or the broadcast node) from the host are reassembled, checked and re-stuffed into the
   bytes the device's frame decoder reads. The bytes the core sees are exactly those of a serial link. */
typedef struct {
    fin_port_can_t can;
    uint8_t node;
    bool fd;
    fin_can_rx_t rx;
    uint8_t chunk[FIN_MAX_ENCODED];          /* stuffed bytes of the frame being written */
    size_t chunk_len;
    bool chunk_overflow;
    uint8_t tx_raw[FIN_MAX_FRAME];           /* un-stuffed frame being segmented */
    fin_can_segmenter_t seg;
    bool seg_active;
    fin_port_can_frame_t pending;            /* a segment the port refused, sent first next time */
    bool have_pending;
    uint8_t rx_out[FIN_MAX_ENCODED + 1];     /* 0x00 COBS(frame) 0x00 for the core */
    size_t rx_out_len, rx_out_off;
    uint32_t tx_frames;                      /* CAN frames handed to the port */
    uint32_t tx_dropped;                     /* output chunks that were not a valid frame */
    uint32_t rx_ignored;                     /* frames for other nodes or in the device direction */
} fin_can_link_t;

/* FIN_ERR_ARG NULL, a missing function or a node outside 1..FIN_CAN_MAX_NODE. */
fin_status_t fin_can_link_init(fin_can_link_t *l, const fin_port_can_t *can, uint8_t node, bool fd);
/* fin_port_t serial callbacks (ctx is the fin_can_link_t): non-blocking, as the port seam asks. */
size_t fin_can_link_serial_read(void *ctx, uint8_t *buf, size_t cap);
size_t fin_can_link_serial_write(void *ctx, const uint8_t *buf, size_t len);

#endif /* FIN_CAN_LINK_H */
