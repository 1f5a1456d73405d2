/* Host port serial link: a pseudo-terminal master with an input buffer released to the core in lockstep. */
#ifndef HOST_LINK_H
#define HOST_LINK_H

#include <stdbool.h>
#include <stddef.h>
#include <stdint.h>

#include "fin_frame.h"

#define HOST_LINK_IN_SIZE 65536u

typedef struct {
    int master;                  /* pty master fd (non-blocking) */
    int slave;                   /* our slave fd, held until the host first writes (avoids EIO before it opens) */
    char slave_path[128];
    uint8_t in[HOST_LINK_IN_SIZE];
    size_t in_len;               /* bytes read from the host */
    size_t consumed;             /* bytes the core has read */
    size_t released;             /* bytes the core may read (lockstep releases up to a heartbeat) */
    size_t scanned;              /* bytes run through the scanner */
    fin_frame_decoder_t scanner; /* finds frame ends (heartbeats) in the input without applying anything */
    size_t frame_start;          /* where the frame last released by host_link_release_next begins */
    fin_msg_t frame;             /* that frame, decoded (valid when release_next returned its type) */
    uint8_t frame_seq;
    bool blocking_writes;        /* wait for the host to take output (all but real-time pacing): never drop */
    uint32_t write_waits;        /* times a write waited for the host to read (the host was slower) */
    bool closed;                 /* the host closed its end */
} host_link_t;

/* openpty, raw mode on both ends, non-blocking master; writes block until changed with blocking_writes. */
int host_link_open(host_link_t *l);
void host_link_close(host_link_t *l);
/* Reads what the host sent so far (waiting up to timeout_ms, 0 = no wait, -1 = forever). Returns bytes read,
   0 on timeout, -1 when the host closed. */
int host_link_pull(host_link_t *l, int timeout_ms);
/* Scans unscanned input for the end of the next frame and releases input up to it. Returns its type (0 for a frame
   the core will NACK as unknown or malformed), or -1 when no complete frame is there yet. */
int host_link_release_next(host_link_t *l);
/* Takes the frame last released out of the input, so the core never reads it (fin-sim's own messages). */
void host_link_cut_frame(host_link_t *l);
/* Releases all input read so far (frameless garbage), keeping the scanner in step. */
void host_link_release_all(host_link_t *l);
/* fin_port_t serial callbacks (ctx is the host_link_t). */
size_t host_link_read(void *ctx, uint8_t *buf, size_t cap);
size_t host_link_write(void *ctx, const uint8_t *buf, size_t len);

#endif /* HOST_LINK_H */
