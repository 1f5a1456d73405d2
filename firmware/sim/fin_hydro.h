/* Quasi-steady blade-element hydrodynamics of the fin (Sane & Dickinson 2002) with a passive chordwise hinge per strip. */
#ifndef FIN_HYDRO_H
#define FIN_HYDRO_H

#include "fin_params.h"

#define FIN_HYDRO_MAX_STRIPS 16
#define FIN_HYDRO_TAB 900 /* coefficient table steps over 0..90 deg */

typedef struct {
    int n;                              /* strips */
    double r[FIN_HYDRO_MAX_STRIPS];     /* strip radius (m) */
    double dr, chord, rho, k3d;
    double m_plate, m_added;            /* per strip (kg) */
    double hinge_i, hinge_k, hinge_c;   /* per strip: inertia about the spar, stiffness, damping */
    double hinge_limit;                 /* rad */
    double psi0;                        /* plate angle in the flow = theta + beta - psi0: pi/2 when the plate is
                                           broadside to the stroke at zero pitch (heave-pitch), 0 edgewise */
    int flexible;
    double beta[FIN_HYDRO_MAX_STRIPS];  /* hinge deflection (rad) */
    double beta_rate[FIN_HYDRO_MAX_STRIPS];
    double j_stroke_extra, j_pitch_extra; /* plate + implicit added inertia seen by the servos (stroke: nominal,
                                             added mass at sin^2 = 0.5; the plant uses fin_hydro_stroke_inertia) */
    double j_stroke_plate, j_stroke_added; /* sum m_plate r^2 and sum m_added r^2 over the strips */
    const fin_material_params_t *mp;
    double cl_tab[FIN_HYDRO_TAB + 2], cd_tab[FIN_HYDRO_TAB + 2]; /* coefficients over alpha 0..90 deg */
} fin_hydro_t;

typedef struct {
    double fx, fy;          /* along the thrust axis and along the stroke direction (summed per strip) */
    double lift, side;      /* vehicle-frame projections of the stroke-direction force */
    double tau_stroke;      /* hydrodynamic torque about the stroke axis (N m, + = +phi) */
    double tau_pitch;       /* torque on the pitch spar (N m, + = +theta) */
} fin_hydro_out_t;

typedef struct {
    double phi, phi_rate, phi_acc;     /* stroke angle (rad), rate, acceleration */
    double theta, theta_rate, theta_acc;
    double force_scale;                /* cycle-to-cycle multiplier */
} fin_hydro_in_t;

fin_status_t fin_hydro_init(fin_hydro_t *h, const fin_material_params_t *mp);
/* Forces at the present state, then advances the hinges by dt. */
fin_status_t fin_hydro_step(fin_hydro_t *h, const fin_hydro_in_t *in, double dt, fin_hydro_out_t *out);
/* Stroke inertia of the plate at the present plate angles: sum (m_plate + m_added sin^2 psi_i) r_i^2, since the
 * added mass only resists the plate-normal acceleration (psi_i = theta + beta_i; beta = 0 for the rigid fin). */
double fin_hydro_stroke_inertia(const fin_hydro_t *h, double theta);
/* Undamped natural frequency (Hz) of one strip's hinge in water, sqrt(k / I_h) / 2 pi (I_h with the added mass);
 * 0 for the rigid fin. */
double fin_hydro_hinge_natural_hz(const fin_hydro_t *h);
/* Sane & Dickinson translational coefficients at angle of attack alpha (rad, 0..pi/2). */
void fin_hydro_coeffs(double alpha, double *cl, double *cd);

#endif /* FIN_HYDRO_H */
