/* CAN mapping tests: segmenter and reassembler against protocol/vectors/can.json, and the CAN link bridge. */
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include <cjson/cJSON.h>
#include <cmocka.h>

#include "fin_can.h"
#include "fin_can_link.h"
#include "fin_frame.h"

static cJSON *g_doc;

static char *read_file(const char *path)
{
    FILE *f = fopen(path, "rb");
    if (f == NULL) return NULL;
    fseek(f, 0, SEEK_END);
    long n = ftell(f);
    fseek(f, 0, SEEK_SET);
    char *buf = malloc((size_t)n + 1);
    if (buf != NULL && fread(buf, 1, (size_t)n, f) != (size_t)n) {
        free(buf);
        buf = NULL;
    }
    if (buf != NULL) buf[n] = '\0';
    fclose(f);
    return buf;
}

static int setup(void **state)
{
    (void)state;
    const char *env = getenv("FIN_VECTORS_DIR");
    const char *dirs[] = {env, "protocol/vectors", "../protocol/vectors"};
    char path[4096];
    for (size_t i = 0; i < 3; i++) {
        if (dirs[i] == NULL || dirs[i][0] == '\0') continue;
        snprintf(path, sizeof path, "%s/can.json", dirs[i]);
        char *text = read_file(path);
        if (text == NULL) continue;
        g_doc = cJSON_Parse(text);
        free(text);
        return g_doc == NULL ? -1 : 0;
    }
    fprintf(stderr, "cannot find can.json: set FIN_VECTORS_DIR to protocol/vectors\n");
    return -1;
}

static int teardown(void **state)
{
    (void)state;
    cJSON_Delete(g_doc);
    return 0;
}

/* Hex string -> bytes into out (cap); returns the length. */
static size_t unhex(const char *s, uint8_t *out, size_t cap)
{
    size_t n = strlen(s) / 2;
    assert_true(n <= cap);
    for (size_t i = 0; i < n; i++) {
        unsigned v = 0;
        assert_int_equal(sscanf(s + 2 * i, "%2x", &v), 1);
        out[i] = (uint8_t)v;
    }
    return n;
}

static const cJSON *item(const cJSON *o, const char *k)
{
    const cJSON *v = cJSON_GetObjectItemCaseSensitive(o, k);
    assert_non_null(v);
    return v;
}

static void frame_of(const cJSON *jf, bool fd, fin_port_can_frame_t *f)
{
    memset(f, 0, sizeof *f);
    f->id = (uint32_t)item(jf, "id")->valuedouble;
    f->len = (uint8_t)unhex(item(jf, "data_hex")->valuestring, f->data, sizeof f->data);
    f->flags = fd ? FIN_PORT_CAN_FD : 0u;
}

static void test_segmentation_vectors(void **state)
{
    (void)state;
    const cJSON *v;
    int count = 0;
    cJSON_ArrayForEach(v, item(g_doc, "valid")) {
        static uint8_t raw[FIN_MAX_FRAME];
        size_t len = unhex(item(v, "frame_hex")->valuestring, raw, sizeof raw);
        bool fd = cJSON_IsTrue(item(v, "fd"));
        fin_can_segmenter_t s;
        assert_int_equal(fin_can_segmenter_init(&s, raw, len, (uint8_t)item(v, "node")->valueint, fd), FIN_OK);
        static fin_can_rx_t rx;
        fin_can_rx_init(&rx, FIN_CAN_TIMEOUT_US);
        const cJSON *jf;
        int i = 0, n = cJSON_GetArraySize(item(v, "frames"));
        cJSON_ArrayForEach(jf, item(v, "frames")) {
            fin_port_can_frame_t want, got;
            frame_of(jf, fd, &want);
            assert_int_equal(fin_can_segmenter_next(&s, &got), FIN_OK);
            assert_int_equal(got.id, want.id);
            assert_int_equal(got.len, want.len);
            assert_memory_equal(got.data, want.data, want.len);
            const uint8_t *out = NULL;
            size_t out_len = 0;
            fin_status_t st = fin_can_rx_feed(&rx, &got, 0, &out, &out_len);
            if (++i == n) {
                assert_int_equal(st, FIN_OK);
                assert_int_equal(out_len, len);
                assert_memory_equal(out, raw, len);
            } else {
                assert_int_equal(st, FIN_PENDING);
            }
        }
        fin_port_can_frame_t extra;
        assert_int_equal(fin_can_segmenter_next(&s, &extra), FIN_PENDING);
        count++;
    }
    assert_true(count >= 10);
}

static void test_fault_sequence_vectors(void **state)
{
    (void)state;
    const cJSON *v;
    cJSON_ArrayForEach(v, item(g_doc, "sequences")) {
        static fin_can_rx_t rx;
        fin_can_rx_init(&rx, (uint64_t)item(v, "timeout_us")->valuedouble);
        const cJSON *want = item(v, "delivered"), *jf;
        int delivered = 0;
        cJSON_ArrayForEach(jf, item(v, "frames")) {
            fin_port_can_frame_t f;
            frame_of(jf, false, &f);
            const uint8_t *out = NULL;
            size_t out_len = 0;
            if (fin_can_rx_feed(&rx, &f, (uint64_t)item(jf, "t_us")->valuedouble, &out, &out_len) == FIN_OK) {
                static uint8_t expect[FIN_MAX_FRAME];
                const cJSON *w = cJSON_GetArrayItem(want, delivered++);
                assert_non_null(w);
                size_t n = unhex(w->valuestring, expect, sizeof expect);
                assert_int_equal(out_len, n);
                assert_memory_equal(out, expect, n);
            }
        }
        const cJSON *end = item(v, "end_us");
        if (cJSON_IsNumber(end)) fin_can_rx_poll(&rx, (uint64_t)end->valuedouble);
        const cJSON *e = item(v, "errors");
        const char *name = item(v, "name")->valuestring;
        print_message("%s\n", name);
        assert_int_equal(delivered, cJSON_GetArraySize(want));
        assert_int_equal(rx.stats.messages, (uint32_t)item(v, "messages")->valueint);
        assert_int_equal(rx.stats.lost, (uint32_t)item(e, "lost")->valueint);
        assert_int_equal(rx.stats.out_of_order, (uint32_t)item(e, "out_of_order")->valueint);
        assert_int_equal(rx.stats.integrity, (uint32_t)item(e, "integrity")->valueint);
        assert_int_equal(rx.stats.length, (uint32_t)item(e, "length")->valueint);
        assert_int_equal(rx.stats.timeout, (uint32_t)item(e, "timeout")->valueint);
    }
}

static void test_id_and_arguments(void **state)
{
    (void)state;
    uint32_t id = 0;
    assert_int_equal(fin_can_make_id(FIN_MSG_ESTOP, 0, true, 0, 0, &id), FIN_OK);
    uint32_t samples = 0;
    assert_int_equal(fin_can_make_id(FIN_MSG_SAMPLES, 1, false, 0, 0, &samples), FIN_OK);
    assert_true(id < samples);
    assert_int_equal(fin_can_make_id(FIN_MSG_ACK, FIN_CAN_MAX_NODE + 1u, true, 0, 0, &id), FIN_ERR_ARG);
    fin_can_id_t f;
    assert_int_equal(fin_can_make_id(0x85, 17, true, 5, 113, &id), FIN_OK);
    fin_can_parse_id(id, &f);
    assert_int_equal(f.type, 0x85);
    assert_int_equal(f.node, 17);
    assert_true(f.last);
    assert_int_equal(f.msg_seq, 5);
    assert_int_equal(f.index, 113);
    fin_can_segmenter_t s;
    uint8_t raw[4] = {0};
    assert_int_equal(fin_can_segmenter_init(&s, raw, sizeof raw, 1, false), FIN_ERR_LENGTH);
    assert_int_equal(fin_can_fd_length(9), 12);
    assert_int_equal(fin_can_fd_length(64), 64);
}

/* A fake CAN port: a ring of frames each way, and a write budget to simulate full mailboxes. */
typedef struct {
    fin_port_can_frame_t in[256], out[512];
    size_t in_len, in_off, out_len;
    size_t budget;
    uint64_t now;
} fake_can_t;

static uint64_t fake_now(void *ctx) { return ((fake_can_t *)ctx)->now; }
static fin_status_t fake_read(void *ctx, fin_port_can_frame_t *f)
{
    fake_can_t *c = ctx;
    if (c->in_off == c->in_len) return FIN_PENDING;
    *f = c->in[c->in_off++];
    return FIN_OK;
}
static fin_status_t fake_write(void *ctx, const fin_port_can_frame_t *f)
{
    fake_can_t *c = ctx;
    if (c->budget == 0u || c->out_len == 512u) return FIN_ERR_NOSPACE;
    c->budget--;
    c->out[c->out_len++] = *f;
    return FIN_OK;
}

static void test_link_carries_frames_both_ways(void **state)
{
    (void)state;
    static fake_can_t can;
    static fin_can_link_t link;
    memset(&can, 0, sizeof can);
    fin_port_can_t port = {&can, fake_now, fake_read, fake_write};
    assert_int_equal(fin_can_link_init(&link, &port, 0, false), FIN_ERR_ARG); /* 0 is the broadcast node */
    assert_int_equal(fin_can_link_init(&link, &port, 3, false), FIN_OK);

    /* device -> host: an ACK written as serial bytes becomes two classic CAN frames for node 3 */
    fin_msg_t ack = {.type = FIN_MSG_ACK};
    ack.as.ack.command = FIN_MSG_START;
    ack.as.ack.command_seq = 9;
    uint8_t wire[64];
    size_t wire_len = 0;
    assert_int_equal(fin_frame_encode_msg(&ack, 4, wire, sizeof wire, &wire_len), FIN_OK);
    can.budget = 1; /* the mailbox takes one frame: the link holds the rest and refuses further bytes */
    size_t took = fin_can_link_serial_write(&link, wire, wire_len);
    assert_int_equal(can.out_len, 1);
    can.budget = 100;
    took += fin_can_link_serial_write(&link, wire + took, wire_len - took);
    assert_int_equal(took, wire_len);
    assert_int_equal(can.out_len, 2);
    fin_can_id_t id;
    fin_can_parse_id(can.out[1].id, &id);
    assert_int_equal(id.type, FIN_MSG_ACK);
    assert_int_equal(id.node, 3);
    assert_true(id.last);

    /* host -> device: an ESTOP to the broadcast node, a HEARTBEAT to node 5 (ignored), a TARE to node 3 */
    fin_msg_t m = {.type = FIN_MSG_ESTOP};
    uint8_t raw[FIN_MAX_FRAME];
    size_t raw_len = 0, stuffed = 0;
    uint8_t stuffed_buf[64];
    fin_frame_encode_msg(&m, 1, stuffed_buf, sizeof stuffed_buf, &stuffed);
    fin_cobs_decode(stuffed_buf + 1, stuffed - 2, raw, sizeof raw, &raw_len);
    fin_can_segmenter_t s;
    fin_can_segmenter_init(&s, raw, raw_len, 0, false);
    while (fin_can_segmenter_next(&s, &can.in[can.in_len]) == FIN_OK) can.in_len++;
    m.type = FIN_MSG_HEARTBEAT;
    m.as.heartbeat.host_time_ms = 5;
    fin_frame_encode_msg(&m, 2, stuffed_buf, sizeof stuffed_buf, &stuffed);
    fin_cobs_decode(stuffed_buf + 1, stuffed - 2, raw, sizeof raw, &raw_len);
    fin_can_segmenter_init(&s, raw, raw_len, 5, false);
    while (fin_can_segmenter_next(&s, &can.in[can.in_len]) == FIN_OK) can.in_len++;
    m.type = FIN_MSG_TARE;
    m.as.tare.samples = 500;
    fin_frame_encode_msg(&m, 3, stuffed_buf, sizeof stuffed_buf, &stuffed);
    fin_cobs_decode(stuffed_buf + 1, stuffed - 2, raw, sizeof raw, &raw_len);
    fin_can_segmenter_init(&s, raw, raw_len, 3, false);
    while (fin_can_segmenter_next(&s, &can.in[can.in_len]) == FIN_OK) can.in_len++;

    fin_frame_decoder_t dec;
    fin_frame_decoder_init(&dec);
    uint8_t types[4];
    int n = 0;
    uint8_t buf[7];
    size_t got;
    while ((got = fin_can_link_serial_read(&link, buf, sizeof buf)) > 0u) { /* small reads: partial copies */
        for (size_t i = 0; i < got; i++) {
            fin_msg_t out;
            uint8_t seq;
            if (fin_frame_decoder_feed(&dec, buf[i], &out, &seq) == FIN_OK && n < 4) types[n++] = out.type;
        }
    }
    assert_int_equal(n, 2);
    assert_int_equal(types[0], FIN_MSG_ESTOP);
    assert_int_equal(types[1], FIN_MSG_TARE);
    assert_true(link.rx_ignored >= 1u);
    assert_int_equal(dec.stats.crc + dec.stats.framing + dec.stats.length, 0);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_segmentation_vectors),
        cmocka_unit_test(test_fault_sequence_vectors),
        cmocka_unit_test(test_id_and_arguments),
        cmocka_unit_test(test_link_carries_frames_both_ways),
    };
    return cmocka_run_group_tests(tests, setup, teardown);
}
