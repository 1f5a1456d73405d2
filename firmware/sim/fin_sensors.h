/* Sensor board model: pots with backlash and noise, 3-axis load cell on a resonant mount with drift and cross-talk,
 * current shunts with noise and PWM ripple, supply divider; all into 16-bit ADC counts with per-board gain errors. */
#ifndef FIN_SENSORS_H
#define FIN_SENSORS_H

#include <stdint.h>
#include "fin_domain.h"
#include "fin_params.h"
#include "fin_rng.h"

/* One output per ADC channel, in the domain's channel order (core/generated/fin_domain.h, FIN_DOMAIN_ADC_*). */
#define FIN_SENSOR_CHANNELS FIN_DOMAIN_ADC_CHANNELS

typedef struct {
    fin_sensor_params_t p;
    double gain[FIN_SENSOR_CHANNELS];     /* true board gain relative to nominal (1 +/- board_gain_error) */
    double offset[FIN_SENSOR_CHANNELS];   /* true offset in counts */
    double xtalk[3][3];                   /* load-cell cross-talk matrix (identity + small terms) */
    double pot_out[2];                    /* backlash output angles (deg) */
    double mount_pos[3], mount_vel[3];    /* load-cell mount oscillator state (N, N/s) */
    double drift[3];                      /* load-cell zero drift (N) */
} fin_sensors_t;

/* Inputs the sensors see (true values). */
typedef struct {
    double stroke_deg, pitch_deg;
    double force[3];                      /* thrust, lift, side (N) */
    double i_supply[2];                   /* stroke, pitch bridge currents (A) */
    double duty[2];                       /* |v_motor| / v_supply, for the PWM ripple */
    double supply_v;
} fin_sensor_in_t;

fin_status_t fin_sensors_init(fin_sensors_t *s, const fin_sensor_params_t *p, fin_rng_t *board_rng);
/* Advances the mount resonance, drift and backlash by dt. */
fin_status_t fin_sensors_step(fin_sensors_t *s, const fin_sensor_in_t *in, double dt, fin_rng_t *rng);
/* Samples all channels (noise drawn from rng) into raw counts, FIN_DOMAIN_ADC_* order (= FIN_ADC_*, fin_plant.h). */
fin_status_t fin_sensors_sample(fin_sensors_t *s, const fin_sensor_in_t *in, fin_rng_t *rng,
                                uint16_t out[FIN_SENSOR_CHANNELS]);

#endif /* FIN_SENSORS_H */
