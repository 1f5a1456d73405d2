/* The lockstep input buffer of a simulated board: bytes from the host, released to the core one frame at a time. */
#ifndef HOST_INPUT_H
#define HOST_INPUT_H

#include <stddef.h>
#include <stdint.h>

#include "fin_frame.h"

/* Portable (no OS): fin-sim fills it from its pty (host_link.c), the processor-in-the-loop image from its USART
   (port/pil). The size is a build choice: 64 KiB on the host, less on the target. */
#ifndef HOST_INPUT_SIZE
#define HOST_INPUT_SIZE 65536u
#endif

typedef struct {
    uint8_t in[HOST_INPUT_SIZE];
    size_t in_len;               /* bytes read from the host */
    size_t consumed;             /* bytes the core has read */
    size_t released;             /* bytes the core may read (lockstep releases up to a heartbeat) */
    size_t scanned;              /* bytes run through the scanner */
    fin_frame_decoder_t scanner; /* finds frame ends (heartbeats) in the input without applying anything */
    size_t frame_start;          /* where the frame last released by host_input_release_next begins */
    fin_msg_t frame;             /* that frame, decoded (valid when release_next returned its type) */
    uint8_t frame_seq;
} host_input_t;

void host_input_init(host_input_t *b);
/* Free space at the end of the buffer (after moving out what the core has read). */
size_t host_input_space(host_input_t *b);
/* Appends up to len bytes the host sent (as many as fit); returns how many were taken. */
size_t host_input_append(host_input_t *b, const uint8_t *data, size_t len);
/* The buffer is full and holds no complete frame: the caller hands the garbage to the core (release_all). */
int host_input_full(const host_input_t *b);
/* Scans unscanned input for the end of the next frame and releases input up to it. Returns its type (0 for a frame
   the core will NACK as unknown or malformed), or -1 when no complete frame is there yet. */
int host_input_release_next(host_input_t *b);
/* Takes the frame last released out of the input, so the core never reads it (the simulated board's own messages). */
void host_input_cut_frame(host_input_t *b);
/* Releases all input read so far (frameless garbage), keeping the scanner in step. */
void host_input_release_all(host_input_t *b);
/* fin_port_t serial_read: up to cap released bytes (ctx is the host_input_t). */
size_t host_input_read(void *ctx, uint8_t *buf, size_t cap);

#endif /* HOST_INPUT_H */
