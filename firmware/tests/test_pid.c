/* PID tests: output limits, conditional-integration anti-windup, step response settles on a DC-motor model,
 * derivative on measurement (no set-point kick), feed-forward, argument checks. */
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdint.h>
#include <math.h>

#include <cmocka.h>

#include "fin_pid.h"

static fin_pid_config_t cfg(float kp, float ki, float kd, float kff)
{
    fin_pid_config_t c = {kp, ki, kd, kff, 0.001f, 0.0f, 4.98f, 2.0f};
    return c;
}

static float step(fin_pid_t *pid, float sp, float meas, float sp_rate)
{
    float u = 0.0f;
    assert_int_equal(fin_pid_update(pid, sp, meas, sp_rate, &u), FIN_OK);
    return u;
}

static void test_output_limits(void **state)
{
    (void)state;
    fin_pid_t pid;
    fin_pid_config_t c = cfg(40.0f, 0.0f, 0.0f, 0.0f);
    assert_int_equal(fin_pid_init(&pid, &c), FIN_OK);
    assert_true(fabsf(step(&pid, 10.0f, 0.0f, 0.0f) - 4.98f) < 1e-6f);
    assert_int_equal(pid.saturated, 1);
    assert_true(fabsf(step(&pid, -10.0f, 0.0f, 0.0f) + 4.98f) < 1e-6f);
    assert_int_equal(pid.saturated, 1);
    assert_true(fabsf(step(&pid, 0.05f, 0.0f, 0.0f) - 2.0f) < 1e-5f); /* 40 x 0.05 inside the limit */
    assert_int_equal(pid.saturated, 0);
}

/* Held in saturation for a long time, the integral must not wind up: once the error reverses, the output leaves
 * saturation within a few steps instead of staying pinned while a large integral unwinds. */
static void test_anti_windup(void **state)
{
    (void)state;
    fin_pid_t pid;
    fin_pid_config_t c = cfg(10.0f, 50.0f, 0.0f, 0.0f);
    c.i_limit = 4.98f;
    assert_int_equal(fin_pid_init(&pid, &c), FIN_OK);
    /* error 1.0 (10 V proportional alone): saturated from the first step, so the integral must not grow */
    for (int i = 0; i < 5000; i++) step(&pid, 1.0f, 0.0f, 0.0f);
    assert_true(fabsf(pid.integral) < 1e-6f);
    /* error reverses slightly: output goes negative at once (no stored integral to unwind) */
    float u = step(&pid, 0.0f, 0.01f, 0.0f);
    assert_true(u < 0.0f);
    /* integration while the error pulls out of saturation is allowed */
    assert_int_equal(fin_pid_reset(&pid), FIN_OK);
    for (int i = 0; i < 1000; i++) step(&pid, 0.05f, 0.0f, 0.0f); /* 0.5 V P + integral, not saturated at first */
    assert_true(pid.integral > 0.0f && pid.integral <= c.i_limit + 1e-6f);
    /* integral clipped to i_limit even when not saturated */
    fin_pid_config_t c2 = cfg(0.0f, 100.0f, 0.0f, 0.0f);
    c2.i_limit = 1.0f;
    assert_int_equal(fin_pid_init(&pid, &c2), FIN_OK);
    for (int i = 0; i < 5000; i++) u = step(&pid, 1.0f, 0.0f, 0.0f);
    assert_true(fabsf(pid.integral - 1.0f) < 1e-6f && fabsf(u - 1.0f) < 1e-6f);
}

/* Closed loop on a DC gearmotor (output-referred: J w' = km (V - km w)/R - b w, the stroke servo's constants):
 * a 0.3 rad step settles within 1 % in under 0.5 s and does not overshoot by more than 20 %. */
static void test_step_response_settles(void **state)
{
    (void)state;
    fin_pid_t pid;
    fin_pid_config_t c = cfg(40.0f, 5.0f, 0.8f, 0.0f);
    c.d_filter_tau_s = 0.002f;
    assert_int_equal(fin_pid_init(&pid, &c), FIN_OK);
    const double km = 0.5, r = 1.5, j = 0.004, b = 0.01, dt = 0.001;
    double x = 0.0, w = 0.0, peak = 0.0, settle_t = -1.0;
    for (int i = 0; i < 2000; i++) {
        float u = step(&pid, 0.3f, (float)x, 0.0f);
        assert_true(fabsf(u) <= c.out_limit);
        double tau = km * ((double)u - km * w) / r - b * w;
        w += dt * tau / j;
        x += dt * w;
        if (x > peak) peak = x;
        double t = (double)(i + 1) * dt;
        if (fabs(x - 0.3) > 0.003) settle_t = -1.0;
        else if (settle_t < 0.0) settle_t = t;
    }
    assert_true(settle_t > 0.0 && settle_t < 0.5);
    assert_true(peak < 0.3 * 1.2);
    assert_true(fabs(x - 0.3) < 0.003);
}

/* The derivative acts on the measurement: a set-point step gives no derivative kick, a measurement ramp gives
 * -kd x rate. */
static void test_derivative_on_measurement(void **state)
{
    (void)state;
    fin_pid_t pid;
    fin_pid_config_t c = cfg(0.0f, 0.0f, 0.8f, 0.0f);
    c.out_limit = 100.0f;
    assert_int_equal(fin_pid_init(&pid, &c), FIN_OK);
    assert_true(fabsf(step(&pid, 0.0f, 0.0f, 0.0f)) < 1e-6f);
    assert_true(fabsf(step(&pid, 1.0f, 0.0f, 0.0f)) < 1e-6f); /* set-point jump: no kick */
    /* first update after init: no kick from the initial measurement either */
    assert_int_equal(fin_pid_reset(&pid), FIN_OK);
    assert_true(fabsf(step(&pid, 0.0f, 2.0f, 0.0f)) < 1e-6f);
    /* measurement rising at 1 rad/s: output -0.8 V (unfiltered) */
    assert_int_equal(fin_pid_reset(&pid), FIN_OK);
    float u = 0.0f;
    for (int i = 0; i <= 100; i++) u = step(&pid, 5.0f, 0.001f * (float)i, 0.0f);
    assert_true(fabsf(u + 0.8f) < 1e-3f);
    /* with the low-pass, the same ramp converges to the same value, after a lag */
    c.d_filter_tau_s = 0.01f;
    assert_int_equal(fin_pid_init(&pid, &c), FIN_OK);
    float first = 0.0f;
    for (int i = 0; i <= 200; i++) {
        u = step(&pid, 5.0f, 0.001f * (float)i, 0.0f);
        if (i == 1) first = u;
    }
    assert_true(fabsf(first) < 0.8f * 0.2f); /* filtered: only a fraction at first */
    assert_true(fabsf(u + 0.8f) < 1e-2f);
}

static void test_feed_forward(void **state)
{
    (void)state;
    fin_pid_t pid;
    fin_pid_config_t c = cfg(0.0f, 0.0f, 0.0f, 0.5f);
    assert_int_equal(fin_pid_init(&pid, &c), FIN_OK);
    assert_true(fabsf(step(&pid, 0.0f, 0.0f, 3.0f) - 1.5f) < 1e-6f);
}

static void test_rejects_bad_arguments(void **state)
{
    (void)state;
    fin_pid_t pid;
    float u;
    fin_pid_config_t c = cfg(1.0f, 0.0f, 0.0f, 0.0f);
    assert_int_equal(fin_pid_init(NULL, &c), FIN_ERR_ARG);
    assert_int_equal(fin_pid_init(&pid, NULL), FIN_ERR_ARG);
    fin_pid_config_t bad = c;
    bad.dt_s = 0.0f;
    assert_int_equal(fin_pid_init(&pid, &bad), FIN_ERR_ARG);
    bad = c;
    bad.out_limit = 0.0f;
    assert_int_equal(fin_pid_init(&pid, &bad), FIN_ERR_ARG);
    bad = c;
    bad.kp = NAN;
    assert_int_equal(fin_pid_init(&pid, &bad), FIN_ERR_ARG);
    bad = c;
    bad.i_limit = -1.0f;
    assert_int_equal(fin_pid_init(&pid, &bad), FIN_ERR_ARG);
    assert_int_equal(fin_pid_init(&pid, &c), FIN_OK);
    assert_int_equal(fin_pid_update(&pid, NAN, 0.0f, 0.0f, &u), FIN_ERR_ARG);
    assert_int_equal(fin_pid_update(&pid, 0.0f, INFINITY, 0.0f, &u), FIN_ERR_ARG);
    assert_int_equal(fin_pid_update(&pid, 0.0f, 0.0f, 0.0f, NULL), FIN_ERR_ARG);
    assert_int_equal(fin_pid_reset(NULL), FIN_ERR_ARG);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_output_limits),
        cmocka_unit_test(test_anti_windup),
        cmocka_unit_test(test_step_response_settles),
        cmocka_unit_test(test_derivative_on_measurement),
        cmocka_unit_test(test_feed_forward),
        cmocka_unit_test(test_rejects_bad_arguments),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
