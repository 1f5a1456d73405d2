/* Simulated calibration fixture (host build and PIL image): holds the fin at reference angles with the motors off, or hangs a
 * static reference load on the load cell; two hooks around the plant (its step and its ADC read) apply it. */
#ifndef FIN_FIXTURE_H
#define FIN_FIXTURE_H

#include <stdbool.h>
#include <stdint.h>

#include "fin_plant.h"
#include "fin_status.h"

typedef enum { FIN_FIXTURE_POSE = 0, FIN_FIXTURE_MASS = 1, FIN_FIXTURE_RELEASE = 2 } fin_fixture_op_t;

typedef struct {
    bool pose;                   /* the fin is clamped at stroke_deg / pitch_deg */
    bool motors_off;             /* bridges unpowered: no drive voltage and no quiescent current */
    double stroke_deg, pitch_deg;
    double force_n[3];           /* static external load on the load cell: thrust (x), lift (y), side (z) axes */
    double quiescent_a;          /* the plant's own bridge quiescent current, given back on release */
} fin_fixture_t;

/* Nothing applied; remembers the plant's quiescent current. */
fin_status_t fin_fixture_init(fin_fixture_t *f, const fin_plant_t *p);
/* POSE (motors always off: the fixture, not the servos, holds the fin), MASS (load replaces the previous one; the
   fin stays as it is, motors off if asked) or RELEASE (back to normal). FIN_ERR_RANGE for a non-finite or
   out-of-range value (angles +/-90 deg, forces +/-10 N) or an unknown op; nothing is changed then. */
fin_status_t fin_fixture_apply(fin_fixture_t *f, fin_plant_t *p, uint8_t op, double stroke_deg, double pitch_deg,
                               const double force_n[3], bool motors_off);
/* Hook 1, instead of fin_plant_step: with the motors off no drive reaches the servos; a posed fin stays clamped
   (still, so without the plant's low-speed flow jitter on the load cell). */
fin_status_t fin_fixture_step(const fin_fixture_t *f, fin_plant_t *p, double dt_s);
/* Hook 2, instead of fin_plant_read_adc: the static load acts on the load cell as a settled force (through its
   cross-talk, gain and offset like any force on the mount). */
fin_status_t fin_fixture_read_adc(const fin_fixture_t *f, fin_plant_t *p, uint16_t out[FIN_ADC_CHANNELS]);

#endif /* FIN_FIXTURE_H */
