/* CAN mapping: 29-bit ids, segmentation of unstuffed frames into CAN data, reassembly with counted errors. */
#ifndef FIN_CAN_H
#define FIN_CAN_H

#include <stdbool.h>
#include <stddef.h>
#include <stdint.h>

#include "fin_can_defs.h"
#include "fin_messages.h"
#include "fin_status.h"
#include "port.h"

/* The fields of an identifier (layout in fin_can_defs.h, generated from [can] in the definition). */
typedef struct {
    uint8_t priority, type, node, msg_seq, index;
    bool last;
} fin_can_id_t;

/* Builds the identifier of one segment (the priority comes from the type). FIN_ERR_ARG node > FIN_CAN_MAX_NODE. */
fin_status_t fin_can_make_id(uint8_t type, uint8_t node, bool last, uint8_t msg_seq, uint8_t index, uint32_t *id);
fin_status_t fin_can_parse_id(uint32_t id, fin_can_id_t *out);
/* Smallest valid CAN FD data length >= n (n <= 64). */
uint8_t fin_can_fd_length(size_t n);

/* Segmenter: walks one unstuffed frame (type | seq | payload_len | payload | crc32), not copied: keep it alive. */
typedef struct {
    const uint8_t *raw;
    size_t len, off;
    uint8_t node, index;
    bool fd;
} fin_can_segmenter_t;

/* FIN_ERR_ARG NULL or a node outside 0..FIN_CAN_MAX_NODE; FIN_ERR_LENGTH len outside FIN_MIN_FRAME..FIN_MAX_FRAME. */
fin_status_t fin_can_segmenter_init(fin_can_segmenter_t *s, const uint8_t *raw, size_t len, uint8_t node, bool fd);
/* FIN_OK: the next segment in *out; FIN_PENDING: none left. The last FD segment is padded with 0x00. */
fin_status_t fin_can_segmenter_next(fin_can_segmenter_t *s, fin_port_can_frame_t *out);

/* Counts, named as protocol/can.py ERROR_KINDS. */
typedef struct {
    uint32_t frames;        /* CAN frames fed */
    uint32_t messages;      /* messages delivered */
    uint32_t lost;          /* a segment missing (gap, head or tail gone) */
    uint32_t out_of_order;  /* a segment whose index is below the expected one (duplicate, reordered) */
    uint32_t integrity;     /* CRC-32 mismatch, or type / seq in the frame differ from the id */
    uint32_t length;        /* empty frame, wrong total length, non-zero padding, too long */
    uint32_t timeout;       /* the next segment did not come within timeout_us */
} fin_can_stats_t;

/* Reassembler for ONE sender; no malloc. Treat fields other than stats as private. */
typedef struct {
    uint8_t buf[FIN_MAX_FRAME + FIN_CAN_FD_SEGMENT];
    size_t len;
    uint8_t single[FIN_CAN_FD_SEGMENT];    /* a single-frame message, delivered without touching buf */
    bool active, skip;
    uint8_t type, msg_seq, next_index, skip_type, skip_seq;
    uint64_t last_us, timeout_us;
    fin_can_stats_t stats;
} fin_can_rx_t;

fin_status_t fin_can_rx_init(fin_can_rx_t *rx, uint64_t timeout_us);
/* Drops (counting timeout) a message whose next segment is overdue at now_us. */
fin_status_t fin_can_rx_poll(fin_can_rx_t *rx, uint64_t now_us);
/* One frame. FIN_OK: a message completed intact; *raw / *raw_len point at it (valid until the next feed).
   FIN_PENDING: nothing complete (faults are counted in stats). FIN_ERR_ARG: NULL. */
fin_status_t fin_can_rx_feed(fin_can_rx_t *rx, const fin_port_can_frame_t *f, uint64_t now_us,
                             const uint8_t **raw, size_t *raw_len);

#endif /* FIN_CAN_H */
