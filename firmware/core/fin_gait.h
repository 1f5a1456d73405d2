/* Gait generator: smooth sinusoidal stroke/pitch set-points from gait parameters and a time passed in (no clock).
 *
 * Kinematics (steady part): stroke phi(t) = Phi sin(2 pi f t), pitch theta(t) = Theta sin(2 pi f t + delta) with
 * delta = 90 deg + SPO for forward gaits and delta = 270 deg + SPO (+ 180 deg) for backward gaits: SPO 0 is a
 * quarter-cycle pitch lead (FIN_GAIT_PITCH_LEAD_AT_ZERO_SPO_DEG in fin_gait.c; docs/architecture.md, "Kinematics
 * and the meaning of the stroke-pitch offset"). t counts from the end of the ramp-in. */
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

typedef struct {
    float frequency_hz;            /* flap frequency, (0, 20] Hz */
    float stroke_amplitude_deg;    /* Phi, [0, 135] */
    float pitch_amplitude_deg;     /* Theta, [0, 135] */
    float stroke_pitch_offset_deg; /* SPO in degrees of phase (22.5 = 1/16 cycle), [-360, 360]; delta = 90 + SPO */
    uint16_t cycles;               /* steady cycles; 0 = run until fin_gait_stop */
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
    float cycle_fraction;   /* position inside the current cycle, [0, 1) (carrier phase / 2 pi) */
} fin_gait_setpoint_t;

typedef struct {
    fin_gait_params_t p;
    uint64_t t_start_us;
    double omega;          /* rad/s */
    double delta;          /* rad, direction included */
    double ramp_s;         /* ramp duration */
    double stop_tau_s;     /* time since start at which the ramp-out begins */
    double stop_env;       /* envelope value and slope when the ramp-out began */
    double stop_env_rate;
    uint8_t phase;
    uint8_t stopping;      /* 1 once a ramp-out time is fixed */
    uint16_t last_cycle;
    uint8_t last_phase;
} fin_gait_t;

/* Starts a gait at t_us; FIN_ERR_ARG for NULL or out-of-range parameters. */
fin_status_t fin_gait_start(fin_gait_t *g, const fin_gait_params_t *p, uint64_t t_us);
/* Ramps out smoothly from t_us (position and velocity continuous); FIN_ERR_STATE if idle or done. */
fin_status_t fin_gait_stop(fin_gait_t *g, uint64_t t_us);
/* Set-points at t_us (t_us before the start time counts as the start). */
fin_status_t fin_gait_eval(fin_gait_t *g, uint64_t t_us, fin_gait_setpoint_t *out);
/* Total duration in microseconds of a gait with a fixed cycle count (0 if cycles == 0). */
fin_status_t fin_gait_duration_us(const fin_gait_params_t *p, uint64_t *out_us);

#endif /* FIN_GAIT_H */
