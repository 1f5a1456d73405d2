/* Simulated fin plant (host build and PIL image): blade-element fin, two DC gearmotor servos and the sensor board. */
#ifndef FIN_PLANT_H
#define FIN_PLANT_H

#include <stdint.h>
#include "fin_status.h"
#include "fin_params.h"
#include "fin_hydro.h"
#include "fin_servo.h"
#include "fin_sensors.h"
#include "fin_rng.h"

/* ADC channels in the port's order (FIN_PORT_ADC_*, port/port.h) and the domain's; sim/fin_adc_check.c checks both. */
enum {
    FIN_ADC_STROKE_POT,
    FIN_ADC_PITCH_POT,
    FIN_ADC_LOAD_X,
    FIN_ADC_LOAD_Y,
    FIN_ADC_LOAD_Z,
    FIN_ADC_STROKE_CURRENT,
    FIN_ADC_PITCH_CURRENT,
    FIN_ADC_SUPPLY,
    FIN_ADC_CHANNELS
};

typedef struct {
    double stroke_deg, pitch_deg;           /* true output-shaft angles */
    double stroke_rate_rad_s, pitch_rate_rad_s;
    double thrust_n, lift_n, side_n;        /* true forces on the fin (before the mount and load cell) */
    double stroke_current_a, pitch_current_a; /* true current into each H-bridge (quiescent included) */
    double stroke_motor_a, pitch_motor_a;   /* armature currents */
    double supply_v;                        /* supply at the bridges */
    double power_w;                         /* supply_v * (stroke_current_a + pitch_current_a), paper Eq. 2 */
    double time_s;
} fin_plant_truth_t;

typedef struct {
    fin_material_t m;
    fin_hydro_t hydro;
    fin_servo_t servo[2];       /* 0 stroke, 1 pitch */
    fin_sensors_t sensors;
    fin_rng_t rng;              /* process and measurement noise */
    double supply_v;
    double force_scale;         /* cycle-to-cycle hydrodynamic variability */
    double jitter[2];           /* low-speed force jitter (thrust, lift), N */
    double tip_speed_filt;      /* low-passed |tip speed| (m/s) */
    double forces[3];           /* true thrust, lift, side */
    double time_s;
    double prev_phi;
} fin_plant_t;

/* Reads materials/NAME.toml and the sensors.toml one folder up; unknown or missing key -> error naming it. */
fin_status_t fin_plant_load_material(const char *path, fin_material_t *out);
fin_status_t fin_plant_init(fin_plant_t *p, const fin_material_t *m, uint64_t seed);
/* Re-seeds only the process/measurement noise stream (the board's gains stay those of the init seed). */
fin_status_t fin_plant_seed_noise(fin_plant_t *p, uint64_t stream);
/* Commanded motor voltages, clipped to the supply. */
fin_status_t fin_plant_set_drive(fin_plant_t *p, float v_stroke, float v_pitch);
/* Advances the physics by dt_s (sub-steps of at most 1 ms inside). */
fin_status_t fin_plant_step(fin_plant_t *p, double dt_s);
fin_status_t fin_plant_read_adc(fin_plant_t *p, uint16_t out[FIN_ADC_CHANNELS]);
fin_status_t fin_plant_truth(const fin_plant_t *p, fin_plant_truth_t *t);

#endif /* FIN_PLANT_H */
