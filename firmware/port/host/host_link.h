/* Host port serial link: a pseudo-terminal master feeding the lockstep input buffer (host_input.h). */
#ifndef HOST_LINK_H
#define HOST_LINK_H

#include <stdbool.h>
#include <stddef.h>
#include <stdint.h>

#include "host_input.h"

typedef struct {
    int master;                  /* pty master fd (non-blocking) */
    int slave;                   /* our slave fd, held until the host first writes (avoids EIO before it opens) */
    char slave_path[128];
    host_input_t input;          /* what the host sent, released to the core frame by frame (host_input.h) */
    bool blocking_writes;        /* wait for the host to take output (all but real-time pacing): never drop */
    uint32_t write_waits;        /* times a write waited for the host to read (the host was slower) */
    bool closed;                 /* the host closed its end (or the parent watched through watch_fd is gone) */
    int watch_fd;                /* stdin when it is a pipe from the parent (-1 otherwise): see host_link_open */
} host_link_t;

/* openpty, raw mode on both ends, non-blocking master; writes block until changed with blocking_writes. */
int host_link_open(host_link_t *l);
void host_link_close(host_link_t *l);
/* Reads what the host sent so far (waiting up to timeout_ms, 0 = no wait, -1 = forever). Returns bytes read,
   0 on timeout, -1 when the host closed. */
int host_link_pull(host_link_t *l, int timeout_ms);
/* fin_port_t serial callbacks: read is host_input_read on &link->input; write's ctx is the host_link_t. */
size_t host_link_write(void *ctx, const uint8_t *buf, size_t len);

#endif /* HOST_LINK_H */
