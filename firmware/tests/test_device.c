/* Device tests: state machine, NACK reasons, watchdog, ESTOP, tare, limits, events, SAMPLES packing and SET_GAIT
 * while RUNNING (boundary, events, cycle count, refusals) via a fake port. */
#include <math.h>
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdint.h>
#include <string.h>

#include <cmocka.h>

#include "fin_device.h"
#include "fin_frame.h"

#define MAX_MSGS 4096

/* The fake port: the one legitimate mock, at the port seam. */
typedef struct {
    uint64_t t_us;
    float v_stroke, v_pitch;
    uint32_t drive_calls;
    uint16_t adc[FIN_PORT_ADC_CHANNELS];
    uint8_t in[8192];
    size_t in_len, in_pos;
    uint8_t out[1 << 20];
    size_t out_len;
    int write_blocked;
    uint8_t host_seq;
} fake_t;

static fake_t F;
static fin_device_t D;
static fin_msg_t M[MAX_MSGS];
static size_t NM;
static fin_frame_decoder_t HOSTDEC;

static uint64_t f_now(void *c) { return ((fake_t *)c)->t_us; }
static fin_status_t f_drive(void *c, float vs, float vp)
{
    fake_t *f = c;
    f->v_stroke = vs;
    f->v_pitch = vp;
    f->drive_calls++;
    return FIN_OK;
}
static fin_status_t f_adc(void *c, uint16_t out[FIN_PORT_ADC_CHANNELS])
{
    memcpy(out, ((fake_t *)c)->adc, sizeof ((fake_t *)c)->adc);
    return FIN_OK;
}
static size_t f_read(void *c, uint8_t *b, size_t cap)
{
    fake_t *f = c;
    size_t n = f->in_len - f->in_pos;
    if (n > cap) n = cap;
    memcpy(b, f->in + f->in_pos, n);
    f->in_pos += n;
    return n;
}
static size_t f_write(void *c, const uint8_t *b, size_t n)
{
    fake_t *f = c;
    if (f->write_blocked || f->out_len + n > sizeof f->out) return 0;
    memcpy(f->out + f->out_len, b, n);
    f->out_len += n;
    return n;
}

static int setup(void **state)
{
    (void)state;
    memset(&F, 0, sizeof F);
    for (int i = 0; i < FIN_PORT_ADC_CHANNELS; i++) F.adc[i] = 32768;
    fin_device_config_t cfg;
    assert_int_equal(fin_device_config_default(&cfg), FIN_OK);
    fin_port_t port = {&F, f_now, f_drive, f_adc, f_read, f_write};
    assert_int_equal(fin_device_init(&D, &cfg, &port), FIN_OK);
    fin_frame_decoder_init(&HOSTDEC);
    NM = 0;
    return 0;
}

static void host_send(const fin_msg_t *m)
{
    size_t n = 0;
    assert_int_equal(fin_frame_encode_msg(m, F.host_seq++, F.in + F.in_len, sizeof F.in - F.in_len, &n), FIN_OK);
    F.in_len += n;
}

static void send_type(uint8_t type)
{
    fin_msg_t m = {.type = type};
    host_send(&m);
}

static void send_gait(float f, float stroke, float pitch, uint16_t cycles, uint8_t dir)
{
    fin_msg_t m = {.type = FIN_MSG_SET_GAIT};
    m.as.set_gait = (fin_msg_set_gait_t){f, stroke, pitch, 0.0f, cycles, dir};
    host_send(&m);
}

/* Decodes everything the device wrote into M[]. */
static void collect(void)
{
    for (size_t i = 0; i < F.out_len && NM < MAX_MSGS; i++) {
        uint8_t seq;
        if (fin_frame_decoder_feed(&HOSTDEC, F.out[i], &M[NM], &seq) == FIN_OK) NM++;
    }
    F.out_len = 0;
}

static void poll_at(uint64_t t_us)
{
    F.t_us = t_us;
    assert_int_equal(fin_device_poll(&D), FIN_OK);
    collect();
}

/* Polls every millisecond (the control period) up to and including t_end_us. */
static void run_to(uint64_t t_end_us)
{
    for (uint64_t t = F.t_us + 1000; t <= t_end_us; t += 1000) poll_at(t);
}

static void heartbeat(void)
{
    fin_msg_t m = {.type = FIN_MSG_HEARTBEAT};
    host_send(&m);
}

/* Runs to t_end with a heartbeat every 50 ms. */
static void run_fed(uint64_t t_end_us)
{
    while (F.t_us < t_end_us) {
        heartbeat();
        run_to(F.t_us + 50000 < t_end_us ? F.t_us + 50000 : t_end_us);
    }
}

static size_t count(uint8_t type)
{
    size_t n = 0;
    for (size_t i = 0; i < NM; i++) n += M[i].type == type;
    return n;
}

static size_t count_event(uint8_t kind)
{
    size_t n = 0;
    for (size_t i = 0; i < NM; i++) n += M[i].type == FIN_MSG_EVENT && M[i].as.event.kind == kind;
    return n;
}

static const fin_msg_t *last(uint8_t type)
{
    for (size_t i = NM; i-- > 0;)
        if (M[i].type == type) return &M[i];
    return NULL;
}

static void expect_nack(uint8_t command, uint8_t reason, uint8_t state)
{
    const fin_msg_t *n = last(FIN_MSG_NACK);
    assert_non_null(n);
    assert_int_equal(n->as.nack.command, command);
    assert_int_equal(n->as.nack.reason, reason);
    assert_int_equal(n->as.nack.state, state);
}

static void hello(void)
{
    fin_msg_t m = {.type = FIN_MSG_HELLO};
    m.as.hello = (fin_msg_hello_t){FIN_PROTOCOL_MAJOR, FIN_PROTOCOL_MINOR};
    host_send(&m);
    poll_at(F.t_us);
    assert_non_null(last(FIN_MSG_INFO));
}

static void test_hello_info(void **state)
{
    (void)state;
    hello();
    const fin_msg_info_t *i = &last(FIN_MSG_INFO)->as.info;
    assert_int_equal(i->protocol_major, FIN_PROTOCOL_MAJOR);
    assert_int_equal(i->sample_rate_hz, 1000);
    assert_int_equal(i->control_rate_hz, 1000);
    assert_int_equal(i->block_samples, 40);
    assert_int_equal(i->watchdog_ms, 250);
    assert_string_equal(i->device_id, "fin-0");
}

static void test_version_mismatch(void **state)
{
    (void)state;
    fin_msg_t m = {.type = FIN_MSG_HELLO};
    m.as.hello = (fin_msg_hello_t){FIN_PROTOCOL_MAJOR + 1, 0};
    host_send(&m);
    poll_at(0);
    expect_nack(FIN_MSG_HELLO, FIN_NACK_REASON_VERSION_MISMATCH, FIN_STATE_IDLE);
    assert_null(last(FIN_MSG_INFO));
    run_to(100000); /* no session: no SAMPLES, no watchdog */
    assert_int_equal(count(FIN_MSG_SAMPLES), 0);
}

static void test_unknown_and_bad_payload(void **state)
{
    (void)state;
    hello();
    size_t n = 0;
    assert_int_equal(fin_frame_encode(0x30, F.host_seq++, NULL, 0, F.in + F.in_len, sizeof F.in - F.in_len, &n), FIN_OK);
    F.in_len += n;
    poll_at(F.t_us);
    expect_nack(0x30, FIN_NACK_REASON_UNKNOWN_COMMAND, FIN_STATE_IDLE);
    uint8_t one = 1;
    assert_int_equal(fin_frame_encode(FIN_MSG_HELLO, F.host_seq++, &one, 1, F.in + F.in_len, sizeof F.in - F.in_len, &n),
                     FIN_OK);
    F.in_len += n;
    poll_at(F.t_us);
    expect_nack(FIN_MSG_HELLO, FIN_NACK_REASON_BAD_PAYLOAD, FIN_STATE_IDLE);
}

static void test_wrong_state(void **state)
{
    (void)state;
    hello();
    send_type(FIN_MSG_START);
    poll_at(F.t_us);
    expect_nack(FIN_MSG_START, FIN_NACK_REASON_BAD_STATE, FIN_STATE_IDLE);
    send_type(FIN_MSG_CLEAR_FAULT);
    poll_at(F.t_us);
    expect_nack(FIN_MSG_CLEAR_FAULT, FIN_NACK_REASON_BAD_STATE, FIN_STATE_IDLE);
    send_gait(1.0f, 20.0f, 20.0f, 2, FIN_DIRECTION_FORWARD);
    poll_at(F.t_us);
    assert_int_equal(last(FIN_MSG_STATUS)->as.status.state, FIN_STATE_ARMED);
    fin_msg_t c = {.type = FIN_MSG_CONFIGURE};
    c.as.configure = (fin_msg_configure_t){500, 0xFF, 10, 250};
    host_send(&c);
    poll_at(F.t_us);
    expect_nack(FIN_MSG_CONFIGURE, FIN_NACK_REASON_BAD_STATE, FIN_STATE_ARMED);
    send_type(FIN_MSG_START);
    poll_at(F.t_us);
    send_gait(1.0f, 20.0f, 20.0f, 2, FIN_DIRECTION_FORWARD); /* RUNNING: accepted, applied at the next boundary */
    poll_at(F.t_us);
    assert_int_equal(last(FIN_MSG_ACK)->as.ack.command, FIN_MSG_SET_GAIT);
    assert_int_equal(D.state, FIN_STATE_RUNNING);
    fin_msg_t t = {.type = FIN_MSG_TARE};
    t.as.tare.samples = 10;
    host_send(&t);
    poll_at(F.t_us);
    expect_nack(FIN_MSG_TARE, FIN_NACK_REASON_BAD_STATE, FIN_STATE_RUNNING);
}

static void test_out_of_range(void **state)
{
    (void)state;
    hello();
    const fin_msg_set_gait_t bad[] = {
        {5.0f, 20.0f, 20.0f, 0.0f, 10, 0},  {0.05f, 20.0f, 20.0f, 0.0f, 10, 0}, {1.0f, 61.0f, 20.0f, 0.0f, 10, 0},
        {1.0f, 20.0f, -1.0f, 0.0f, 10, 0},  {1.0f, 20.0f, 20.0f, 91.0f, 10, 0}, {1.0f, 20.0f, 20.0f, -91.0f, 10, 0},
        {1.0f, 20.0f, 20.0f, 0.0f, 1001, 0}, {1.0f, 20.0f, 20.0f, 0.0f, 10, 2}, {NAN, 20.0f, 20.0f, 0.0f, 10, 0},
    };
    for (size_t i = 0; i < sizeof bad / sizeof bad[0]; i++) {
        fin_msg_t m = {.type = FIN_MSG_SET_GAIT};
        m.as.set_gait = bad[i];
        host_send(&m);
        poll_at(F.t_us);
        expect_nack(FIN_MSG_SET_GAIT, FIN_NACK_REASON_OUT_OF_RANGE, FIN_STATE_IDLE);
    }
    assert_int_equal(count(FIN_MSG_ACK), 0);
    fin_msg_t c = {.type = FIN_MSG_CONFIGURE};
    c.as.configure = (fin_msg_configure_t){5, 0xFF, 10, 250};
    host_send(&c);
    poll_at(F.t_us);
    expect_nack(FIN_MSG_CONFIGURE, FIN_NACK_REASON_OUT_OF_RANGE, FIN_STATE_IDLE);
    fin_msg_t t = {.type = FIN_MSG_TARE};
    t.as.tare.samples = 0;
    host_send(&t);
    poll_at(F.t_us);
    expect_nack(FIN_MSG_TARE, FIN_NACK_REASON_OUT_OF_RANGE, FIN_STATE_IDLE);
}

static void test_gait_events(void **state)
{
    (void)state;
    hello();
    send_gait(2.0f, 20.0f, 15.0f, 3, FIN_DIRECTION_FORWARD);
    send_type(FIN_MSG_START);
    poll_at(F.t_us);
    assert_int_equal(count(FIN_MSG_ACK), 2);
    assert_int_equal(count_event(FIN_EVENT_KIND_GAIT_STARTED), 1);
    assert_int_equal(last(FIN_MSG_STATUS)->as.status.state, FIN_STATE_RUNNING);
    uint64_t dur = 0;
    fin_gait_params_t p = {2.0f, 20.0f, 15.0f, 0.0f, 3, 0, 0.0f};
    fin_gait_duration_us(&p, &dur);
    run_fed(dur - 20000);
    assert_int_equal(count_event(FIN_EVENT_KIND_GAIT_DONE), 0);
    run_fed(dur + 20000);
    assert_int_equal(count_event(FIN_EVENT_KIND_CYCLE_BOUNDARY), 4); /* steady cycles 1..3 and the ramp-out */
    uint16_t expect = 1;
    for (size_t i = 0; i < NM; i++)
        if (M[i].type == FIN_MSG_EVENT && M[i].as.event.kind == FIN_EVENT_KIND_CYCLE_BOUNDARY)
            assert_int_equal(M[i].as.event.cycle, expect++);
    assert_int_equal(count_event(FIN_EVENT_KIND_GAIT_DONE), 1);
    assert_int_equal(last(FIN_MSG_STATUS)->as.status.state, FIN_STATE_IDLE);
    assert_true(F.v_stroke == 0.0f && F.v_pitch == 0.0f);
}

static void test_stop_ramps_out(void **state)
{
    (void)state;
    hello();
    send_gait(1.0f, 30.0f, 20.0f, 10, FIN_DIRECTION_FORWARD);
    send_type(FIN_MSG_START);
    run_fed(2000000);
    send_type(FIN_MSG_STOP);
    poll_at(F.t_us + 1000);
    assert_int_equal(last(FIN_MSG_STATUS)->as.status.state, FIN_STATE_STOPPING);
    run_fed(F.t_us + 3000000);
    assert_int_equal(count_event(FIN_EVENT_KIND_STOPPED), 1);
    assert_int_equal(count_event(FIN_EVENT_KIND_GAIT_DONE), 0);
    assert_int_equal(last(FIN_MSG_STATUS)->as.status.state, FIN_STATE_IDLE);
    assert_true(F.v_stroke == 0.0f && F.v_pitch == 0.0f);
    send_type(FIN_MSG_STOP); /* STOP is always ACKed outside FAULT/ESTOP */
    poll_at(F.t_us + 1000);
    assert_int_equal(last(FIN_MSG_ACK)->as.ack.command, FIN_MSG_STOP);
}

static void test_estop(void **state)
{
    (void)state;
    hello();
    F.adc[FIN_PORT_ADC_STROKE_POT] = 40000; /* off set-point: the PID drives hard */
    send_gait(1.0f, 30.0f, 20.0f, 10, FIN_DIRECTION_FORWARD);
    send_type(FIN_MSG_START);
    run_fed(500000);
    assert_true(F.v_stroke != 0.0f);
    send_type(FIN_MSG_ESTOP);
    poll_at(F.t_us + 1000); /* within one control period */
    assert_true(F.v_stroke == 0.0f && F.v_pitch == 0.0f);
    const fin_msg_status_t *s = &last(FIN_MSG_STATUS)->as.status;
    assert_int_equal(s->state, FIN_STATE_ESTOP);
    assert_true(s->fault_flags & FIN_FAULT_FLAG_ESTOP);
    assert_int_equal(count_event(FIN_EVENT_KIND_ESTOP), 1);
    run_fed(F.t_us + 100000);
    assert_true(F.v_stroke == 0.0f && F.v_pitch == 0.0f);
    send_gait(1.0f, 30.0f, 20.0f, 10, FIN_DIRECTION_FORWARD);
    poll_at(F.t_us + 1000);
    expect_nack(FIN_MSG_SET_GAIT, FIN_NACK_REASON_FAULT_LATCHED, FIN_STATE_ESTOP);
    send_type(FIN_MSG_CLEAR_FAULT);
    poll_at(F.t_us + 1000);
    assert_int_equal(last(FIN_MSG_STATUS)->as.status.state, FIN_STATE_IDLE);
    assert_int_equal(last(FIN_MSG_STATUS)->as.status.fault_flags, 0);
}

static void test_watchdog_trips_at_timeout(void **state)
{
    (void)state;
    hello(); /* t = 0: the session arms the watchdog */
    send_gait(1.0f, 30.0f, 20.0f, 10, FIN_DIRECTION_FORWARD);
    send_type(FIN_MSG_START);
    run_fed(100000);
    heartbeat();
    poll_at(101000); /* last heartbeat at 101 ms */
    run_to(101000 + 249000);
    assert_int_equal(count_event(FIN_EVENT_KIND_WATCHDOG_TRIP), 0);
    assert_int_equal(D.state, FIN_STATE_RUNNING);
    run_to(101000 + 250000);
    assert_int_equal(count_event(FIN_EVENT_KIND_WATCHDOG_TRIP), 1);
    const fin_msg_status_t *s = &last(FIN_MSG_STATUS)->as.status;
    assert_int_equal(s->state, FIN_STATE_FAULT);
    assert_true(s->fault_flags & FIN_FAULT_FLAG_WATCHDOG);
    assert_true(F.v_stroke == 0.0f && F.v_pitch == 0.0f);
    run_to(F.t_us + 500000); /* trips once */
    assert_int_equal(count_event(FIN_EVENT_KIND_WATCHDOG_TRIP), 1);
}

static void test_watchdog_configured(void **state)
{
    (void)state;
    hello();
    fin_msg_t c = {.type = FIN_MSG_CONFIGURE};
    c.as.configure = (fin_msg_configure_t){1000, 0xFF, 40, 50};
    host_send(&c);
    poll_at(F.t_us);
    heartbeat();
    poll_at(1000);
    run_to(1000 + 49000);
    assert_int_equal(count_event(FIN_EVENT_KIND_WATCHDOG_TRIP), 0);
    run_to(1000 + 50000);
    assert_int_equal(count_event(FIN_EVENT_KIND_WATCHDOG_TRIP), 1);
}

static void test_tare(void **state)
{
    (void)state;
    hello();
    F.adc[FIN_PORT_ADC_LOAD_X] = 1000;
    F.adc[FIN_PORT_ADC_LOAD_Y] = 2000;
    F.adc[FIN_PORT_ADC_LOAD_Z] = 3001;
    fin_msg_t t = {.type = FIN_MSG_TARE};
    t.as.tare.samples = 20;
    host_send(&t);
    poll_at(F.t_us);
    assert_int_equal(last(FIN_MSG_ACK)->as.ack.command, FIN_MSG_TARE);
    run_fed(10000);
    assert_null(last(FIN_MSG_TARE_RESULT));
    fin_msg_t again = t;
    host_send(&again);
    poll_at(F.t_us);
    expect_nack(FIN_MSG_TARE, FIN_NACK_REASON_BUSY, FIN_STATE_IDLE);
    run_fed(30000);
    const fin_msg_tare_result_t *r = &last(FIN_MSG_TARE_RESULT)->as.tare_result;
    assert_int_equal(r->samples, 20);
    assert_float_equal(r->offset_x, 1000.0f, 1e-3);
    assert_float_equal(r->offset_y, 2000.0f, 1e-3);
    assert_float_equal(r->offset_z, 3001.0f, 1e-3);
    assert_int_equal(count_event(FIN_EVENT_KIND_TARE_DONE), 1);
}

static void test_overcurrent(void **state)
{
    (void)state;
    hello();
    send_gait(1.0f, 30.0f, 20.0f, 10, FIN_DIRECTION_FORWARD);
    send_type(FIN_MSG_START);
    run_fed(100000);
    F.adc[FIN_PORT_ADC_STROKE_CURRENT] = 65535; /* +5 A, above the 4.5 A limit */
    run_fed(150000);
    assert_int_equal(D.state, FIN_STATE_RUNNING); /* must last 100 ms */
    run_fed(250000);
    const fin_msg_status_t *s = &last(FIN_MSG_STATUS)->as.status;
    assert_int_equal(s->state, FIN_STATE_FAULT);
    assert_true(s->fault_flags & FIN_FAULT_FLAG_OVERCURRENT);
    assert_true(F.v_stroke == 0.0f && F.v_pitch == 0.0f);
    assert_int_equal(count_event(FIN_EVENT_KIND_FAULT), 1);
}

static void test_sample_blocks(void **state)
{
    (void)state;
    hello(); /* at t = 0, before the first sample */
    run_fed(200000);
    uint32_t next = 0;
    uint64_t t0 = 0;
    size_t blocks = 0;
    for (size_t i = 0; i < NM; i++) {
        if (M[i].type != FIN_MSG_SAMPLES) continue;
        const fin_msg_samples_t *b = &M[i].as.samples;
        assert_int_equal(b->count, 40);
        assert_int_equal(b->period_us, 1000);
        assert_int_equal(b->first_index, next);
        assert_true(blocks == 0 || b->t0_us == t0 + 40000);
        assert_int_equal(b->samples[0].stroke_pot, 32768);
        next = b->first_index + b->count;
        t0 = b->t0_us;
        blocks++;
    }
    assert_int_equal(blocks, 5); /* samples 0..199 */
    fin_msg_t c = {.type = FIN_MSG_CONFIGURE};
    c.as.configure = (fin_msg_configure_t){500, FIN_CHANNEL_STROKE_POT, 10, 250};
    host_send(&c);
    NM = 0;
    run_fed(F.t_us + 100000);
    const fin_msg_samples_t *b = &last(FIN_MSG_SAMPLES)->as.samples;
    assert_int_equal(b->count, 10);
    assert_int_equal(b->period_us, 2000);
    assert_int_equal(b->samples[0].stroke_pot, 32768);
    assert_int_equal(b->samples[0].pitch_pot, 0); /* unmeasured channels are sent as 0 */
}

static void test_samples_dropped_when_output_full(void **state)
{
    (void)state;
    hello();
    F.write_blocked = 1;
    run_fed(1000000);
    F.write_blocked = 0;
    send_type(FIN_MSG_GET_STATUS);
    poll_at(F.t_us + 1000);
    const fin_msg_status_t *s = &last(FIN_MSG_STATUS)->as.status;
    assert_true(s->samples_dropped > 800);
    assert_int_equal(s->samples_dropped % 40, 0);
    /* The queue kept room for control frames: the STATUS answer arrived although SAMPLES were dropped. */
    uint32_t seen = 0;
    for (size_t i = 0; i < NM; i++)
        if (M[i].type == FIN_MSG_SAMPLES) seen += M[i].as.samples.count;
    assert_int_equal(seen + s->samples_dropped, 1000);
}

static const fin_msg_t *first_event(uint8_t kind, size_t from)
{
    for (size_t i = from; i < NM; i++)
        if (M[i].type == FIN_MSG_EVENT && M[i].as.event.kind == kind) return &M[i];
    return NULL;
}

static void test_set_gait_while_running_applies_at_the_boundary(void **state)
{
    (void)state;
    hello();
    send_gait(1.0f, 20.0f, 15.0f, 1000, FIN_DIRECTION_FORWARD); /* ramp 0.5 s; cycle k starts at 0.5 + (k - 1) s */
    send_type(FIN_MSG_START); /* applied at the first poll, t = 1 ms: cycle k starts at 0.501 + (k - 1) s */
    run_fed(2100000);
    size_t nacks = count(FIN_MSG_NACK);
    NM = 0;
    send_gait(2.0f, 30.0f, 20.0f, 1000, FIN_DIRECTION_BACKWARD);
    poll_at(F.t_us + 1000);
    assert_int_equal(last(FIN_MSG_ACK)->as.ack.command, FIN_MSG_SET_GAIT);
    assert_int_equal(count(FIN_MSG_NACK), 0);
    assert_int_equal(D.state, FIN_STATE_RUNNING);
    run_fed(2500000); /* not before the boundary */
    assert_null(first_event(FIN_EVENT_KIND_GAIT_STARTED, 0));
    assert_true(D.sp.cycle == 2);
    run_fed(2600000);
    const fin_msg_t *gs = first_event(FIN_EVENT_KIND_GAIT_STARTED, 0);
    assert_non_null(gs);
    assert_int_equal(gs->as.event.cycle, 3);             /* the new gait's first cycle */
    assert_int_equal(gs->as.event.device_time_us, 2501000); /* the first control step of cycle 3 */
    const fin_msg_t *cb = first_event(FIN_EVENT_KIND_CYCLE_BOUNDARY, 0);
    assert_int_equal(cb->as.event.cycle, 3);
    assert_true(cb < gs); /* CYCLE_BOUNDARY, then GAIT_STARTED, at the same step */
    /* the set-point is the new gait's: 2 Hz, backward; the cycle count goes on at the new frequency */
    assert_true(fabs((double)D.gait.p.frequency_hz - 2.0) < 1e-6 && D.gait.p.direction == FIN_GAIT_BACKWARD);
    run_fed(6000000);
    uint16_t expect = 3;
    for (size_t i = 0; i < NM; i++)
        if (M[i].type == FIN_MSG_EVENT && M[i].as.event.kind == FIN_EVENT_KIND_CYCLE_BOUNDARY)
            assert_int_equal(M[i].as.event.cycle, expect++);
    /* cycle 3: blend 0.5 / 3 s carrying a quarter cycle, then 3/4 cycle at 2 Hz; then 0.5 s per cycle */
    double c3 = 0.5 / 3.0 + 0.375;
    uint16_t cycles_by_6s = (uint16_t)(3 + (uint16_t)floor((6.0 - 2.5 - c3) / 0.5) + 1);
    assert_int_equal(expect - 1, cycles_by_6s);
    assert_int_equal(count_event(FIN_EVENT_KIND_GAIT_STARTED), 1);
    assert_int_equal(count(FIN_MSG_NACK), nacks);
    /* samples carry the same cycle index: monotone, no gaps */
    uint16_t prev = 0;
    for (size_t i = 0; i < NM; i++) {
        if (M[i].type != FIN_MSG_SAMPLES) continue;
        for (uint8_t k = 0; k < M[i].as.samples.count; k++) {
            uint16_t cyc = M[i].as.samples.samples[k].cycle;
            assert_true(prev == 0 || cyc == prev || cyc == prev + 1);
            prev = cyc;
        }
    }
    assert_int_equal(prev, cycles_by_6s);
}

static void test_set_gait_every_cycle_keeps_counting(void **state)
{
    (void)state;
    hello();
    send_gait(1.5f, 20.0f, 15.0f, 1000, FIN_DIRECTION_FORWARD);
    send_type(FIN_MSG_START);
    poll_at(F.t_us);
    uint16_t seen = 0, changes = 0;
    const float f[] = {0.75f, 2.0f, 1.25f};
    size_t from = 0;
    for (int step = 0; step < 20000 && changes < 12; step++) {
        if (step % 50 == 0) heartbeat();
        poll_at(F.t_us + 1000);
        for (size_t i = from; i < NM; i++) {
            if (M[i].type != FIN_MSG_EVENT) continue;
            if (M[i].as.event.kind == FIN_EVENT_KIND_CYCLE_BOUNDARY) {
                assert_int_equal(M[i].as.event.cycle, seen + 1);
                seen = M[i].as.event.cycle;
                /* a new gait each cycle, as the inverse selector sends it */
                send_gait(f[seen % 3], 10.0f + (float)(seen % 4) * 10.0f, 30.0f, 1000,
                          (uint8_t)(seen % 2 ? FIN_DIRECTION_BACKWARD : FIN_DIRECTION_FORWARD));
            }
            if (M[i].as.event.kind == FIN_EVENT_KIND_GAIT_STARTED && M[i].as.event.cycle > 0) {
                assert_int_equal(M[i].as.event.cycle, seen); /* sent in cycle n - 1, started with cycle n */
                changes++;
            }
        }
        from = NM;
        if (NM > MAX_MSGS - 64) NM = from = 0;
    }
    assert_int_equal(changes, 12);
    assert_int_equal(D.state, FIN_STATE_RUNNING);
    assert_int_equal(count(FIN_MSG_NACK), 0);
}

static void test_set_gait_refused_while_running_leaves_the_gait(void **state)
{
    (void)state;
    hello();
    send_gait(1.0f, 20.0f, 15.0f, 1000, FIN_DIRECTION_FORWARD);
    send_type(FIN_MSG_START);
    run_fed(1200000);
    fin_gait_t before = D.gait;
    NM = 0;
    send_gait(1.0f, 61.0f, 15.0f, 1000, FIN_DIRECTION_FORWARD); /* stroke above the limit */
    poll_at(F.t_us);
    expect_nack(FIN_MSG_SET_GAIT, FIN_NACK_REASON_OUT_OF_RANGE, FIN_STATE_RUNNING);
    send_gait(9.0f, 20.0f, 15.0f, 1000, FIN_DIRECTION_FORWARD); /* frequency above the limit */
    poll_at(F.t_us);
    expect_nack(FIN_MSG_SET_GAIT, FIN_NACK_REASON_OUT_OF_RANGE, FIN_STATE_RUNNING);
    assert_false(D.gait.has_next);
    assert_memory_equal(&D.gait.p, &before.p, sizeof before.p);
    assert_memory_equal(&D.gait.seg, &before.seg, sizeof before.seg);
    run_fed(3000000);
    assert_int_equal(count_event(FIN_EVENT_KIND_GAIT_STARTED), 0);
    assert_true(fabs((double)D.gait.p.stroke_amplitude_deg - 20.0) < 1e-6);
    /* STOPPING: the ramp-out is not interrupted */
    send_type(FIN_MSG_STOP);
    poll_at(F.t_us + 1000);
    send_gait(1.0f, 20.0f, 15.0f, 1000, FIN_DIRECTION_FORWARD);
    poll_at(F.t_us + 1000);
    expect_nack(FIN_MSG_SET_GAIT, FIN_NACK_REASON_BAD_STATE, FIN_STATE_STOPPING);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test_setup(test_hello_info, setup),
        cmocka_unit_test_setup(test_version_mismatch, setup),
        cmocka_unit_test_setup(test_unknown_and_bad_payload, setup),
        cmocka_unit_test_setup(test_wrong_state, setup),
        cmocka_unit_test_setup(test_out_of_range, setup),
        cmocka_unit_test_setup(test_gait_events, setup),
        cmocka_unit_test_setup(test_stop_ramps_out, setup),
        cmocka_unit_test_setup(test_estop, setup),
        cmocka_unit_test_setup(test_watchdog_trips_at_timeout, setup),
        cmocka_unit_test_setup(test_watchdog_configured, setup),
        cmocka_unit_test_setup(test_tare, setup),
        cmocka_unit_test_setup(test_overcurrent, setup),
        cmocka_unit_test_setup(test_sample_blocks, setup),
        cmocka_unit_test_setup(test_samples_dropped_when_output_full, setup),
        cmocka_unit_test_setup(test_set_gait_while_running_applies_at_the_boundary, setup),
        cmocka_unit_test_setup(test_set_gait_every_cycle_keeps_counting, setup),
        cmocka_unit_test_setup(test_set_gait_refused_while_running_leaves_the_gait, setup),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
