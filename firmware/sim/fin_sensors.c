/* Sensor board model: backlash, mount resonance, drift, cross-talk, noise and quantisation into raw ADC counts. */
#include "fin_sensors.h"

#include <math.h>

#define SEN_PI 3.14159265358979323846

/* The nominal scaling every channel's counts are drawn around (generated from domain/channels.toml); the board's
   true gain and offset deviate from it per seed. */
#define SEN_ZERO(ch) FIN_NOMINAL_##ch##_ZERO_COUNTS,
#define SEN_PER(ch) FIN_NOMINAL_##ch##_PER_COUNT,
static const double NOMINAL_ZERO[FIN_SENSOR_CHANNELS] = {FIN_DOMAIN_ADC_LIST(SEN_ZERO)};
static const double NOMINAL_PER[FIN_SENSOR_CHANNELS] = {FIN_DOMAIN_ADC_LIST(SEN_PER)};
#undef SEN_ZERO
#undef SEN_PER

static double clampd(double x, double lo, double hi)
{
    return x < lo ? lo : (x > hi ? hi : x);
}

fin_status_t fin_sensors_init(fin_sensors_t *s, const fin_sensor_params_t *p, fin_rng_t *board_rng)
{
    if (s == 0 || p == 0 || board_rng == 0) return FIN_ERR_ARG;
    if (!(p->mount_freq_hz > 0.0) || p->adc_bits < 8.0 || p->adc_bits > 24.0) return FIN_ERR_RANGE;
    *s = (fin_sensors_t){0};
    s->p = *p;
    for (int i = 0; i < FIN_SENSOR_CHANNELS; i++) {
        s->gain[i] = 1.0 + p->board_gain_error * clampd(fin_rng_normal(board_rng), -2.5, 2.5);
        s->offset[i] = p->board_offset_counts * clampd(fin_rng_normal(board_rng), -2.5, 2.5);
    }
    for (int a = 0; a < 3; a++)
        for (int b = 0; b < 3; b++)
            s->xtalk[a][b] = a == b ? 1.0 : p->load_crosstalk * (2.0 * fin_rng_uniform(board_rng) - 1.0);
    return FIN_OK;
}

/* Gear/pot backlash: the output follows the input only once the input leaves the dead band. */
static double backlash(double out, double in, double band)
{
    double h = 0.5 * band;
    if (in > out + h) return in - h;
    if (in < out - h) return in + h;
    return out;
}

fin_status_t fin_sensors_step(fin_sensors_t *s, const fin_sensor_in_t *in, double dt, fin_rng_t *rng)
{
    if (s == 0 || in == 0 || rng == 0 || !(dt > 0.0)) return FIN_ERR_ARG;
    const fin_sensor_params_t *p = &s->p;
    s->pot_out[0] = backlash(s->pot_out[0], in->stroke_deg, p->pot_backlash_deg);
    s->pot_out[1] = backlash(s->pot_out[1], in->pitch_deg, p->pot_backlash_deg);
    double wn = 2.0 * SEN_PI * p->mount_freq_hz, z = p->mount_zeta;
    double decay = p->load_drift_tau_s > 0.0 ? dt / p->load_drift_tau_s : 0.0;
    double kick = p->load_drift_n * sqrt(2.0 * decay);
    for (int a = 0; a < 3; a++) {
        /* semi-implicit second-order mount: x'' = wn^2 (F - x) - 2 z wn x' */
        double acc = wn * wn * (in->force[a] - s->mount_pos[a]);
        s->mount_vel[a] = (s->mount_vel[a] + dt * acc) / (1.0 + dt * 2.0 * z * wn);
        s->mount_pos[a] += dt * s->mount_vel[a];
        s->drift[a] += -decay * s->drift[a] + kick * fin_rng_normal(rng);
    }
    return FIN_OK;
}

/* The counts channel `ch` (FIN_DOMAIN_ADC_* order) reads for a true `value`: nominal scaling, then board errors. */
static uint16_t to_counts(const fin_sensors_t *s, int ch, double value)
{
    double full = ldexp(1.0, (int)s->p.adc_bits) - 1.0;
    double c = NOMINAL_ZERO[ch] + value / NOMINAL_PER[ch] * s->gain[ch] + s->offset[ch];
    return (uint16_t)clampd(floor(c + 0.5), 0.0, full);
}

fin_status_t fin_sensors_sample(fin_sensors_t *s, const fin_sensor_in_t *in, fin_rng_t *rng,
                                uint16_t out[FIN_SENSOR_CHANNELS])
{
    if (s == 0 || in == 0 || rng == 0 || out == 0) return FIN_ERR_ARG;
    const fin_sensor_params_t *p = &s->p;
    for (int k = 0; k < 2; k++) {
        double deg = s->pot_out[k] + p->pot_noise_deg * fin_rng_normal(rng);
        out[FIN_DOMAIN_ADC_STROKE_POT + k] = to_counts(s, FIN_DOMAIN_ADC_STROKE_POT + k, deg);
    }
    for (int a = 0; a < 3; a++) {
        double f = s->drift[a] + p->load_noise_n * fin_rng_normal(rng);
        for (int b = 0; b < 3; b++) f += s->xtalk[a][b] * s->mount_pos[b];
        out[FIN_DOMAIN_ADC_LOAD_X + a] = to_counts(s, FIN_DOMAIN_ADC_LOAD_X + a, f);
    }
    for (int k = 0; k < 2; k++) {
        double d = clampd(in->duty[k], 0.0, 1.0);
        double ripple = p->pwm_ripple_a * 4.0 * d * (1.0 - d) * (2.0 * fin_rng_uniform(rng) - 1.0);
        double i = in->i_supply[k] + ripple + p->current_noise_a * fin_rng_normal(rng);
        out[FIN_DOMAIN_ADC_STROKE_CURRENT + k] = to_counts(s, FIN_DOMAIN_ADC_STROKE_CURRENT + k, i);
    }
    double v = in->supply_v + p->supply_noise_v * fin_rng_normal(rng);
    out[FIN_DOMAIN_ADC_SUPPLY] = to_counts(s, FIN_DOMAIN_ADC_SUPPLY, v);
    return FIN_OK;
}
