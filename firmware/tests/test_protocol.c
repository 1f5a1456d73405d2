/* Protocol tests: the generated codec and the framing against the shared vectors in protocol/vectors (valid.json, malformed.json). */
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include <cmocka.h>
#include <cjson/cJSON.h>

#include "fin_frame.h"
#include "fin_messages.h"
#include "fin_messages_json.h"

/* ---- vectors ------------------------------------------------------------------------------------------------ */

static cJSON *g_valid;     /* the "vectors" array of valid.json */
static cJSON *g_malformed; /* the "vectors" array of malformed.json */
static cJSON *g_docs[2];

static char *read_file(const char *path)
{
    FILE *f = fopen(path, "rb");
    if (f == NULL) {
        return NULL;
    }
    fseek(f, 0, SEEK_END);
    long n = ftell(f);
    fseek(f, 0, SEEK_SET);
    char *buf = malloc((size_t)n + 1);
    if (buf != NULL && fread(buf, 1, (size_t)n, f) != (size_t)n) {
        free(buf);
        buf = NULL;
    }
    if (buf != NULL) {
        buf[n] = '\0';
    }
    fclose(f);
    return buf;
}

/* FIN_VECTORS_DIR, else protocol/vectors (run from the repo root), else ../protocol/vectors (from firmware/). */
static cJSON *load_vectors(const char *file, cJSON **doc_out)
{
    const char *env = getenv("FIN_VECTORS_DIR");
    const char *dirs[] = {env, "protocol/vectors", "../protocol/vectors"};
    char path[4096];
    for (size_t i = 0; i < sizeof dirs / sizeof dirs[0]; i++) {
        if (dirs[i] == NULL || dirs[i][0] == '\0') {
            continue;
        }
        snprintf(path, sizeof path, "%s/%s", dirs[i], file);
        char *text = read_file(path);
        if (text == NULL) {
            if (i == 0) {
                fprintf(stderr, "FIN_VECTORS_DIR=%s has no %s\n", env, file);
                return NULL;
            }
            continue;
        }
        cJSON *doc = cJSON_Parse(text);
        free(text);
        if (doc == NULL) {
            fprintf(stderr, "%s: not valid JSON\n", path);
            return NULL;
        }
        *doc_out = doc;
        return cJSON_GetObjectItemCaseSensitive(doc, "vectors");
    }
    fprintf(stderr, "cannot find %s: set FIN_VECTORS_DIR to protocol/vectors\n", file);
    return NULL;
}

typedef struct {
    uint8_t *data;
    size_t len;
} bytes_t;

static int hex_nibble(char c)
{
    if (c >= '0' && c <= '9') {
        return c - '0';
    }
    if (c >= 'a' && c <= 'f') {
        return c - 'a' + 10;
    }
    if (c >= 'A' && c <= 'F') {
        return c - 'A' + 10;
    }
    return -1;
}

/* The bytes of a vector's hex string field (fails the test on bad hex); free .data after. */
static bytes_t hex_field(const cJSON *v, const char *key)
{
    const cJSON *s = cJSON_GetObjectItemCaseSensitive(v, key);
    assert_true(cJSON_IsString(s));
    size_t n = strlen(s->valuestring);
    assert_int_equal(n % 2, 0);
    bytes_t b = {malloc(n / 2 + 1), n / 2};
    assert_non_null(b.data);
    for (size_t i = 0; i < b.len; i++) {
        int hi = hex_nibble(s->valuestring[2 * i]);
        int lo = hex_nibble(s->valuestring[2 * i + 1]);
        assert_true(hi >= 0 && lo >= 0);
        b.data[i] = (uint8_t)(hi * 16 + lo);
    }
    return b;
}

static int int_field(const cJSON *v, const char *key)
{
    const cJSON *n = cJSON_GetObjectItemCaseSensitive(v, key);
    assert_true(cJSON_IsNumber(n));
    return n->valueint;
}

static const char *vector_name(const cJSON *v)
{
    const cJSON *n = cJSON_GetObjectItemCaseSensitive(v, "name");
    return cJSON_IsString(n) ? n->valuestring : "?";
}

/* The message a valid vector describes, built from its "type" and "fields". */
static void vector_message(const cJSON *v, fin_msg_t *msg)
{
    const cJSON *t = cJSON_GetObjectItemCaseSensitive(v, "type");
    assert_true(cJSON_IsString(t));
    int type = fin_msg_type_from_name(t->valuestring);
    assert_int_equal(type, int_field(v, "type_id"));
    assert_int_equal(fin_msg_from_json((uint8_t)type, cJSON_GetObjectItemCaseSensitive(v, "fields"), msg), FIN_OK);
}

static void assert_bytes_equal(const uint8_t *got, size_t got_len, const bytes_t *want, const char *what)
{
    if (got_len != want->len || memcmp(got, want->data, got_len) != 0) {
        fprintf(stderr, "%s: %zu bytes, expected %zu:\n  got ", what, got_len, want->len);
        for (size_t i = 0; i < got_len; i++) {
            fprintf(stderr, "%02x", got[i]);
        }
        fprintf(stderr, "\n want ");
        for (size_t i = 0; i < want->len; i++) {
            fprintf(stderr, "%02x", want->data[i]);
        }
        fprintf(stderr, "\n");
        fail_msg("%s differs", what);
    }
}

static void assert_fields_equal(const fin_msg_t *msg, const cJSON *v)
{
    cJSON *got = fin_msg_to_json(msg);
    assert_non_null(got);
    const cJSON *want = cJSON_GetObjectItemCaseSensitive(v, "fields");
    if (!cJSON_Compare(got, want, 1)) {
        char *g = cJSON_PrintUnformatted(got);
        char *w = cJSON_PrintUnformatted(want);
        fprintf(stderr, "fields of %s:\n  got  %s\n  want %s\n", vector_name(v), g, w);
        free(g);
        free(w);
        cJSON_Delete(got);
        fail_msg("decoded fields differ");
    }
    cJSON_Delete(got);
}

/* ---- one test per valid vector ---------------------------------------------------------------------------- */

static void test_valid_vector(void **state)
{
    const cJSON *v = *state;
    fin_msg_t msg;
    fin_msg_t decoded;
    uint8_t payload[FIN_MAX_PAYLOAD];
    uint8_t frame[FIN_MAX_ENCODED + 1];
    size_t len = 0;
    uint8_t seq = 0;
    uint8_t want_seq = (uint8_t)int_field(v, "seq");
    bytes_t want_payload = hex_field(v, "payload_hex");
    bytes_t want_frame = hex_field(v, "hex");

    /* fields -> payload -> frame */
    vector_message(v, &msg);
    assert_int_equal(fin_msg_encode(&msg, payload, sizeof payload, &len), FIN_OK);
    assert_bytes_equal(payload, len, &want_payload, "fin_msg_encode payload");
    assert_int_equal(fin_frame_encode_msg(&msg, want_seq, frame, sizeof frame, &len), FIN_OK);
    assert_bytes_equal(frame, len, &want_frame, "fin_frame_encode_msg frame");

    /* frame bytes -> exactly one frame with the same fields and seq, FIN_OK only on the last byte */
    fin_frame_decoder_t d;
    int frames = 0;
    assert_int_equal(fin_frame_decoder_init(&d), FIN_OK);
    for (size_t i = 0; i < want_frame.len; i++) {
        fin_status_t st = fin_frame_decoder_feed(&d, want_frame.data[i], &decoded, &seq);
        if (i + 1 < want_frame.len) {
            assert_int_equal(st, FIN_PENDING);
        } else {
            assert_int_equal(st, FIN_OK);
            frames++;
        }
    }
    assert_int_equal(frames, 1);
    assert_int_equal(d.stats.frames, 1);
    assert_int_equal(d.stats.framing + d.stats.length + d.stats.crc + d.stats.unknown_type + d.stats.sequence_gap, 0);
    assert_int_equal(seq, want_seq);
    assert_int_equal(decoded.type, int_field(v, "type_id"));
    assert_string_equal(fin_msg_name(decoded.type), cJSON_GetObjectItemCaseSensitive(v, "type")->valuestring);
    assert_fields_equal(&decoded, v);

    /* the decoded message encodes back to the vector's payload; a wrong size is refused */
    assert_int_equal(fin_msg_encode(&decoded, payload, sizeof payload, &len), FIN_OK);
    assert_bytes_equal(payload, len, &want_payload, "re-encoded payload");
    assert_int_equal(fin_msg_decode(decoded.type, payload, len, &msg), FIN_OK);
    assert_int_equal(fin_msg_decode(decoded.type, payload, len + 1, &msg), FIN_ERR_LENGTH);
    if (len > 0) {
        assert_int_equal(fin_msg_decode(decoded.type, payload, len - 1, &msg), FIN_ERR_LENGTH);
    }

    free(want_payload.data);
    free(want_frame.data);
}

/* ---- one test per malformed vector ------------------------------------------------------------------------ */

static uint32_t expected_count(const cJSON *errors, const char *kind)
{
    const cJSON *n = cJSON_GetObjectItemCaseSensitive(errors, kind);
    return cJSON_IsNumber(n) ? (uint32_t)n->valueint : 0u;
}

static void test_malformed_vector(void **state)
{
    const cJSON *v = *state;
    static const char *const kinds[] = {"framing", "length", "crc", "unknown_type", "sequence_gap"};
    const cJSON *errors = cJSON_GetObjectItemCaseSensitive(v, "errors");
    const cJSON *frames = cJSON_GetObjectItemCaseSensitive(v, "frames");
    const cJSON *it;
    assert_true(cJSON_IsObject(errors));
    assert_true(cJSON_IsArray(frames));
    cJSON_ArrayForEach(it, errors)
    {
        size_t k = 0;
        while (k < 5 && strcmp(kinds[k], it->string) != 0) {
            k++;
        }
        if (k == 5) {
            fail_msg("%s: unknown error kind %s in the vector", vector_name(v), it->string);
        }
    }

    bytes_t in = hex_field(v, "hex");
    fin_frame_decoder_t d;
    fin_msg_t msg;
    uint8_t seq;
    int delivered = 0;
    uint32_t type_errors = 0;
    assert_int_equal(fin_frame_decoder_init(&d), FIN_OK);
    for (size_t i = 0; i < in.len; i++) {
        fin_status_t st = fin_frame_decoder_feed(&d, in.data[i], &msg, &seq);
        if (st == FIN_OK) {
            const cJSON *want = cJSON_GetArrayItem(frames, delivered);
            assert_non_null(want);
            assert_string_equal(fin_msg_name(msg.type), want->valuestring);
            delivered++;
        } else if (st == FIN_ERR_TYPE) {
            type_errors++;
        } else if (st != FIN_PENDING) {
            assert_int_equal(st, FIN_ERR_LENGTH);
        }
    }
    assert_int_equal(delivered, cJSON_GetArraySize(frames));
    assert_int_equal(d.stats.frames, (uint32_t)delivered);
    assert_int_equal(d.stats.framing, expected_count(errors, "framing"));
    assert_int_equal(d.stats.length, expected_count(errors, "length"));
    assert_int_equal(d.stats.crc, expected_count(errors, "crc"));
    assert_int_equal(d.stats.unknown_type, expected_count(errors, "unknown_type"));
    assert_int_equal(d.stats.sequence_gap, expected_count(errors, "sequence_gap"));
    assert_int_equal(type_errors, d.stats.unknown_type);
    if (cJSON_GetObjectItemCaseSensitive(v, "reencoded_payload_hex") != NULL) { /* the string/NaN rule */
        bytes_t want = hex_field(v, "reencoded_payload_hex");
        uint8_t payload[FIN_MAX_PAYLOAD];
        size_t len = 0;
        assert_true(delivered > 0);
        assert_int_equal(fin_msg_encode(&msg, payload, sizeof payload, &len), FIN_OK);
        assert_bytes_equal(payload, len, &want, "decoded then re-encoded payload");
        free(want.data);
    }
    free(in.data);
}

/* ---- streams built from the valid vectors ----------------------------------------------------------------- */

static uint32_t xorshift32(uint32_t *s)
{
    uint32_t x = *s;
    x ^= x << 13;
    x ^= x >> 17;
    x ^= x << 5;
    *s = x;
    return x;
}

/* Every valid vector once, in order, with 0..40 bytes of seeded random garbage (zeros included) between. */
static void test_stream_with_garbage(void **state)
{
    (void)state;
    int n = cJSON_GetArraySize(g_valid);
    uint32_t rng = 0x5EED1234u;
    for (int round = 0; round < 20; round++) {
        fin_frame_decoder_t d;
        fin_msg_t msg;
        uint8_t seq;
        int next = 0;
        assert_int_equal(fin_frame_decoder_init(&d), FIN_OK);
        for (int i = 0; i < n; i++) {
            const cJSON *v = cJSON_GetArrayItem(g_valid, i);
            uint32_t garbage = xorshift32(&rng) % 41u;
            for (uint32_t g = 0; g < garbage; g++) {
                uint8_t b = (uint8_t)xorshift32(&rng);
                if (fin_frame_decoder_feed(&d, b, &msg, &seq) == FIN_OK) {
                    fail_msg("round %d: garbage decoded as a frame", round);
                }
            }
            bytes_t frame = hex_field(v, "hex");
            for (size_t k = 0; k < frame.len; k++) {
                if (fin_frame_decoder_feed(&d, frame.data[k], &msg, &seq) == FIN_OK) {
                    assert_int_equal(next, i);
                    assert_int_equal(k, frame.len - 1);
                    assert_int_equal(seq, int_field(v, "seq"));
                    assert_fields_equal(&msg, v);
                    next++;
                }
            }
            free(frame.data);
        }
        assert_int_equal(next, n);
        assert_int_equal(d.stats.frames, (uint32_t)n);
    }
}

/* All valid vectors back to back: FIN_PENDING on every byte but each frame's last; gaps counted as Python does. */
static void test_concatenated_byte_at_a_time(void **state)
{
    (void)state;
    int n = cJSON_GetArraySize(g_valid);
    fin_frame_decoder_t d;
    fin_msg_t msg;
    uint8_t seq;
    uint32_t gaps = 0;
    uint32_t lost = 0;
    int last = -1;
    assert_int_equal(fin_frame_decoder_init(&d), FIN_OK);
    for (int i = 0; i < n; i++) {
        const cJSON *v = cJSON_GetArrayItem(g_valid, i);
        int s = int_field(v, "seq");
        if (last >= 0 && s != ((last + 1) & 0xFF)) {
            gaps++;
            lost += (uint32_t)((s - last - 1) & 0xFF);
        }
        last = s;
        bytes_t frame = hex_field(v, "hex");
        for (size_t k = 0; k < frame.len; k++) {
            fin_status_t st = fin_frame_decoder_feed(&d, frame.data[k], &msg, &seq);
            assert_int_equal(st, k + 1 == frame.len ? FIN_OK : FIN_PENDING);
        }
        free(frame.data);
    }
    assert_int_equal(d.stats.frames, (uint32_t)n);
    assert_int_equal(d.stats.sequence_gap, gaps);
    assert_int_equal(d.stats.frames_lost, lost);
}

/* ---- framing unit tests ----------------------------------------------------------------------------------- */

static void test_crc32_check_value(void **state)
{
    (void)state;
    const uint8_t check[] = "123456789";
    assert_int_equal(fin_crc32(check, 9), 0xCBF43926u);
    assert_int_equal(fin_crc32_update(fin_crc32(check, 4), check + 4, 5), 0xCBF43926u);
    assert_int_equal(fin_crc32(NULL, 0), 0u);
}

static void test_encode_refuses_small_buffer(void **state)
{
    (void)state;
    int n = cJSON_GetArraySize(g_valid);
    uint8_t out[FIN_MAX_ENCODED + 1];
    uint8_t payload[FIN_MAX_PAYLOAD];
    for (int i = 0; i < n; i++) {
        const cJSON *v = cJSON_GetArrayItem(g_valid, i);
        fin_msg_t msg;
        size_t len = 0;
        size_t plen = 0;
        vector_message(v, &msg);
        assert_int_equal(fin_frame_encode_msg(&msg, 0, out, sizeof out, &len), FIN_OK);
        assert_int_equal(fin_frame_encode_msg(&msg, 0, out, len, &len), FIN_OK);
        size_t exact = len;
        for (size_t cap = 0; cap < exact; cap += (cap < 16 || cap + 16 > exact) ? 1 : 7) {
            size_t got = 12345;
            assert_int_equal(fin_frame_encode_msg(&msg, 0, out, cap, &got), FIN_ERR_NOSPACE);
            assert_int_equal(got, 12345);
        }
        assert_int_equal(fin_msg_encode(&msg, payload, sizeof payload, &plen), FIN_OK);
        if (plen > 0) {
            assert_int_equal(fin_msg_encode(&msg, payload, plen - 1, &len), FIN_ERR_NOSPACE);
        }
    }
    assert_int_equal(fin_frame_encode(1, 0, payload, FIN_MAX_PAYLOAD + 1, out, sizeof out, &(size_t){0}),
                     FIN_ERR_LENGTH);
}

static void test_encode_rejects_bad_messages(void **state)
{
    (void)state;
    fin_msg_t msg;
    uint8_t out[FIN_MAX_PAYLOAD];
    size_t len = 0;
    memset(&msg, 0, sizeof msg);
    msg.type = 0x7F;
    assert_int_equal(fin_msg_encode(&msg, out, sizeof out, &len), FIN_ERR_TYPE);
    assert_null(fin_msg_name(0x7F));
    msg.type = FIN_MSG_SAMPLES;
    msg.as.samples.count = FIN_MSG_SAMPLES_MAX_COUNT + 1;
    assert_int_equal(fin_msg_encode(&msg, out, sizeof out, &len), FIN_ERR_ARG);
    memset(&msg, 0, sizeof msg);
    msg.type = FIN_MSG_INFO;
    memset(msg.as.info.device_id, 'x', sizeof msg.as.info.device_id); /* no room left for the NUL */
    assert_int_equal(fin_msg_encode(&msg, out, sizeof out, &len), FIN_ERR_ARG);
    msg.as.info.device_id[sizeof msg.as.info.device_id - 1] = '\0'; /* exactly 16 bytes fits */
    assert_int_equal(fin_msg_encode(&msg, out, sizeof out, &len), FIN_OK);
    assert_int_equal(fin_msg_encode(NULL, out, sizeof out, &len), FIN_ERR_ARG);
    assert_int_equal(fin_frame_decoder_init(NULL), FIN_ERR_ARG);
}

/* A sequence gap from frames built here: seq 10 then 15 is one gap and four frames lost; both delivered. */
static void test_sequence_gap_counts_lost_frames(void **state)
{
    (void)state;
    fin_msg_t msg;
    fin_msg_t got;
    uint8_t out[64];
    size_t len = 0;
    uint8_t seq = 0;
    int delivered = 0;
    fin_frame_decoder_t d;
    memset(&msg, 0, sizeof msg);
    msg.type = FIN_MSG_HEARTBEAT;
    assert_int_equal(fin_frame_decoder_init(&d), FIN_OK);
    const uint8_t seqs[] = {10, 15, 16};
    for (size_t i = 0; i < sizeof seqs; i++) {
        assert_int_equal(fin_frame_encode_msg(&msg, seqs[i], out, sizeof out, &len), FIN_OK);
        for (size_t k = 0; k < len; k++) {
            if (fin_frame_decoder_feed(&d, out[k], &got, &seq) == FIN_OK) {
                assert_int_equal(seq, seqs[i]);
                delivered++;
            }
        }
    }
    assert_int_equal(delivered, 3);
    assert_int_equal(d.stats.sequence_gap, 1);
    assert_int_equal(d.stats.frames_lost, 4);
}

/* A CRC-intact frame of an unknown type or a wrong size is reported so the device can NACK it. */
static void test_nackable_errors_report_type_and_seq(void **state)
{
    (void)state;
    uint8_t out[64];
    size_t len = 0;
    uint8_t seq = 0;
    fin_msg_t got;
    fin_frame_decoder_t d;
    const uint8_t short_payload[3] = {1, 2, 3};
    assert_int_equal(fin_frame_decoder_init(&d), FIN_OK);
    assert_int_equal(fin_frame_encode(0x3E, 42, short_payload, 3, out, sizeof out, &len), FIN_OK);
    fin_status_t st = FIN_PENDING;
    for (size_t k = 0; k < len; k++) {
        st = fin_frame_decoder_feed(&d, out[k], &got, &seq);
    }
    assert_int_equal(st, FIN_ERR_TYPE);
    assert_int_equal(got.type, 0x3E);
    assert_int_equal(seq, 42);
    assert_int_equal(fin_frame_encode(FIN_MSG_SET_GAIT, 43, short_payload, 3, out, sizeof out, &len), FIN_OK);
    for (size_t k = 0; k < len; k++) {
        st = fin_frame_decoder_feed(&d, out[k], &got, &seq);
    }
    assert_int_equal(st, FIN_ERR_LENGTH);
    assert_int_equal(got.type, FIN_MSG_SET_GAIT);
    assert_int_equal(seq, 43);
    assert_int_equal(d.stats.unknown_type, 1);
    assert_int_equal(d.stats.length, 1);
    assert_int_equal(d.stats.frames, 0);
}

/* COBS edge cases around the 254-byte block, checked by round trip and by the known overhead. */
static void test_cobs_block_boundaries(void **state)
{
    (void)state;
    static uint8_t in[FIN_MAX_FRAME];
    static uint8_t enc[FIN_MAX_ENCODED];
    static uint8_t dec[FIN_MAX_FRAME];
    size_t sizes[] = {0, 1, 253, 254, 255, 508, 509, FIN_MAX_FRAME};
    for (size_t z = 0; z < sizeof sizes / sizeof sizes[0]; z++) {
        for (int zeros = 0; zeros < 2; zeros++) {
            size_t n = sizes[z];
            size_t elen = 0;
            size_t dlen = 0;
            for (size_t i = 0; i < n; i++) {
                in[i] = (uint8_t)(zeros && i % 100 == 7 ? 0 : 1 + i % 255);
            }
            assert_int_equal(fin_cobs_encode(in, n, enc, sizeof enc, &elen), FIN_OK);
            assert_true(elen <= n + n / 254 + 1);
            assert_null(memchr(enc, 0, elen));
            if (!zeros) {
                assert_int_equal(elen, n == 0 ? 1 : n + (n + 253) / 254); /* Python cobs: no trailing empty block */
            }
            assert_int_equal(fin_cobs_decode(enc, elen, dec, sizeof dec, &dlen), FIN_OK);
            assert_int_equal(dlen, n);
            assert_memory_equal(dec, in, n);
            if (elen > 0) {
                assert_int_equal(fin_cobs_encode(in, n, enc, elen - 1, &elen), FIN_ERR_NOSPACE);
            }
        }
    }
    const uint8_t broken[] = {0x05, 0x01, 0x02};
    size_t dlen = 0;
    assert_int_equal(fin_cobs_decode(broken, sizeof broken, dec, sizeof dec, &dlen), FIN_ERR_FRAMING);
}

/* ---- main ------------------------------------------------------------------------------------------------- */

static int add_vector_tests(struct CMUnitTest *tests, int at, const cJSON *vectors, const char *prefix,
                            CMUnitTestFunction fn, char names[][96])
{
    const cJSON *v;
    cJSON_ArrayForEach(v, vectors)
    {
        snprintf(names[at], 96, "%s/%s", prefix, vector_name(v));
        tests[at] = (struct CMUnitTest){names[at], fn, NULL, NULL, (void *)v};
        at++;
    }
    return at;
}

int main(void)
{
    g_valid = load_vectors("valid.json", &g_docs[0]);
    g_malformed = load_vectors("malformed.json", &g_docs[1]);
    if (!cJSON_IsArray(g_valid) || !cJSON_IsArray(g_malformed) || cJSON_GetArraySize(g_valid) == 0) {
        fprintf(stderr, "test_protocol: no vectors loaded\n");
        return 1;
    }
    static const struct CMUnitTest fixed[] = {
        cmocka_unit_test(test_stream_with_garbage),
        cmocka_unit_test(test_concatenated_byte_at_a_time),
        cmocka_unit_test(test_crc32_check_value),
        cmocka_unit_test(test_encode_refuses_small_buffer),
        cmocka_unit_test(test_encode_rejects_bad_messages),
        cmocka_unit_test(test_sequence_gap_counts_lost_frames),
        cmocka_unit_test(test_nackable_errors_report_type_and_seq),
        cmocka_unit_test(test_cobs_block_boundaries),
    };
    size_t n_fixed = sizeof fixed / sizeof fixed[0];
    size_t total = (size_t)cJSON_GetArraySize(g_valid) + (size_t)cJSON_GetArraySize(g_malformed) + n_fixed;
    struct CMUnitTest *tests = calloc(total, sizeof *tests);
    char (*names)[96] = calloc(total, sizeof *names);
    if (tests == NULL || names == NULL) {
        return 1;
    }
    int at = add_vector_tests(tests, 0, g_valid, "valid", test_valid_vector, names);
    at = add_vector_tests(tests, at, g_malformed, "malformed", test_malformed_vector, names);
    for (size_t i = 0; i < n_fixed; i++) {
        tests[at++] = fixed[i];
    }
    int failed = _cmocka_run_group_tests("protocol", tests, (size_t)at, NULL, NULL);
    free(tests);
    free(names);
    cJSON_Delete(g_docs[0]);
    cJSON_Delete(g_docs[1]);
    return failed == 0 ? 0 : 1;
}
