/* libFuzzer harness: arbitrary bytes through the stream decoder; every delivered frame must re-encode and re-decode. */
#include <stddef.h>
#include <stdint.h>
#include <stdlib.h>
#include <string.h>

#include "fin_frame.h"

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size);

static fin_frame_decoder_t g_dec;
static fin_frame_decoder_t g_check;

static uint32_t error_total(const fin_frame_stats_t *s)
{
    return s->framing + s->length + s->crc + s->unknown_type + s->sequence_gap;
}

/* Re-frame a delivered message and decode it again: the same type, seq and payload must come back. */
static void check_round_trip(const fin_msg_t *msg, uint8_t seq)
{
    static uint8_t frame[FIN_MAX_ENCODED + 1];
    static uint8_t p1[FIN_MAX_PAYLOAD];
    static uint8_t p2[FIN_MAX_PAYLOAD];
    size_t flen = 0;
    size_t n1 = 0;
    size_t n2 = 0;
    fin_msg_t again;
    uint8_t seq2 = 0;
    fin_status_t st = FIN_PENDING;
    if (fin_msg_encode(msg, p1, sizeof p1, &n1) != FIN_OK ||
        fin_frame_encode_msg(msg, seq, frame, sizeof frame, &flen) != FIN_OK) {
        abort();
    }
    if (flen > FIN_MAX_ENCODED + 1 || frame[0] != 0 || frame[flen - 1] != 0 || memchr(frame + 1, 0, flen - 2) != NULL) {
        abort();
    }
    fin_frame_decoder_init(&g_check);
    for (size_t i = 0; i < flen; i++) {
        st = fin_frame_decoder_feed(&g_check, frame[i], &again, &seq2);
        if (st != FIN_PENDING && i + 1 != flen) {
            abort();
        }
    }
    if (st != FIN_OK || seq2 != seq || again.type != msg->type || fin_msg_encode(&again, p2, sizeof p2, &n2) != FIN_OK ||
        n1 != n2 || memcmp(p1, p2, n1) != 0) {
        abort();
    }
}

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size)
{
    fin_msg_t msg;
    uint8_t seq = 0;
    uint32_t ok = 0;
    uint32_t errors_before = 0;
    fin_frame_decoder_init(&g_dec);
    for (size_t i = 0; i < size; i++) {
        errors_before = error_total(&g_dec.stats);
        fin_status_t st = fin_frame_decoder_feed(&g_dec, data[i], &msg, &seq);
        if (g_dec.len > sizeof g_dec.buf) {
            abort();
        }
        if (st == FIN_OK) {
            ok++;
            check_round_trip(&msg, seq);
        } else if (st == FIN_ERR_TYPE || st == FIN_ERR_LENGTH) {
            if (error_total(&g_dec.stats) == errors_before) {
                abort(); /* an error return is always counted */
            }
        } else if (st != FIN_PENDING) {
            abort();
        }
        if (data[i] != 0 && st != FIN_PENDING) {
            abort(); /* only a delimiter completes a frame */
        }
    }
    if (ok != g_dec.stats.frames) {
        abort();
    }
    return 0;
}
