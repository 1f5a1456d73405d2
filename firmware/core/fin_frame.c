/* Framing: CRC-32 (nibble table), COBS, frame encoding and the stream decoder; matches protocol/framing.py. */
#include "fin_frame.h"

#include <string.h>

/* CRC-32 of each 4-bit value, reflected polynomial 0xEDB88320: 64 bytes of flash, two lookups per byte. */
static const uint32_t crc_nibble[16] = {
    0x00000000u, 0x1DB71064u, 0x3B6E20C8u, 0x26D930ACu, 0x76DC4190u, 0x6B6B51F4u, 0x4DB26158u, 0x5005713Cu,
    0xEDB88320u, 0xF00F9344u, 0xD6D6A3E8u, 0xCB61B38Cu, 0x9B64C2B0u, 0x86D3D2D4u, 0xA00AE278u, 0xBDBDF21Cu,
};

uint32_t fin_crc32_update(uint32_t crc, const uint8_t *data, size_t len)
{
    uint32_t c = ~crc;
    for (size_t i = 0; data != NULL && i < len; i++) {
        c ^= data[i];
        c = (c >> 4) ^ crc_nibble[c & 0x0Fu];
        c = (c >> 4) ^ crc_nibble[c & 0x0Fu];
    }
    return ~c;
}

uint32_t fin_crc32(const uint8_t *data, size_t len)
{
    return fin_crc32_update(0, data, len);
}

/* Streaming COBS encoder into a bounded buffer: bytes past cap are counted, not written. */
typedef struct {
    uint8_t *out;
    size_t cap;
    size_t pos;      /* next free byte */
    size_t code_pos; /* where the current block's code byte goes */
    uint8_t code;    /* 1 + bytes in the current block */
    bool after_ff;   /* the previous block was a full 0xFF block (no implicit zero follows it) */
} cobs_writer_t;

/* Bytes are written in order, so everything fitted iff pos <= cap at the end. */

static void cw_raw(cobs_writer_t *w, uint8_t b)
{
    if (w->pos < w->cap) {
        w->out[w->pos] = b;
    }
    w->pos++;
}

static void cw_start(cobs_writer_t *w, uint8_t *out, size_t cap, size_t pos)
{
    w->out = out;
    w->cap = cap;
    w->pos = pos;
    w->after_ff = false;
    w->code_pos = w->pos;
    w->code = 1;
    cw_raw(w, 0); /* placeholder for the first code byte */
}

static void cw_close_block(cobs_writer_t *w)
{
    if (w->code_pos < w->cap) {
        w->out[w->code_pos] = w->code;
    }
}

static void cw_put(cobs_writer_t *w, uint8_t b)
{
    if (b == 0) {
        cw_close_block(w);
        w->after_ff = false;
        w->code_pos = w->pos;
        w->code = 1;
        cw_raw(w, 0);
        return;
    }
    cw_raw(w, b);
    w->code++;
    if (w->code == 0xFFu) {
        cw_close_block(w);
        w->after_ff = true;
        w->code_pos = w->pos;
        w->code = 1;
        cw_raw(w, 0);
    }
}

static void cw_put_all(cobs_writer_t *w, const uint8_t *data, size_t len)
{
    for (size_t i = 0; i < len; i++) {
        cw_put(w, data[i]);
    }
}

/* Python's cobs.encode drops the empty block that would follow a full block at the very end. */
static void cw_finish(cobs_writer_t *w)
{
    if (w->code == 1 && w->after_ff) {
        w->pos--; /* un-reserve that block's code byte */
        return;
    }
    cw_close_block(w);
}

fin_status_t fin_cobs_encode(const uint8_t *in, size_t len, uint8_t *out, size_t cap, size_t *out_len)
{
    cobs_writer_t w;
    if ((in == NULL && len > 0) || out == NULL || out_len == NULL) {
        return FIN_ERR_ARG;
    }
    cw_start(&w, out, cap, 0);
    cw_put_all(&w, in, len);
    cw_finish(&w);
    if (w.pos > cap) {
        return FIN_ERR_NOSPACE;
    }
    *out_len = w.pos;
    return FIN_OK;
}

fin_status_t fin_cobs_decode(const uint8_t *in, size_t len, uint8_t *out, size_t cap, size_t *out_len)
{
    size_t r = 0;
    size_t w = 0;
    if ((in == NULL && len > 0) || (out == NULL && cap > 0) || out_len == NULL) {
        return FIN_ERR_ARG;
    }
    while (r < len) {
        size_t code = in[r++];
        if (code == 0) {
            return FIN_ERR_FRAMING;
        }
        size_t end = r + code - 1;
        if (end > len) {
            return FIN_ERR_FRAMING; /* the code byte claims more bytes than remain */
        }
        if (end - r > cap - w) {
            return FIN_ERR_NOSPACE;
        }
        for (; r < end; r++) {
            if (in[r] == 0) {
                return FIN_ERR_FRAMING;
            }
            out[w++] = in[r]; /* w < r always, so in-place decoding never overwrites unread input */
        }
        if (r < len && code < 0xFFu) {
            if (w >= cap) {
                return FIN_ERR_NOSPACE;
            }
            out[w++] = 0;
        }
    }
    *out_len = w;
    return FIN_OK;
}

static void put_le16(uint8_t *p, uint16_t v)
{
    p[0] = (uint8_t)v;
    p[1] = (uint8_t)(v >> 8);
}

static void put_le32(uint8_t *p, uint32_t v)
{
    put_le16(p, (uint16_t)v);
    put_le16(p + 2, (uint16_t)(v >> 16));
}

fin_status_t fin_frame_encode(uint8_t type, uint8_t seq, const uint8_t *payload, size_t len,
                              uint8_t *out, size_t cap, size_t *out_len)
{
    uint8_t header[FIN_HEADER_SIZE];
    uint8_t crc_bytes[FIN_CRC_SIZE];
    cobs_writer_t w;
    if ((payload == NULL && len > 0) || out == NULL || out_len == NULL) {
        return FIN_ERR_ARG;
    }
    if (len > FIN_MAX_PAYLOAD) {
        return FIN_ERR_LENGTH;
    }
    header[0] = type;
    header[1] = seq;
    put_le16(header + 2, (uint16_t)len);
    put_le32(crc_bytes, fin_crc32_update(fin_crc32(header, sizeof header), payload, len));
    if (cap < 1) {
        return FIN_ERR_NOSPACE;
    }
    out[0] = 0; /* leading delimiter: ends any garbage the receiver holds */
    cw_start(&w, out, cap, 1);
    cw_put_all(&w, header, sizeof header);
    cw_put_all(&w, payload, len);
    cw_put_all(&w, crc_bytes, sizeof crc_bytes);
    cw_finish(&w);
    cw_raw(&w, 0); /* trailing delimiter */
    if (w.pos > cap) {
        return FIN_ERR_NOSPACE;
    }
    *out_len = w.pos;
    return FIN_OK;
}

fin_status_t fin_frame_encode_msg(const fin_msg_t *msg, uint8_t seq, uint8_t *out, size_t cap, size_t *out_len)
{
    uint8_t payload[FIN_MAX_PAYLOAD];
    size_t len = 0;
    fin_status_t st;
    if (msg == NULL) {
        return FIN_ERR_ARG;
    }
    st = fin_msg_encode(msg, payload, sizeof payload, &len);
    if (st != FIN_OK) {
        return st;
    }
    return fin_frame_encode(msg->type, seq, payload, len, out, cap, out_len);
}

fin_status_t fin_frame_decoder_init(fin_frame_decoder_t *d)
{
    if (d == NULL) {
        return FIN_ERR_ARG;
    }
    memset(d, 0, sizeof *d);
    return FIN_OK;
}

static void track_sequence(fin_frame_decoder_t *d, uint8_t seq)
{
    if (d->have_seq && seq != (uint8_t)(d->last_seq + 1u)) {
        d->stats.sequence_gap++;
        d->stats.frames_lost += (uint8_t)(seq - d->last_seq - 1u);
    }
    d->have_seq = true;
    d->last_seq = seq;
}

/* Checks in protocol/framing.py's order: COBS, size, CRC, payload_len, sequence, type, payload size. */
static fin_status_t decode_chunk(fin_frame_decoder_t *d, size_t n, fin_msg_t *msg, uint8_t *seq)
{
    size_t raw_len = 0;
    if (fin_cobs_decode(d->buf, n, d->buf, sizeof d->buf, &raw_len) != FIN_OK) {
        d->stats.framing++;
        return FIN_PENDING;
    }
    if (raw_len < FIN_MIN_FRAME) {
        d->stats.length++;
        return FIN_PENDING;
    }
    size_t body = raw_len - FIN_CRC_SIZE;
    const uint8_t *c = d->buf + body;
    uint32_t crc = (uint32_t)c[0] | ((uint32_t)c[1] << 8) | ((uint32_t)c[2] << 16) | ((uint32_t)c[3] << 24);
    if (fin_crc32(d->buf, body) != crc) {
        d->stats.crc++;
        return FIN_PENDING;
    }
    size_t payload_len = (size_t)d->buf[2] | ((size_t)d->buf[3] << 8);
    size_t actual = body - FIN_HEADER_SIZE;
    if (payload_len != actual || payload_len > FIN_MAX_PAYLOAD) {
        d->stats.length++;
        return FIN_PENDING;
    }
    uint8_t type = d->buf[0];
    *seq = d->buf[1];
    track_sequence(d, *seq);
    fin_status_t st = fin_msg_decode(type, d->buf + FIN_HEADER_SIZE, actual, msg);
    msg->type = type;
    if (st == FIN_ERR_TYPE) {
        d->stats.unknown_type++;
        return FIN_ERR_TYPE;
    }
    if (st != FIN_OK) {
        d->stats.length++;
        return FIN_ERR_LENGTH;
    }
    d->stats.frames++;
    return FIN_OK;
}

fin_status_t fin_frame_decoder_feed(fin_frame_decoder_t *d, uint8_t byte, fin_msg_t *msg, uint8_t *seq)
{
    if (d == NULL || msg == NULL || seq == NULL) {
        return FIN_ERR_ARG;
    }
    if (byte != 0) {
        if (d->overflow) {
            return FIN_PENDING; /* dropping the rest of an oversize chunk */
        }
        if (d->len == sizeof d->buf) {
            d->stats.length++; /* counted once; the rest is dropped until the next 0x00 */
            d->overflow = true;
            d->len = 0;
            return FIN_PENDING;
        }
        d->buf[d->len++] = byte;
        return FIN_PENDING;
    }
    if (d->overflow) {
        d->overflow = false;
        return FIN_PENDING;
    }
    size_t n = d->len;
    d->len = 0;
    if (n == 0) {
        return FIN_PENDING; /* empty chunk: repeated delimiters */
    }
    return decode_chunk(d, n, msg, seq);
}
