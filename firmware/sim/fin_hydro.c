/* Blade-element hydrodynamics: per strip translational lift/drag, rotational force, passive hinge (implicit spring). */
#include "fin_hydro.h"

#include <math.h>

#define HYD_PI 3.14159265358979323846
#define DEG (HYD_PI / 180.0)

static double sgn(double x)
{
    return x > 0.0 ? 1.0 : (x < 0.0 ? -1.0 : 0.0);
}

void fin_hydro_coeffs(double alpha, double *cl, double *cd)
{
    double a = alpha / DEG;
    *cl = 0.225 + 1.58 * sin((2.13 * a - 7.2) * DEG);
    *cd = 1.92 - 1.55 * cos((2.04 * a - 9.82) * DEG);
}

fin_status_t fin_hydro_init(fin_hydro_t *h, const fin_material_params_t *mp)
{
    if (h == 0 || mp == 0) return FIN_ERR_ARG;
    int n = (int)mp->n_strips;
    if (n < 1 || n > FIN_HYDRO_MAX_STRIPS || !(mp->r_tip_m > mp->r_root_m) || !(mp->chord_m > 0.0)) return FIN_ERR_RANGE;
    *h = (fin_hydro_t){0};
    h->mp = mp;
    h->n = n;
    h->dr = (mp->r_tip_m - mp->r_root_m) / (double)n;
    h->chord = mp->chord_m;
    h->rho = mp->water_density;
    h->k3d = mp->k3d;
    h->m_plate = mp->plate_thickness_m * mp->plate_density * h->chord * h->dr;
    h->m_added = mp->added_mass_coeff * h->rho * HYD_PI * h->chord * h->chord / 4.0 * h->dr;
    h->hinge_i = (h->m_plate / 3.0 + h->m_added * 9.0 / 32.0) * h->chord * h->chord;
    h->flexible = mp->hinge_enabled > 0.5;
    h->hinge_k = mp->youngs_modulus_pa * mp->hinge_g_m3 * h->dr / h->chord;
    h->hinge_c = 2.0 * mp->hinge_damping_ratio * sqrt(h->hinge_k * h->hinge_i);
    h->hinge_limit = mp->hinge_limit_deg * DEG;
    h->psi0 = mp->broadside_at_zero_pitch > 0.5 ? HYD_PI / 2.0 : 0.0;
    for (int k = 0; k <= FIN_HYDRO_TAB + 1; k++)
        fin_hydro_coeffs((double)k * (HYD_PI / 2.0) / FIN_HYDRO_TAB, &h->cl_tab[k], &h->cd_tab[k]);
    for (int i = 0; i < n; i++) {
        h->r[i] = mp->r_root_m + ((double)i + 0.5) * h->dr;
        h->j_stroke_extra += (h->m_plate + 0.5 * h->m_added) * h->r[i] * h->r[i];
        h->j_stroke_plate += h->m_plate * h->r[i] * h->r[i];
        h->j_stroke_added += h->m_added * h->r[i] * h->r[i];
        h->j_pitch_extra += h->hinge_i;
    }
    return FIN_OK;
}

double fin_hydro_stroke_inertia(const fin_hydro_t *h, double theta)
{
    theta -= h->psi0;
    if (!h->flexible) {
        double s = sin(theta);
        return h->j_stroke_plate + h->j_stroke_added * s * s;
    }
    double j = h->j_stroke_plate;
    for (int i = 0; i < h->n; i++) {
        double s = sin(theta + h->beta[i]);
        j += h->m_added * h->r[i] * h->r[i] * s * s;
    }
    return j;
}

double fin_hydro_hinge_natural_hz(const fin_hydro_t *h)
{
    if (h == 0 || !h->flexible || !(h->hinge_i > 0.0)) return 0.0;
    return sqrt(h->hinge_k / h->hinge_i) / (2.0 * HYD_PI);
}

/* Camber factor: rises to 1 at the peak deflection, 0 at twice it, negative beyond (floored at -1). */
static double camber(const fin_material_params_t *mp, double beta)
{
    double x = fabs(beta) / (mp->camber_peak_deg * DEG);
    double f = x * (2.0 - x);
    return f < -1.0 ? -1.0 : f;
}

typedef struct {
    double fx, fy, m_spar; /* force components and moment about the spar */
} strip_force_t;

typedef struct {
    double s, c, alpha; /* sin, cos of the plate angle, geometric angle of attack */
} plate_angle_t;

static plate_angle_t plate_angle(double psi)
{
    plate_angle_t a = {sin(psi), cos(psi), 0.0};
    a.alpha = atan2(fabs(a.s), fabs(a.c));
    return a;
}

static strip_force_t strip_force(const fin_hydro_t *h, double u, plate_angle_t pa, double psi_rate, double beta)
{
    const fin_material_params_t *mp = h->mp;
    strip_force_t f = {0.0, 0.0, 0.0};
    double s = pa.s, c = pa.c, alpha = pa.alpha;
    double speed = fabs(u);
    if (speed < 1e-9) return f;
    double alpha_rate = sgn(s * c) * psi_rate;
    double x = alpha * (FIN_HYDRO_TAB / (HYD_PI / 2.0));
    int k = (int)x;
    if (k > FIN_HYDRO_TAB) k = FIN_HYDRO_TAB;
    double w = x - (double)k;
    double cl = h->cl_tab[k] + w * (h->cl_tab[k + 1] - h->cl_tab[k]);
    double cd = h->cd_tab[k] + w * (h->cd_tab[k + 1] - h->cd_tab[k]);
    if (h->flexible) cl *= 1.0 + mp->camber_gain * camber(mp, beta);
    double q = 0.5 * h->rho * u * u * h->chord * h->dr * h->k3d;
    int spar_leads = u * c > 0.0;
    double un_sign = sgn(u * s);
    /* translational: lift along x (perpendicular to the stroke velocity), drag against it */
    f.fx = -sgn(u * s * c) * q * cl;
    f.fy = -sgn(u) * q * cd;
    /* rotational (Sane & Dickinson): along the plate normal, with the translational normal force when alpha grows */
    double crot = spar_leads ? mp->c_rot_normal : mp->c_rot_reversed;
    double frot = crot * h->rho * h->chord * h->chord * speed * alpha_rate * h->dr;
    f.fx += -un_sign * frot * c;
    f.fy += -un_sign * frot * s;
    /* centre of pressure: 0.25 c at alpha 0 to 0.5 c at 90 deg, measured from the leading edge in the flow */
    double cp = mp->hinge_cp_frac * (0.25 + 0.25 * alpha / (HYD_PI / 2.0)) / 0.375;
    if (cp > 1.0) cp = 1.0;
    double x_cp = (spar_leads ? cp : 1.0 - cp) * h->chord;
    double fn = f.fx * c + f.fy * s;
    f.m_spar = x_cp * fn;
    return f;
}

/* Semi-implicit hinge step: spring, damping and soft limit treated implicitly. */
static void hinge_step(fin_hydro_t *h, int i, double moment, double theta_acc, double dt)
{
    double b = h->beta[i], k = h->hinge_k, k0 = 0.0;
    if (fabs(b) > h->hinge_limit) {
        k += 20.0 * h->hinge_k;
        k0 = 20.0 * h->hinge_k * h->hinge_limit * sgn(b);
    }
    double acc_free = (moment + k0) / h->hinge_i - theta_acc;
    double w = (h->beta_rate[i] + dt * (acc_free - k * b / h->hinge_i)) /
               (1.0 + dt * h->hinge_c / h->hinge_i + dt * dt * k / h->hinge_i);
    h->beta_rate[i] = w;
    h->beta[i] = b + dt * w;
}

static void finish(const fin_hydro_t *h, const fin_hydro_in_t *in, fin_hydro_out_t *out);

/* Rigid plate: every strip has the same angle, forces scale with r^2 (translational) and r (rotational). */
static fin_status_t rigid_step(const fin_hydro_t *h, const fin_hydro_in_t *in, fin_hydro_out_t *out)
{
    plate_angle_t pa = plate_angle(in->theta - h->psi0);
    for (int i = 0; i < h->n; i++) {
        double r = h->r[i];
        strip_force_t f = strip_force(h, r * in->phi_rate, pa, in->theta_rate, 0.0);
        out->fx += f.fx * in->force_scale;
        out->fy += f.fy * in->force_scale;
        out->tau_stroke += r * f.fy * in->force_scale;
        out->tau_pitch += f.m_spar * in->force_scale;
    }
    finish(h, in, out);
    return FIN_OK;
}

fin_status_t fin_hydro_step(fin_hydro_t *h, const fin_hydro_in_t *in, double dt, fin_hydro_out_t *out)
{
    if (h == 0 || in == 0 || out == 0 || !(dt > 0.0)) return FIN_ERR_ARG;
    *out = (fin_hydro_out_t){0};
    if (!h->flexible) return rigid_step(h, in, out);
    for (int i = 0; i < h->n; i++) {
        double r = h->r[i], u = r * in->phi_rate;
        double beta = h->beta[i], beta_rate = h->beta_rate[i];
        double psi = in->theta + beta - h->psi0;
        plate_angle_t pa = plate_angle(psi);
        strip_force_t f = strip_force(h, u, pa, in->theta_rate + beta_rate, beta);
        f.fx *= in->force_scale;
        f.fy *= in->force_scale;
        f.m_spar *= in->force_scale;
        out->fx += f.fx;
        out->fy += f.fy;
        out->tau_stroke += r * f.fy;
        double m_acc = -(h->m_plate + h->m_added) * 0.5 * h->chord * r * in->phi_acc * pa.s;
        out->tau_pitch += h->hinge_k * beta + h->hinge_c * beta_rate;
        hinge_step(h, i, f.m_spar + m_acc, in->theta_acc, dt);
    }
    finish(h, in, out);
    return FIN_OK;
}

static void finish(const fin_hydro_t *h, const fin_hydro_in_t *in, fin_hydro_out_t *out)
{
    out->fx = h->psi0 > 0.0 ? out->fx : -out->fx; /* x: the forward gaits of the table push towards +x (README: axes) */
    out->lift = out->fy * cos(in->phi);
    out->side = -out->fy * sin(in->phi);
}
