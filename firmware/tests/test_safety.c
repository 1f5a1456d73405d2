/* Safety tests: the watchdog and ESTOP stop the actuators in time; refused or corrupted commands never move them. */
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdint.h>
#include <string.h>

#include <cmocka.h>

#include "fin_device.h"
#include "fin_frame.h"

/* The fake port (the seam's one legitimate mock): records every drive call and the largest |volts| since reset. */
typedef struct {
    uint64_t t_us;
    float v_stroke, v_pitch, v_max;
    uint64_t last_moving_us; /* time of the last drive call with a non-zero voltage */
    uint16_t adc[FIN_PORT_ADC_CHANNELS];
    uint8_t in[16384];
    size_t in_len, in_pos;
    uint8_t host_seq;
} fake_t;

static fake_t F;
static fin_device_t D;

static uint64_t f_now(void *c) { return ((fake_t *)c)->t_us; }
static fin_status_t f_drive(void *c, float vs, float vp)
{
    fake_t *f = c;
    f->v_stroke = vs;
    f->v_pitch = vp;
    float a = vs < 0 ? -vs : vs, b = vp < 0 ? -vp : vp;
    if (a > f->v_max) f->v_max = a;
    if (b > f->v_max) f->v_max = b;
    if (a > 0.0f || b > 0.0f) f->last_moving_us = f->t_us;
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
    (void)c;
    (void)b;
    return n; /* the host side is not under test here: output is taken and discarded */
}

static int setup(void **state)
{
    (void)state;
    memset(&F, 0, sizeof F);
    for (int i = 0; i < FIN_PORT_ADC_CHANNELS; i++) F.adc[i] = 32768;
    F.adc[FIN_PORT_ADC_STROKE_POT] = 40000; /* off the set-point: a moving gait drives hard at once */
    fin_device_config_t cfg;
    assert_int_equal(fin_device_config_default(&cfg), FIN_OK);
    fin_port_t port = {&F, f_now, f_drive, f_adc, f_read, f_write};
    assert_int_equal(fin_device_init(&D, &cfg, &port), FIN_OK);
    F.v_max = 0.0f;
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

static fin_msg_t gait_msg(float f, float stroke, float pitch, uint16_t cycles)
{
    fin_msg_t m = {.type = FIN_MSG_SET_GAIT};
    m.as.set_gait = (fin_msg_set_gait_t){f, stroke, pitch, 0.0f, cycles, FIN_DIRECTION_FORWARD};
    return m;
}

static void poll_at(uint64_t t_us)
{
    F.t_us = t_us;
    assert_int_equal(fin_device_poll(&D), FIN_OK);
}

static void run_to(uint64_t t_end_us)
{
    for (uint64_t t = F.t_us + 1000; t <= t_end_us; t += 1000) poll_at(t);
}

static void run_fed(uint64_t t_end_us)
{
    while (F.t_us < t_end_us) {
        send_type(FIN_MSG_HEARTBEAT); /* every 10 ms: under the shortest watchdog (20 ms) */
        run_to(F.t_us + 10000 < t_end_us ? F.t_us + 10000 : t_end_us);
    }
}

static void hello(void)
{
    fin_msg_t m = {.type = FIN_MSG_HELLO};
    m.as.hello = (fin_msg_hello_t){FIN_PROTOCOL_MAJOR, FIN_PROTOCOL_MINOR};
    host_send(&m);
    poll_at(F.t_us);
    assert_true(D.session);
}

static void configure_watchdog(uint16_t ms)
{
    fin_msg_t m = {.type = FIN_MSG_CONFIGURE};
    m.as.configure = (fin_msg_configure_t){1000, 0xFF, 20, ms};
    host_send(&m);
    poll_at(F.t_us);
}

static void start_moving(void)
{
    fin_msg_t g = gait_msg(1.0f, 30.0f, 20.0f, 100);
    host_send(&g);
    send_type(FIN_MSG_START);
    run_fed(F.t_us + 300000);
    assert_int_equal(D.state, FIN_STATE_RUNNING);
    assert_true(F.v_stroke != 0.0f || F.v_pitch != 0.0f);
}

/* For several watchdog timeouts: actuators at zero no later than the timeout after the last heartbeat (plus the
 * control period that notices it), and they stay at zero while the host stays quiet. */
static void test_watchdog_stops_actuators_within_timeout(void **state)
{
    static const uint16_t timeouts_ms[] = {20, 100, 250, 1000, 5000};
    for (size_t k = 0; k < sizeof timeouts_ms / sizeof timeouts_ms[0]; k++) {
        setup(state);
        hello();
        configure_watchdog(timeouts_ms[k]);
        start_moving();
        send_type(FIN_MSG_HEARTBEAT);
        poll_at(F.t_us + 1000);
        uint64_t last_hb = F.t_us, limit = last_hb + (uint64_t)timeouts_ms[k] * 1000u + D.control_period_us;
        run_to(limit + 2000000);
        assert_int_equal(D.state, FIN_STATE_FAULT);
        assert_true(D.fault_flags & FIN_FAULT_FLAG_WATCHDOG);
        assert_true(F.v_stroke == 0.0f && F.v_pitch == 0.0f);
        assert_true(F.last_moving_us <= limit);
    }
}

/* ESTOP in every state a gait can be in stops the actuators within one control period and latches. */
static void test_estop_within_one_control_period_in_every_state(void **state)
{
    for (int which = 0; which < 3; which++) { /* 0 RUNNING, 1 STOPPING (ramp-out), 2 ARMED */
        setup(state);
        hello();
        start_moving();
        if (which == 1) {
            send_type(FIN_MSG_STOP);
            run_fed(F.t_us + 20000);
            assert_int_equal(D.state, FIN_STATE_STOPPING);
        }
        if (which == 2) {
            setup(state);
            hello();
            fin_msg_t g = gait_msg(1.0f, 30.0f, 20.0f, 10);
            host_send(&g);
            run_fed(F.t_us + 10000);
            assert_int_equal(D.state, FIN_STATE_ARMED);
        }
        send_type(FIN_MSG_ESTOP);
        uint64_t sent = F.t_us;
        poll_at(F.t_us + D.control_period_us);
        assert_int_equal(D.state, FIN_STATE_ESTOP);
        assert_true(F.v_stroke == 0.0f && F.v_pitch == 0.0f);
        assert_true(F.last_moving_us <= sent + D.control_period_us);
        uint64_t at = F.t_us;
        send_type(FIN_MSG_START); /* refused: latched */
        run_fed(F.t_us + 500000);
        assert_true(F.last_moving_us <= at);
        assert_int_equal(D.state, FIN_STATE_ESTOP);
    }
}

/* The host opens a session, then sends commands that must be refused: the actuators never get a volt. */
static void expect_never_moves(void)
{
    run_fed(F.t_us + 2000000);
    assert_true(F.v_max == 0.0f);
    assert_int_not_equal(D.state, FIN_STATE_RUNNING);
}

static void test_out_of_range_never_moves(void **state)
{
    const float nan = __builtin_nanf("");
    const float bad[][3] = {{0.0f, 20.0f, 10.0f}, {99.0f, 20.0f, 10.0f}, {1.0f, 500.0f, 10.0f},
                            {1.0f, 20.0f, -400.0f}, {1.0f, -1.0f, 10.0f}, {nan, 20.0f, 10.0f},
                            {1.0f, nan, 10.0f}, {1.0f, 20.0f, __builtin_inff()}};
    for (size_t k = 0; k < sizeof bad / sizeof bad[0]; k++) {
        setup(state);
        hello();
        fin_msg_t g = gait_msg(bad[k][0], bad[k][1], bad[k][2], 10);
        host_send(&g);
        send_type(FIN_MSG_START);
        expect_never_moves();
    }
    setup(state);
    hello();
    fin_msg_t g = gait_msg(1.0f, 20.0f, 10.0f, 1001); /* more cycles than the definition allows */
    host_send(&g);
    send_type(FIN_MSG_START);
    expect_never_moves();
}

static void test_wrong_state_never_moves(void **state)
{
    setup(state); /* START without SET_GAIT */
    hello();
    send_type(FIN_MSG_START);
    expect_never_moves();
    setup(state); /* a gait after a watchdog FAULT, without CLEAR_FAULT */
    hello();
    run_to(F.t_us + 400000);
    assert_int_equal(D.state, FIN_STATE_FAULT);
    fin_msg_t g = gait_msg(1.0f, 30.0f, 20.0f, 10);
    host_send(&g);
    send_type(FIN_MSG_START);
    expect_never_moves();
    setup(state); /* START during TARE */
    hello();
    host_send(&g);
    fin_msg_t t = {.type = FIN_MSG_TARE};
    t.as.tare.samples = 2000;
    host_send(&t);
    send_type(FIN_MSG_START);
    run_fed(F.t_us + 1000000);
    assert_true(F.v_max == 0.0f);
}

/* A device that restarted (no HELLO yet: no session, so no watchdog) must not start a gait on an old session's
 * commands: a host that then went away could never be stopped by the watchdog. */
static void test_no_motion_before_a_session(void **state)
{
    setup(state);
    fin_msg_t g = gait_msg(1.0f, 30.0f, 20.0f, 10);
    host_send(&g);
    send_type(FIN_MSG_START);
    run_to(2000000);
    assert_false(D.session);
    assert_true(F.v_max == 0.0f);
}

/* Valid SET_GAIT and START frames with one bit of their CRC (or body) flipped never move an actuator. */
static void test_bad_crc_never_moves(void **state)
{
    for (int bit = 0; bit < 48; bit++) {
        setup(state);
        hello();
        fin_msg_t g = gait_msg(1.0f, 30.0f, 20.0f, 10);
        size_t start = F.in_len;
        host_send(&g);
        size_t mid = F.in_len;
        send_type(FIN_MSG_START);
        /* flip one bit inside each frame's COBS body (between its two 0x00 delimiters, never making a new 0x00) */
        for (size_t lo = start, hi = mid, f = 0; f < 2; f++, lo = mid, hi = F.in_len) {
            size_t body = hi - lo - 2;
            size_t pos = lo + 1 + (size_t)bit % body;
            uint8_t mask = (uint8_t)(1u << (bit % 8));
            if ((F.in[pos] ^ mask) == 0) mask = (uint8_t)(mask ^ 0x03u);
            F.in[pos] = (uint8_t)(F.in[pos] ^ mask);
        }
        expect_never_moves();
    }
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test_setup(test_watchdog_stops_actuators_within_timeout, setup),
        cmocka_unit_test_setup(test_estop_within_one_control_period_in_every_state, setup),
        cmocka_unit_test_setup(test_out_of_range_never_moves, setup),
        cmocka_unit_test_setup(test_wrong_state_never_moves, setup),
        cmocka_unit_test_setup(test_no_motion_before_a_session, setup),
        cmocka_unit_test_setup(test_bad_crc_never_moves, setup),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
