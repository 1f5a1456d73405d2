/* Gait generator: smooth sinusoidal stroke/pitch set-points from gait parameters and a time passed in (no clock).
 *
 * Kinematics (steady part): stroke phi(t) = Phi sin(2 pi f t), pitch theta(t) = Theta sin(2 pi f t + delta) with
 * delta = 90 deg + SPO for forward gaits and delta = 270 deg + SPO (+ 180 deg) for backward gaits: SPO 0 is a
 * quarter-cycle pitch lead (FIN_GAIT_PITCH_LEAD_AT_ZERO_SPO_DEG in fin_gait.c; docs/architecture.md, "Kinematics
 * and the meaning of the stroke-pitch offset"). t counts from the end of the ramp-in. A running gait can be changed
 * (fin_gait_retarget): the change takes effect at the next cycle boundary and blends over a quarter cycle. */
#ifndef FIN_GAIT_H
#define FIN_GAIT_H

#include <stdint.h>
#include "fin_status.h"

typedef enum {
    FIN_GAIT_IDLE = 0,     /* never started */
    FIN_GAIT_RAMP_IN = 1,  /* amplitude envelope rising from 0 to 1 */
    FIN_GAIT_STEADY = 2,   /* full amplitude, cycles 1..N */
    FIN_GAIT_RAMP_OUT = 3, /* amplitude envelope falling to 0 */
    FIN_GAIT_DONE = 4      /* finished; set-points are 0 */
} fin_gait_phase_t;

#define FIN_GAIT_FORWARD 0u
#define FIN_GAIT_BACKWARD 1u
#define FIN_GAIT_DEFAULT_RAMP_CYCLES 0.5f
#define FIN_GAIT_MAX_FREQUENCY_HZ 20.0f
#define FIN_GAIT_MAX_AMPLITUDE_DEG 135.0f
#define FIN_GAIT_BLEND_CYCLES 0.25 /* a gait change blends over this much carrier phase (cycles) */

typedef struct {
    float frequency_hz;            /* flap frequency, (0, 20] Hz */
    float stroke_amplitude_deg;    /* Phi, [0, 135] */
    float pitch_amplitude_deg;     /* Theta, [0, 135] */
    float stroke_pitch_offset_deg; /* SPO in degrees of phase (22.5 = 1/16 cycle), [-360, 360]; delta = 90 + SPO */
    uint16_t cycles;               /* steady cycles (after a retarget: from its boundary); 0 = until fin_gait_stop */
    uint8_t direction;             /* FIN_GAIT_FORWARD or FIN_GAIT_BACKWARD (pitch phase + 180 deg) */
    float ramp_cycles;             /* ramp-in/out length in cycles; <= 0 selects 0.5 */
} fin_gait_params_t;

typedef struct {
    float stroke_deg, pitch_deg;           /* set-points */
    float stroke_rate_dps, pitch_rate_dps; /* analytic time derivatives (deg/s), for feed-forward */
    uint16_t cycle;         /* 0 during ramp-in, 1..N steady, N+1 during ramp-out (after a stop: current+1) */
    uint8_t phase;          /* fin_gait_phase_t */
    uint8_t cycle_boundary; /* 1 on the first evaluation of a new steady cycle or of the ramp-out */
    uint8_t done;           /* 1 once the ramp-out has finished */
    uint8_t gait_changed;   /* 1 on the first evaluation after a fin_gait_retarget took effect (cycle = its first) */
    float cycle_fraction;   /* position inside the current cycle, [0, 1) (carrier phase / 2 pi) */
} fin_gait_setpoint_t;

/* One stretch of the carrier between gait changes: from tau seg_t0 (seconds since the start) with carrier phase
 * seg_psi0 (a whole number of cycles), a raised-cosine blend of blend_s seconds from the *0 to the *1 values, then
 * the *1 values. The first segment starts at the end of the ramp-in (phase 0) and has no blend. */
typedef struct {
    double t0, psi0, blend_s;
    double w0, w1;   /* carrier rate, rad/s */
    double as0, as1; /* stroke amplitude, deg */
    double ap0, ap1; /* pitch amplitude, deg */
    double d0, d1;   /* pitch phase delta, rad (direction included); |d1 - d0| <= pi */
    uint32_t cycle;  /* index of the segment's first steady cycle */
} fin_gait_segment_t;

typedef struct {
    fin_gait_params_t p;       /* the gait running (after a change took effect: the new one, blend included) */
    fin_gait_params_t next;    /* a change waiting for the next cycle boundary (has_next) */
    uint64_t t_start_us;
    double ramp_s;             /* ramp-in duration; the carrier phase is 0 at its end */
    fin_gait_segment_t seg;
    uint32_t last_steady;      /* last steady cycle before the automatic ramp-out (0: run until fin_gait_stop) */
    double next_tau_s;         /* when the pending change takes effect (a cycle boundary) */
    uint32_t next_cycle;       /* the first cycle of the pending gait */
    double stop_tau_s;         /* time since start at which the ramp-out began */
    double stop_env;           /* envelope value and slope when the ramp-out began */
    double stop_env_rate;
    double stop_ramp_s;        /* ramp-out duration (ramp cycles of the gait running at the stop) */
    uint32_t stop_cycle;       /* cycle reported during the ramp-out */
    uint8_t phase;
    uint8_t stopping;          /* 1 once the ramp-out has begun */
    uint8_t has_next;
    uint8_t changed;           /* a change took effect and has not been reported by fin_gait_eval yet */
    uint16_t last_cycle;
    uint8_t last_phase;
} fin_gait_t;

/* Starts a gait at t_us; FIN_ERR_ARG for NULL or out-of-range parameters. */
fin_status_t fin_gait_start(fin_gait_t *g, const fin_gait_params_t *p, uint64_t t_us);
/* Changes the running gait at the next cycle boundary (carrier phase a whole cycle; during the ramp-in: its end)
 * after t_us. From there frequency, amplitudes and pitch phase blend from the old to the new values over
 * FIN_GAIT_BLEND_CYCLES of carrier phase (raised cosine, the phase integrated from the frequency), so position and
 * velocity stay continuous; the pitch phase takes the shorter way (a direction change: +180 deg). The cycle count
 * continues; p->cycles counts steady cycles from the boundary (0: until fin_gait_stop). A later call before the
 * boundary replaces the pending gait. FIN_ERR_ARG for bad parameters (the running gait untouched), FIN_ERR_STATE if
 * idle, done or ramping out. */
fin_status_t fin_gait_retarget(fin_gait_t *g, const fin_gait_params_t *p, uint64_t t_us);
/* Ramps out smoothly from t_us (position and velocity continuous); FIN_ERR_STATE if idle or done. */
fin_status_t fin_gait_stop(fin_gait_t *g, uint64_t t_us);
/* Set-points at t_us (t_us before the start time counts as the start). */
fin_status_t fin_gait_eval(fin_gait_t *g, uint64_t t_us, fin_gait_setpoint_t *out);
/* Total duration in microseconds of a gait with a fixed cycle count (0 if cycles == 0). */
fin_status_t fin_gait_duration_us(const fin_gait_params_t *p, uint64_t *out_us);

#endif /* FIN_GAIT_H */
