/* DC gearmotor servo axis integrated semi-implicitly (back-EMF and viscous friction implicit). */
#include "fin_servo.h"

#include <math.h>

#define FRICTION_EPS_RAD_S 0.1

fin_status_t fin_servo_init(fin_servo_t *s, double km, double r_ohm, double eff, double j, double inl_a,
                            double wnl_rad_s, double coulomb_frac)
{
    if (s == 0 || !(km > 0.0) || !(r_ohm > 0.0) || !(eff > 0.0) || !(j > 0.0) || !(wnl_rad_s > 0.0))
        return FIN_ERR_ARG;
    *s = (fin_servo_t){0};
    s->km = km;
    s->r_ohm = r_ohm;
    s->eff = eff;
    s->j = j;
    s->supply_sinks = 1;
    double tau_nl = eff * km * inl_a;
    s->tau_coulomb = coulomb_frac * tau_nl;
    s->b_visc = (1.0 - coulomb_frac) * tau_nl / wnl_rad_s;
    return FIN_OK;
}

fin_status_t fin_servo_step(fin_servo_t *s, double tau_load, double v_supply, double dt)
{
    if (s == 0 || !(dt > 0.0) || !(v_supply > 0.0)) return FIN_ERR_ARG;
    double v = s->v_cmd > v_supply ? v_supply : (s->v_cmd < -v_supply ? -v_supply : s->v_cmd);
    if (s->i_limit > 0.0) { /* current regulation (chopping): the bridge lowers its mean voltage to hold the limit */
        double emf = s->km * s->rate, lo = emf - s->r_ohm * s->i_limit, hi = emf + s->r_ohm * s->i_limit;
        v = v < lo ? lo : (v > hi ? hi : v);
    }
    double gain = s->eff * s->km / s->r_ohm;
    double damp = gain * s->km + s->b_visc;
    double w0 = s->rate;
    double drive = gain * v - s->tau_coulomb * tanh(w0 / FRICTION_EPS_RAD_S) + tau_load;
    double w = (w0 + dt * drive / s->j) / (1.0 + dt * damp / s->j);
    s->acc = (w - w0) / dt;
    s->rate = w;
    s->angle += dt * w;
    s->i_motor = (v - s->km * w) / s->r_ohm;
    s->i_supply = (v / v_supply) * s->i_motor; /* ideal H-bridge: duty x armature current (negative = regeneration) */
    if (!s->supply_sinks && s->i_supply < 0.0) s->i_supply = 0.0; /* regeneration braked in the bridge, not returned */
    return FIN_OK;
}
