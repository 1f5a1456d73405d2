/* The lockstep input buffer of a simulated board: bytes from the host, released to the core one frame at a time. */
#include "host_input.h"

#include <string.h>

void host_input_init(host_input_t *b)
{
    b->in_len = b->consumed = b->released = b->scanned = b->frame_start = 0;
    b->frame_seq = 0;
    fin_frame_decoder_init(&b->scanner);
}

static void compact(host_input_t *b)
{
    if (b->consumed == 0) return;
    memmove(b->in, b->in + b->consumed, b->in_len - b->consumed);
    b->in_len -= b->consumed;
    b->released -= b->consumed;
    b->scanned -= b->consumed;
    b->consumed = 0;
}

size_t host_input_space(host_input_t *b)
{
    if (b->in_len == sizeof b->in) compact(b);
    return sizeof b->in - b->in_len;
}

size_t host_input_append(host_input_t *b, const uint8_t *data, size_t len)
{
    size_t n = host_input_space(b);
    if (n > len) n = len;
    memcpy(b->in + b->in_len, data, n);
    b->in_len += n;
    return n;
}

int host_input_full(const host_input_t *b)
{
    return b->in_len == sizeof b->in;
}

int host_input_release_next(host_input_t *b)
{
    while (b->scanned < b->in_len) {
        fin_status_t st = fin_frame_decoder_feed(&b->scanner, b->in[b->scanned++], &b->frame, &b->frame_seq);
        if (st == FIN_OK || st == FIN_ERR_TYPE || st == FIN_ERR_LENGTH) {
            b->frame_start = b->released;
            b->released = b->scanned;
            return st == FIN_OK ? b->frame.type : 0;
        }
    }
    return -1;
}

void host_input_cut_frame(host_input_t *b)
{
    size_t n = b->released - b->frame_start;
    if (n == 0 || b->consumed > b->frame_start) return;
    memmove(b->in + b->frame_start, b->in + b->released, b->in_len - b->released);
    b->in_len -= n;
    b->scanned -= n;
    b->released = b->frame_start;
}

void host_input_release_all(host_input_t *b)
{
    while (b->scanned < b->in_len) {
        fin_msg_t msg;
        uint8_t seq;
        fin_frame_decoder_feed(&b->scanner, b->in[b->scanned++], &msg, &seq);
    }
    b->released = b->in_len;
}

size_t host_input_read(void *ctx, uint8_t *buf, size_t cap)
{
    host_input_t *b = ctx;
    size_t n = b->released - b->consumed;
    if (n > cap) n = cap;
    memcpy(buf, b->in + b->consumed, n);
    b->consumed += n;
    if (b->consumed == b->in_len) b->consumed = b->in_len = b->released = b->scanned = 0;
    return n;
}
