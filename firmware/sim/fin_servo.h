/* DC gearmotor servo axis: armature with back-EMF, gearbox efficiency, Coulomb+viscous friction, H-bridge supply current. */
#ifndef FIN_SERVO_H
#define FIN_SERVO_H

#include "fin_status.h"

typedef struct {
    double km, r_ohm, eff, j;      /* output-referred torque/back-EMF constant, resistance, gear efficiency, inertia */
    double tau_coulomb, b_visc;    /* friction at the output (from the no-load current) */
    double angle, rate, acc;       /* rad, rad/s, rad/s^2 */
    double v_cmd;                  /* commanded (clipped) motor voltage */
    double i_motor, i_supply;      /* armature current; current drawn into the H-bridge */
    double i_limit;                /* the driver's current regulation: |armature current| <= i_limit (0: none) */
    int supply_sinks;              /* 1: regenerated current flows back into the supply (i_supply < 0); 0: the
                                      bench supply cannot sink it, the bridge brakes it away (i_supply >= 0) */
} fin_servo_t;

/* inl_a at wnl_rad_s defines the friction; coulomb_frac of it is Coulomb, the rest viscous. */
fin_status_t fin_servo_init(fin_servo_t *s, double km, double r_ohm, double eff, double j, double inl_a,
                            double wnl_rad_s, double coulomb_frac);
/* Advances by dt with load torque tau_load (N m, + = driving +angle) and supply voltage v_supply. */
fin_status_t fin_servo_step(fin_servo_t *s, double tau_load, double v_supply, double dt);

#endif /* FIN_SERVO_H */
