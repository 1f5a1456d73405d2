/* Framing: CRC-32, COBS, frame encoding and a resynchronising stream decoder that counts every error. */
#ifndef FIN_FRAME_H
#define FIN_FRAME_H

#include <stdbool.h>
#include <stddef.h>
#include <stdint.h>

#include "fin_messages.h"
#include "fin_status.h"

/* Smallest decoded frame: header + CRC with an empty payload. */
#define FIN_MIN_FRAME (FIN_HEADER_SIZE + FIN_CRC_SIZE)

/* CRC-32 as zlib.crc32 (poly 0x04C11DB7 reflected, init and final xor 0xFFFFFFFF). */
uint32_t fin_crc32(const uint8_t *data, size_t len);
/* Continue a CRC: fin_crc32_update(fin_crc32(a, n), b, m) == fin_crc32(a | b); start from 0. */
uint32_t fin_crc32_update(uint32_t crc, const uint8_t *data, size_t len);

/* COBS-encode in[0..len) into out[0..cap) (no delimiters), exactly as Python's cobs.encode.
   FIN_ERR_ARG NULL; FIN_ERR_NOSPACE cap too small (needs at most len + len / 254 + 1). */
fin_status_t fin_cobs_encode(const uint8_t *in, size_t len, uint8_t *out, size_t cap, size_t *out_len);
/* COBS-decode in[0..len) into out[0..cap); out may equal in (decoding in place is safe).
   FIN_ERR_FRAMING a zero byte or a code byte that claims more bytes than remain; FIN_ERR_NOSPACE cap too small. */
fin_status_t fin_cobs_decode(const uint8_t *in, size_t len, uint8_t *out, size_t cap, size_t *out_len);

/* 0x00 COBS(type | seq | payload_len u16 LE | payload | crc32 u32 LE) 0x00 into out[0..cap).
   FIN_ERR_ARG NULL; FIN_ERR_LENGTH len > FIN_MAX_PAYLOAD; FIN_ERR_NOSPACE cap too small (FIN_MAX_ENCODED + 1
   always suffices: the extra byte is the leading delimiter). */
fin_status_t fin_frame_encode(uint8_t type, uint8_t seq, const uint8_t *payload, size_t len,
                              uint8_t *out, size_t cap, size_t *out_len);
/* fin_msg_encode then fin_frame_encode (uses FIN_MAX_PAYLOAD bytes of stack); their errors pass through. */
fin_status_t fin_frame_encode_msg(const fin_msg_t *msg, uint8_t seq, uint8_t *out, size_t cap, size_t *out_len);

/* What a decoder has seen: one count per error kind (as protocol/framing.py), frames delivered, frames lost. */
typedef struct {
    uint32_t framing;      /* COBS invalid */
    uint32_t length;       /* chunk too long, frame too short, payload_len wrong, payload size wrong for the type */
    uint32_t crc;          /* CRC mismatch */
    uint32_t unknown_type; /* intact frame of an undefined type */
    uint32_t sequence_gap; /* seq other than last + 1 (mod 256); the frame is still delivered */
    uint32_t frames;       /* intact, known, well-sized frames (FIN_OK returns) */
    uint32_t frames_lost;  /* sum of (seq - last - 1) mod 256 over the gaps */
} fin_frame_stats_t;

/* Stream decoder state; treat the fields other than stats as private. */
typedef struct {
    uint8_t buf[FIN_MAX_ENCODED]; /* pending bytes since the last 0x00, COBS-decoded in place */
    size_t len;                   /* pending byte count */
    bool overflow;                /* more than FIN_MAX_ENCODED pending: dropping until the next 0x00 */
    bool have_seq;                /* last_seq is valid */
    uint8_t last_seq;
    fin_frame_stats_t stats;
} fin_frame_decoder_t;

/* Empty state, zero counts. FIN_ERR_ARG if d is NULL. */
fin_status_t fin_frame_decoder_init(fin_frame_decoder_t *d);

/* Feed one byte. FIN_PENDING: nothing complete (also after a framing, crc or length error found before the
   header could be trusted). FIN_OK: an intact frame ended here; *msg and *seq hold it.
   FIN_ERR_TYPE / FIN_ERR_LENGTH: an intact frame (CRC and payload_len good, sequence tracked) whose type is
   unknown / payload size is wrong for its type; msg->type and *seq are set so the caller can NACK.
   FIN_ERR_ARG: d, msg or seq is NULL (nothing consumed). Every error is counted in d->stats. */
fin_status_t fin_frame_decoder_feed(fin_frame_decoder_t *d, uint8_t byte, fin_msg_t *msg, uint8_t *seq);

#endif /* FIN_FRAME_H */
