/* Gait generator tests: ramp continuity, cycle counting and boundaries, SPO convention (delta = 90 + SPO),
 * backward = pitch phase + 180 deg, stop during the ramp-in, duration; retargets of a running gait (boundary,
 * continuity through the blend, cycle count, refusals, cycles after a change). */
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdint.h>
#include <math.h>
#include <stdlib.h>

#include <cmocka.h>

#include "fin_gait.h"

#define PI 3.14159265358979323846

static fin_gait_params_t params(float f, float stroke, float pitch, float spo, uint16_t cycles, uint8_t dir)
{
    fin_gait_params_t p = {0};
    p.frequency_hz = f;
    p.stroke_amplitude_deg = stroke;
    p.pitch_amplitude_deg = pitch;
    p.stroke_pitch_offset_deg = spo;
    p.cycles = cycles;
    p.direction = dir;
    p.ramp_cycles = 0.0f; /* default 0.5 */
    return p;
}

static fin_gait_setpoint_t eval_at(fin_gait_t *g, uint64_t t_us)
{
    fin_gait_setpoint_t sp;
    assert_int_equal(fin_gait_eval(g, t_us, &sp), FIN_OK);
    return sp;
}

/* Position jump and velocity jump across t_us (h_us either side) are small; the analytic rate agrees with the
 * finite difference of the position. */
static void assert_continuous_h(fin_gait_t *g, uint64_t t_us, uint64_t h_us)
{
    fin_gait_t a = *g, b = *g;
    fin_gait_setpoint_t s0 = eval_at(&a, t_us - h_us), s1 = eval_at(&b, t_us + h_us);
    double dt = 2e-6 * (double)h_us;
    /* no jump beyond what the rate explains over dt */
    assert_true(fabs((double)(s1.stroke_deg - s0.stroke_deg)) < 1.5 * dt * (fabs((double)s0.stroke_rate_dps) + 1.0));
    assert_true(fabs((double)(s1.pitch_deg - s0.pitch_deg)) < 1.5 * dt * (fabs((double)s0.pitch_rate_dps) + 1.0));
    assert_true(fabs((double)(s1.stroke_rate_dps - s0.stroke_rate_dps)) < 2.0);
    assert_true(fabs((double)(s1.pitch_rate_dps - s0.pitch_rate_dps)) < 2.0);
    double fd_s = (double)(s1.stroke_deg - s0.stroke_deg) / dt;
    double fd_p = (double)(s1.pitch_deg - s0.pitch_deg) / dt;
    assert_true(fabs(fd_s - 0.5 * (double)(s0.stroke_rate_dps + s1.stroke_rate_dps)) < 3.0);
    assert_true(fabs(fd_p - 0.5 * (double)(s0.pitch_rate_dps + s1.pitch_rate_dps)) < 3.0);
}

static void assert_continuous(fin_gait_t *g, uint64_t t_us) { assert_continuous_h(g, t_us, 50); }

static void test_start_at_rest_and_ramp_continuity(void **state)
{
    (void)state;
    fin_gait_params_t p = params(1.0f, 40.0f, 30.0f, 0.0f, 4, FIN_GAIT_FORWARD);
    fin_gait_t g;
    assert_int_equal(fin_gait_start(&g, &p, 1000000), FIN_OK);
    fin_gait_setpoint_t sp = eval_at(&g, 1000000);
    assert_true(fabs((double)sp.stroke_deg) < 1e-4 && fabs((double)sp.pitch_deg) < 1e-4);
    assert_true(fabs((double)sp.stroke_rate_dps) < 1e-3 && fabs((double)sp.pitch_rate_dps) < 1e-3);
    assert_int_equal(sp.phase, FIN_GAIT_RAMP_IN);
    assert_int_equal(sp.cycle, 0);
    /* before the start time counts as the start */
    sp = eval_at(&g, 0);
    assert_true(fabs((double)sp.stroke_deg) < 1e-4);
    /* ramp-in -> steady (0.5 cycle = 0.5 s) and steady -> ramp-out (0.5 + 4 s) */
    assert_continuous(&g, 1000000 + 500000);
    assert_continuous(&g, 1000000 + 4500000);
    /* ramp-out ends at rest: position and velocity near 0 just before the end */
    fin_gait_t h = g;
    sp = eval_at(&h, 1000000 + 5000000 - 100);
    assert_true(fabs((double)sp.stroke_deg) < 1e-3 && fabs((double)sp.pitch_deg) < 1e-3);
    assert_true(fabs((double)sp.stroke_rate_dps) < 0.1 && fabs((double)sp.pitch_rate_dps) < 0.1);
}

static void test_analytic_rate_matches_position_everywhere(void **state)
{
    (void)state;
    fin_gait_params_t p = params(1.75f, 55.0f, 38.0f, -22.5f, 3, FIN_GAIT_BACKWARD);
    fin_gait_t g;
    assert_int_equal(fin_gait_start(&g, &p, 0), FIN_OK);
    uint64_t total;
    assert_int_equal(fin_gait_duration_us(&p, &total), FIN_OK);
    for (uint64_t t = 1000; t + 1000 < total; t += 7919) assert_continuous(&g, t);
}

static void test_cycle_counting_and_boundaries(void **state)
{
    (void)state;
    const uint16_t n = 10;
    fin_gait_params_t p = params(2.0f, 25.0f, 15.0f, 45.0f, n, FIN_GAIT_FORWARD);
    fin_gait_t g;
    assert_int_equal(fin_gait_start(&g, &p, 0), FIN_OK);
    int boundaries = 0;
    uint16_t last = 0, max_cycle = 0;
    int steady_samples = 0, done_seen = 0;
    for (uint64_t t = 0; t <= 7000000; t += 1000) {
        fin_gait_setpoint_t sp = eval_at(&g, t);
        if (sp.done) {
            done_seen = 1;
            assert_int_equal(sp.phase, FIN_GAIT_DONE);
            assert_int_equal(sp.cycle, n + 1);
            assert_true(sp.stroke_deg == 0.0f && sp.pitch_deg == 0.0f);
            continue;
        }
        assert_true(sp.cycle >= last); /* monotone */
        if (sp.cycle_boundary) {
            boundaries++;
            assert_int_equal(sp.cycle, last + 1); /* one boundary per new cycle, on its first evaluation */
        }
        if (sp.phase == FIN_GAIT_STEADY) {
            steady_samples++;
            assert_true(sp.cycle >= 1 && sp.cycle <= n);
        }
        if (sp.phase == FIN_GAIT_RAMP_IN) assert_int_equal(sp.cycle, 0);
        if (sp.phase == FIN_GAIT_RAMP_OUT) assert_int_equal(sp.cycle, n + 1);
        /* steady cycle k starts at ramp (0.25 s) + (k-1) * 0.5 s, where the carrier phase is 0 */
        if (sp.phase == FIN_GAIT_STEADY && sp.cycle_boundary) {
            double start = 0.25 + (double)(sp.cycle - 1) * 0.5;
            assert_true(fabs((double)t * 1e-6 - start) <= 0.0011);
            assert_true(sp.cycle_fraction < 0.01f || sp.cycle_fraction > 0.99f);
        }
        last = sp.cycle;
        if (sp.cycle > max_cycle) max_cycle = sp.cycle;
    }
    assert_true(done_seen);
    assert_int_equal(boundaries, n + 1); /* cycles 1..n and the ramp-out */
    assert_int_equal(max_cycle, n + 1);
    assert_true(abs(steady_samples - 5000) <= 1); /* 10 cycles at 2 Hz = 5 s at 1 kHz */
}

/* Steady part: theta(t) = Theta sin(2 pi f t + delta), delta = 90 deg + SPO; t counts from the end of the ramp-in. */
static void test_spo_convention_quarter_cycle_lead(void **state)
{
    (void)state;
    const float spos[] = {-22.5f, 0.0f, 22.5f, 45.0f};
    for (size_t k = 0; k < sizeof spos / sizeof spos[0]; k++) {
        fin_gait_params_t p = params(1.25f, 40.0f, 30.0f, spos[k], 6, FIN_GAIT_FORWARD);
        fin_gait_t g;
        assert_int_equal(fin_gait_start(&g, &p, 0), FIN_OK);
        double ramp = 0.5 / 1.25, w = 2.0 * PI * 1.25, delta = (90.0 + (double)spos[k]) * PI / 180.0;
        for (int i = 0; i < 200; i++) {
            double t = ramp + 0.05 + 0.0213 * (double)i;
            fin_gait_setpoint_t sp = eval_at(&g, (uint64_t)llround(t * 1e6));
            double tt = (double)llround(t * 1e6) * 1e-6 - ramp;
            assert_int_equal(sp.phase, FIN_GAIT_STEADY);
            assert_true(fabs((double)sp.stroke_deg - 40.0 * sin(w * tt)) < 1e-3);
            assert_true(fabs((double)sp.pitch_deg - 30.0 * sin(w * tt + delta)) < 1e-3);
            assert_true(fabs((double)sp.pitch_rate_dps - 30.0 * w * cos(w * tt + delta)) < 1e-2);
        }
    }
    /* SPO 0: the pitch peaks where the stroke crosses zero upwards (pitch leads by a quarter cycle) */
    fin_gait_params_t p = params(1.0f, 40.0f, 30.0f, 0.0f, 4, FIN_GAIT_FORWARD);
    fin_gait_t g;
    assert_int_equal(fin_gait_start(&g, &p, 0), FIN_OK);
    fin_gait_setpoint_t sp = eval_at(&g, 1500000); /* ramp 0.5 s + one full cycle: carrier phase 0 */
    assert_true(fabs((double)sp.stroke_deg) < 1e-3 && sp.stroke_rate_dps > 0.0f);
    assert_true(fabs((double)sp.pitch_deg - 30.0) < 1e-3);
}

static void test_backward_is_pitch_phase_plus_180(void **state)
{
    (void)state;
    fin_gait_params_t pf = params(1.5f, 32.5f, 38.0f, -22.5f, 5, FIN_GAIT_FORWARD);
    fin_gait_params_t pb = pf;
    pb.direction = FIN_GAIT_BACKWARD;
    fin_gait_t gf, gb;
    assert_int_equal(fin_gait_start(&gf, &pf, 0), FIN_OK);
    assert_int_equal(fin_gait_start(&gb, &pb, 0), FIN_OK);
    uint64_t total;
    assert_int_equal(fin_gait_duration_us(&pf, &total), FIN_OK);
    for (uint64_t t = 0; t < total; t += 997) {
        fin_gait_setpoint_t f = eval_at(&gf, t), b = eval_at(&gb, t);
        assert_true(fabs((double)(f.stroke_deg - b.stroke_deg)) < 1e-5);
        assert_true(fabs((double)(f.stroke_rate_dps - b.stroke_rate_dps)) < 1e-4);
        assert_true(fabs((double)(f.pitch_deg + b.pitch_deg)) < 1e-4); /* sin(x + pi) = -sin x */
        assert_true(fabs((double)(f.pitch_rate_dps + b.pitch_rate_dps)) < 1e-3);
        assert_int_equal(f.cycle, b.cycle);
    }
    /* the same as a forward gait with the SPO shifted by 180 deg */
    fin_gait_params_t ps = pf;
    ps.stroke_pitch_offset_deg = pf.stroke_pitch_offset_deg + 180.0f;
    fin_gait_t gs;
    assert_int_equal(fin_gait_start(&gs, &ps, 0), FIN_OK);
    assert_int_equal(fin_gait_start(&gb, &pb, 0), FIN_OK);
    for (uint64_t t = 0; t < total; t += 1009) {
        fin_gait_setpoint_t s = eval_at(&gs, t), b = eval_at(&gb, t);
        assert_true(fabs((double)(s.pitch_deg - b.pitch_deg)) < 1e-3);
    }
}

static void test_stop_during_ramp_in(void **state)
{
    (void)state;
    fin_gait_params_t p = params(1.0f, 55.0f, 55.0f, 0.0f, 0, FIN_GAIT_FORWARD); /* run until stopped */
    fin_gait_t g;
    assert_int_equal(fin_gait_start(&g, &p, 0), FIN_OK);
    fin_gait_setpoint_t before = eval_at(&g, 300000);
    assert_int_equal(before.phase, FIN_GAIT_RAMP_IN);
    assert_int_equal(fin_gait_stop(&g, 300000), FIN_OK);
    assert_continuous(&g, 300000);
    fin_gait_setpoint_t sp = eval_at(&g, 300001);
    assert_int_equal(sp.phase, FIN_GAIT_RAMP_OUT);
    assert_int_equal(sp.cycle, 1);         /* current (0) + 1 */
    assert_int_equal(sp.cycle_boundary, 1); /* the ramp-out's first evaluation */
    sp = eval_at(&g, 300000 + 499000);      /* ramp-out lasts one ramp length (0.5 s) */
    assert_false(sp.done);
    assert_true(fabs((double)sp.stroke_deg) < 0.01 && fabs((double)sp.pitch_deg) < 0.01);
    sp = eval_at(&g, 300000 + 500001); /* within 1 us (floating-point rounding of tau - stop time) */
    assert_true(sp.done);
    assert_int_equal(sp.phase, FIN_GAIT_DONE);
    assert_int_equal(fin_gait_stop(&g, 900000), FIN_ERR_STATE);
    /* a second stop while ramping out keeps the first ramp-out */
    assert_int_equal(fin_gait_start(&g, &p, 0), FIN_OK);
    assert_int_equal(fin_gait_stop(&g, 2000000), FIN_OK);
    assert_int_equal(fin_gait_stop(&g, 2100000), FIN_OK);
    sp = eval_at(&g, 2500000);
    assert_true(sp.done);
}

static void test_duration(void **state)
{
    (void)state;
    fin_gait_params_t p = params(0.75f, 40.0f, 30.0f, 22.5f, 10, FIN_GAIT_FORWARD);
    uint64_t d;
    assert_int_equal(fin_gait_duration_us(&p, &d), FIN_OK);
    assert_true(llabs((long long)d - (long long)llround(11.0 / 0.75 * 1e6)) <= 1); /* (2 x 0.5 + 10) cycles */
    fin_gait_t g;
    assert_int_equal(fin_gait_start(&g, &p, 5000), FIN_OK);
    assert_false(eval_at(&g, 5000 + d - 1000).done);
    assert_true(eval_at(&g, 5000 + d).done);
    p.ramp_cycles = 1.0f;
    assert_int_equal(fin_gait_duration_us(&p, &d), FIN_OK);
    assert_true(llabs((long long)d - (long long)llround(12.0 / 0.75 * 1e6)) <= 1);
    p.cycles = 0;
    assert_int_equal(fin_gait_duration_us(&p, &d), FIN_OK);
    assert_int_equal(d, 0);
}

static void test_rejects_bad_arguments(void **state)
{
    (void)state;
    fin_gait_t g;
    fin_gait_setpoint_t sp;
    uint64_t d;
    fin_gait_params_t p = params(1.0f, 40.0f, 30.0f, 0.0f, 4, FIN_GAIT_FORWARD);
    assert_int_equal(fin_gait_start(NULL, &p, 0), FIN_ERR_ARG);
    assert_int_equal(fin_gait_start(&g, NULL, 0), FIN_ERR_ARG);
    assert_int_equal(fin_gait_eval(NULL, 0, &sp), FIN_ERR_ARG);
    assert_int_equal(fin_gait_duration_us(&p, NULL), FIN_ERR_ARG);
    fin_gait_params_t bad = p;
    bad.frequency_hz = 0.0f;
    assert_int_equal(fin_gait_start(&g, &bad, 0), FIN_ERR_ARG);
    bad = p;
    bad.frequency_hz = NAN;
    assert_int_equal(fin_gait_duration_us(&bad, &d), FIN_ERR_ARG);
    bad = p;
    bad.stroke_amplitude_deg = 136.0f;
    assert_int_equal(fin_gait_start(&g, &bad, 0), FIN_ERR_ARG);
    bad = p;
    bad.direction = 2;
    assert_int_equal(fin_gait_start(&g, &bad, 0), FIN_ERR_ARG);
    bad = p;
    bad.stroke_pitch_offset_deg = 400.0f;
    assert_int_equal(fin_gait_start(&g, &bad, 0), FIN_ERR_ARG);
}

/* Evaluates a copy of g every 100 us over [t0, t1] and checks continuity at every step (+-5 us: inside a blend the
 * acceleration is several times the steady one, so the 2 deg/s rate bound needs the shorter interval). */
static void assert_continuous_over(const fin_gait_t *g, uint64_t t0, uint64_t t1)
{
    fin_gait_t c = *g;
    for (uint64_t t = t0; t <= t1; t += 100) assert_continuous_h(&c, t, 5);
}

/* The first time at or after t_us (1 us steps) at which a copy of g reports gait_changed; its set-point in *sp. */
static uint64_t first_change(const fin_gait_t *g, uint64_t t_us, uint64_t t_end, fin_gait_setpoint_t *sp)
{
    fin_gait_t c = *g;
    for (uint64_t t = t_us; t <= t_end; t += 1) {
        *sp = eval_at(&c, t);
        if (sp->gait_changed) return t;
    }
    fail_msg("no gait change before %llu us", (unsigned long long)t_end);
    return 0;
}

static void test_retarget_takes_effect_at_the_next_boundary(void **state)
{
    (void)state;
    fin_gait_params_t a = params(1.0f, 40.0f, 30.0f, 0.0f, 0, FIN_GAIT_FORWARD);
    fin_gait_params_t b = params(1.75f, 25.0f, 45.0f, -22.5f, 0, FIN_GAIT_FORWARD);
    fin_gait_t g, ref;
    assert_int_equal(fin_gait_start(&g, &a, 0), FIN_OK);
    ref = g;
    /* ramp 0.5 s, cycle k starts at 0.5 + (k - 1) s; the command comes in the middle of cycle 2 */
    fin_gait_setpoint_t sp = eval_at(&g, 2100000);
    assert_int_equal(sp.cycle, 2);
    assert_int_equal(fin_gait_retarget(&g, &b, 2100000), FIN_OK);
    /* not before the boundary: identical to the unchanged gait up to 2.5 s */
    for (uint64_t t = 2100000; t < 2500000; t += 997) {
        fin_gait_t r1 = ref;
        fin_gait_setpoint_t s0 = eval_at(&g, t), s1 = eval_at(&r1, t);
        assert_true(s0.stroke_deg == s1.stroke_deg && s0.pitch_deg == s1.pitch_deg);
        assert_false(s0.gait_changed);
        assert_int_equal(s0.cycle, 2);
    }
    uint64_t t_change = first_change(&g, 2499000, 2600000, &sp);
    assert_int_equal(t_change, 2500000);          /* exactly at the boundary (carrier phase 0) */
    assert_int_equal(sp.cycle, 3);                 /* the first cycle of the new gait */
    assert_int_equal(sp.cycle_boundary, 1);
    assert_true(sp.cycle_fraction < 1e-4f || sp.cycle_fraction > 0.9999f);
    /* after the blend (a quarter cycle of phase), the new gait exactly: the blend spans 0.5 / (1 + 1.75) s and
     * carries the phase a quarter cycle, then the carrier runs at 1.75 Hz */
    double blend = 0.5 / 2.75, w = 2.0 * PI * 1.75, d = (90.0 - 22.5) * PI / 180.0;
    for (int i = 0; i < 100; i++) {
        double t = 2.5 + blend + 0.001 + 0.0047 * (double)i;
        uint64_t tu = (uint64_t)llround(t * 1e6);
        double psi = 0.5 * PI + w * ((double)tu * 1e-6 - 2.5 - blend);
        sp = eval_at(&g, tu);
        assert_true(fabs((double)sp.stroke_deg - 25.0 * sin(psi)) < 2e-3);
        assert_true(fabs((double)sp.pitch_deg - 45.0 * sin(psi + d)) < 2e-3);
        assert_true(fabs((double)sp.stroke_rate_dps - 25.0 * w * cos(psi)) < 2e-2);
    }
    /* the next boundary: a full cycle of phase after the change, at the new frequency */
    double t_next = 2.5 + blend + 0.75 / 1.75;
    fin_gait_t c = g;
    fin_gait_setpoint_t s_before = eval_at(&c, (uint64_t)llround(t_next * 1e6) - 2);
    fin_gait_setpoint_t s_after = eval_at(&c, (uint64_t)llround(t_next * 1e6) + 2);
    assert_int_equal(s_before.cycle, 3);
    assert_int_equal(s_after.cycle, 4);
    assert_false(s_after.gait_changed);
}

static void test_retarget_continuity_through_the_blend(void **state)
{
    (void)state;
    /* frequency up and down, amplitudes, offset, and both direction changes (pitch phase + 180 deg) */
    const fin_gait_params_t from[] = {
        params(1.0f, 40.0f, 30.0f, 0.0f, 0, FIN_GAIT_FORWARD),
        params(2.0f, 20.0f, 15.0f, 45.0f, 0, FIN_GAIT_FORWARD),
        params(1.25f, 35.0f, 40.0f, -22.5f, 0, FIN_GAIT_FORWARD),
        params(1.5f, 30.0f, 25.0f, 22.5f, 0, FIN_GAIT_BACKWARD),
    };
    const fin_gait_params_t to[] = {
        params(2.0f, 10.0f, 50.0f, 45.0f, 0, FIN_GAIT_FORWARD),
        params(0.75f, 55.0f, 5.0f, -22.5f, 0, FIN_GAIT_FORWARD),
        params(1.25f, 35.0f, 40.0f, -22.5f, 0, FIN_GAIT_BACKWARD),
        params(1.5f, 30.0f, 25.0f, 22.5f, 0, FIN_GAIT_FORWARD),
    };
    for (size_t k = 0; k < sizeof from / sizeof from[0]; k++) {
        fin_gait_t g;
        assert_int_equal(fin_gait_start(&g, &from[k], 0), FIN_OK);
        uint64_t t_cmd = 3000000;
        assert_int_equal(fin_gait_retarget(&g, &to[k], t_cmd), FIN_OK);
        fin_gait_setpoint_t sp;
        uint64_t t_b = first_change(&g, t_cmd, t_cmd + 2000000, &sp);
        uint64_t blend_us = (uint64_t)(0.5e6 / (double)(from[k].frequency_hz + to[k].frequency_hz));
        assert_continuous_over(&g, t_b - 20000, t_b + blend_us + 20000);
        /* the velocity really changes (not a trivially held gait) yet never steps between 1 ms control steps */
        fin_gait_t c = g;
        float prev_rate = eval_at(&c, t_b - 1000).pitch_rate_dps;
        for (uint64_t t = t_b; t <= t_b + blend_us + 1000; t += 1000) {
            float r = eval_at(&c, t).pitch_rate_dps;
            double bound = 0.001 * 4.0 * pow(2.0 * PI * 2.0, 2) * 60.0 * 4.0; /* a generous acceleration bound */
            assert_true(fabs((double)(r - prev_rate)) < bound);
            prev_rate = r;
        }
    }
}

static void test_retarget_cycle_counter_continues(void **state)
{
    (void)state;
    fin_gait_params_t p = params(1.0f, 30.0f, 20.0f, 0.0f, 0, FIN_GAIT_FORWARD);
    fin_gait_t g;
    assert_int_equal(fin_gait_start(&g, &p, 0), FIN_OK);
    const float freqs[] = {0.75f, 2.0f, 1.25f, 1.75f, 1.0f};
    uint16_t last = 0, changes = 0, boundaries = 0, pending_for = 0;
    for (uint64_t t = 0; t <= 30000000 && changes < 25; t += 1000) {
        fin_gait_setpoint_t sp = eval_at(&g, t);
        assert_true(sp.cycle == last || sp.cycle == last + 1); /* never skips, never goes back */
        if (sp.cycle_boundary) boundaries++;
        if (sp.gait_changed) {
            changes++;
            assert_int_equal(sp.cycle, pending_for); /* the change lands on the cycle it was due for */
            assert_int_equal(sp.cycle_boundary, 1);
        }
        /* one change per cycle, sent 100 ms into each cycle, alternating direction */
        if (sp.cycle >= 1 && sp.cycle != last && sp.cycle <= 25) {
            fin_gait_params_t q = params(freqs[sp.cycle % 5], 20.0f + (float)(sp.cycle % 3) * 10.0f, 30.0f,
                                         (float)(sp.cycle % 4) * 22.5f - 22.5f, 0,
                                         (uint8_t)(sp.cycle % 2 ? FIN_GAIT_BACKWARD : FIN_GAIT_FORWARD));
            assert_int_equal(fin_gait_retarget(&g, &q, t + 100000), FIN_OK);
            pending_for = (uint16_t)(sp.cycle + 1);
        }
        last = sp.cycle;
    }
    assert_int_equal(changes, 25);
    assert_int_equal(last, 26);
    assert_int_equal(boundaries, 26); /* cycles 1..26 */
}

static void test_retarget_refusals_leave_the_gait_untouched(void **state)
{
    (void)state;
    fin_gait_params_t p = params(1.5f, 30.0f, 20.0f, 0.0f, 0, FIN_GAIT_FORWARD);
    fin_gait_t g, idle = {0};
    assert_int_equal(fin_gait_retarget(&idle, &p, 0), FIN_ERR_STATE);
    assert_int_equal(fin_gait_start(&g, &p, 0), FIN_OK);
    (void)eval_at(&g, 1000000);
    fin_gait_t before = g;
    fin_gait_params_t bad = p;
    bad.stroke_amplitude_deg = 200.0f;
    assert_int_equal(fin_gait_retarget(&g, &bad, 1000000), FIN_ERR_ARG);
    bad = p;
    bad.frequency_hz = NAN;
    assert_int_equal(fin_gait_retarget(&g, &bad, 1000000), FIN_ERR_ARG);
    assert_int_equal(fin_gait_retarget(NULL, &p, 1000000), FIN_ERR_ARG);
    assert_memory_equal(&g, &before, sizeof g);
    /* once ramping out, a change is refused */
    assert_int_equal(fin_gait_stop(&g, 1200000), FIN_OK);
    assert_int_equal(fin_gait_retarget(&g, &p, 1300000), FIN_ERR_STATE);
    /* a finite gait's automatic ramp-out counts as ramping out too */
    fin_gait_params_t f = params(2.0f, 20.0f, 20.0f, 0.0f, 2, FIN_GAIT_FORWARD); /* ramp 0.25 s + 2 x 0.5 s */
    assert_int_equal(fin_gait_start(&g, &f, 0), FIN_OK);
    assert_int_equal(fin_gait_retarget(&g, &p, 1300000), FIN_ERR_STATE);
}

static void test_retarget_cycles_count_from_the_boundary(void **state)
{
    (void)state;
    fin_gait_params_t a = params(2.0f, 20.0f, 20.0f, 0.0f, 2, FIN_GAIT_FORWARD); /* would end after cycle 2 */
    fin_gait_params_t b = params(1.0f, 30.0f, 25.0f, 22.5f, 3, FIN_GAIT_BACKWARD);
    fin_gait_t g;
    assert_int_equal(fin_gait_start(&g, &a, 0), FIN_OK);
    /* during the ramp-in: takes effect at cycle 1 (the end of the ramp-in, 0.25 s) */
    assert_int_equal(fin_gait_retarget(&g, &b, 100000), FIN_OK);
    fin_gait_setpoint_t sp;
    assert_int_equal(first_change(&g, 100000, 400000, &sp), 250000);
    assert_int_equal(sp.cycle, 1);
    assert_continuous_over(&g, 200000, 600000);
    /* b runs cycles 1..3 then ramps out (cycle 4) and finishes */
    uint16_t max_steady = 0;
    int done = 0;
    for (uint64_t t = 250000; t <= 6000000; t += 1000) {
        sp = eval_at(&g, t);
        if (sp.phase == FIN_GAIT_STEADY && sp.cycle > max_steady) max_steady = sp.cycle;
        if (sp.phase == FIN_GAIT_RAMP_OUT) assert_int_equal(sp.cycle, 4);
        if (sp.done) {
            done = 1;
            break;
        }
    }
    assert_true(done);
    assert_int_equal(max_steady, 3);
    /* a later change before the boundary replaces the pending one */
    fin_gait_params_t c = params(1.0f, 10.0f, 10.0f, 0.0f, 0, FIN_GAIT_FORWARD);
    fin_gait_params_t dd = params(1.0f, 50.0f, 10.0f, 0.0f, 0, FIN_GAIT_FORWARD);
    assert_int_equal(fin_gait_start(&g, &c, 0), FIN_OK);
    assert_int_equal(fin_gait_retarget(&g, &b, 700000), FIN_OK);
    assert_int_equal(fin_gait_retarget(&g, &dd, 900000), FIN_OK);
    assert_int_equal(first_change(&g, 900000, 2000000, &sp), 1500000);
    assert_int_equal(sp.cycle, 2);
    sp = eval_at(&g, 1500000 + 250000); /* the blend's end (a quarter cycle at 1 Hz): the new gait's stroke peak */
    assert_true(fabs(fabs((double)sp.stroke_deg) - 50.0) < 0.05);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_start_at_rest_and_ramp_continuity),
        cmocka_unit_test(test_analytic_rate_matches_position_everywhere),
        cmocka_unit_test(test_cycle_counting_and_boundaries),
        cmocka_unit_test(test_spo_convention_quarter_cycle_lead),
        cmocka_unit_test(test_backward_is_pitch_phase_plus_180),
        cmocka_unit_test(test_stop_during_ramp_in),
        cmocka_unit_test(test_duration),
        cmocka_unit_test(test_rejects_bad_arguments),
        cmocka_unit_test(test_retarget_takes_effect_at_the_next_boundary),
        cmocka_unit_test(test_retarget_continuity_through_the_blend),
        cmocka_unit_test(test_retarget_cycle_counter_continues),
        cmocka_unit_test(test_retarget_refusals_leave_the_gait_untouched),
        cmocka_unit_test(test_retarget_cycles_count_from_the_boundary),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
