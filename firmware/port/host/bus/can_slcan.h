/* fin-bus's CAN adapter face: a pseudo-terminal speaking the serial-line CAN (slcan / LAWICEL) protocol. */
#ifndef CAN_SLCAN_H
#define CAN_SLCAN_H

#include <stdbool.h>
#include <stddef.h>
#include <stdint.h>

#include "port.h"

#define SLCAN_LINE_MAX 160u
#define SLCAN_OUT_SIZE (256u * 1024u)

typedef struct {
    int master, slave;
    char slave_path[128];
    bool open;                   /* the host sent O (or L): frames flow */
    bool closed;                 /* the host closed its end */
    char line[SLCAN_LINE_MAX];
    size_t line_len;
    char out[SLCAN_OUT_SIZE];    /* replies and received frames waiting for the host to read them */
    size_t out_len;
    uint32_t frames_in, frames_out, bad_lines;
} slcan_t;

/* Called for every data frame the host transmits. */
typedef void (*slcan_frame_fn)(void *ctx, const fin_port_can_frame_t *frame);

/* openpty, raw mode, non-blocking master. 0 or -1 (errno set). */
int slcan_open(slcan_t *s);
void slcan_close(slcan_t *s);
/* Reads what the host wrote (waiting up to timeout_ms for input or, if output is queued, writability), handles
   its commands and hands each transmitted frame to fn. Returns -1 once the host closed, else 0. */
int slcan_service(slcan_t *s, int timeout_ms, slcan_frame_fn fn, void *ctx);
/* Free bytes in the output buffer. */
size_t slcan_out_space(const slcan_t *s);
/* Queues one frame for the host as T (classic) or B (FD with bit-rate switch) line; false if there is no room. */
bool slcan_put_frame(slcan_t *s, const fin_port_can_frame_t *frame);

#endif /* CAN_SLCAN_H */
