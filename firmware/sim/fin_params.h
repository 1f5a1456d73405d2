/* Plant parameter sets (material + servos, sensor board) as X-macro key lists, and the flat-TOML loader. */
#ifndef FIN_PARAMS_H
#define FIN_PARAMS_H

#include <stddef.h>
#include "fin_status.h"

/* Material / fin / servo keys of materials/<name>.toml (every key required; meanings in README.md). */
#define FIN_MATERIAL_KEYS(X) \
    X(youngs_modulus_pa) X(hinge_enabled) X(hinge_g_m3) X(hinge_damping_ratio) X(hinge_limit_deg) \
    X(hinge_cp_frac) X(camber_gain) X(camber_peak_deg) X(broadside_at_zero_pitch) \
    X(n_strips) X(r_root_m) X(r_tip_m) X(chord_m) X(plate_thickness_m) X(plate_density) \
    X(water_density) X(k3d) X(c_rot_normal) X(c_rot_reversed) X(added_mass_coeff) \
    X(cycle_variability) X(low_speed_jitter_n) X(low_speed_ref_m_s) \
    X(supply_v) X(source_r_ohm) X(quiescent_a) X(supply_sinks_current) \
    X(stroke_km) X(stroke_r_ohm) X(stroke_eff) X(stroke_j) X(stroke_arm_j) X(stroke_inl_a) X(stroke_wnl_rad_s) \
    X(stroke_coulomb_frac) X(stroke_i_limit_a) X(stroke_kp) X(stroke_ki) X(stroke_kd) X(stroke_kff) \
    X(pitch_km) X(pitch_r_ohm) X(pitch_eff) X(pitch_j) X(pitch_inl_a) X(pitch_wnl_rad_s) \
    X(pitch_coulomb_frac) X(pitch_i_limit_a) X(pitch_kp) X(pitch_ki) X(pitch_kd) X(pitch_kff)

/* Sensor board keys of sensors.toml: per-board error and the noise model (the nominal ADC scaling is FIN_NOMINAL_*
   of core/generated/fin_domain.h, from domain/channels.toml). */
#define FIN_SENSOR_KEYS(X) \
    X(adc_bits) X(board_gain_error) X(board_offset_counts) \
    X(pot_noise_deg) X(pot_backlash_deg) X(load_noise_n) X(load_crosstalk) X(mount_freq_hz) X(mount_zeta) \
    X(load_drift_n) X(load_drift_tau_s) X(current_noise_a) X(pwm_ripple_a) X(supply_noise_v)

#define FIN_PARAM_FIELD(k) double k;
typedef struct { FIN_MATERIAL_KEYS(FIN_PARAM_FIELD) } fin_material_params_t;
typedef struct { FIN_SENSOR_KEYS(FIN_PARAM_FIELD) } fin_sensor_params_t;
#undef FIN_PARAM_FIELD

typedef struct {
    char name[64];               /* file stem, e.g. "pdms-1-10" */
    fin_material_params_t m;
    fin_sensor_params_t s;
} fin_material_t;

typedef struct {
    const char *key;
    size_t offset;
} fin_param_key_t;

/* Reads flat `key = number  # comment` lines into the doubles at base+offset; every key must appear once.
 * On error prints one line "fin-sim: FILE:LINE: ..." to stderr and returns FIN_ERR_ARG (I/O: FIN_ERR_IO). */
fin_status_t fin_params_load(const char *path, const fin_param_key_t *keys, size_t n_keys, void *base);
fin_status_t fin_params_load_sensors(const char *path, fin_sensor_params_t *out);
fin_status_t fin_params_load_material(const char *path, fin_material_params_t *out);
/* Overrides one material key by name (for calibration sweeps); FIN_ERR_ARG names an unknown key on stderr. */
fin_status_t fin_params_set_material(fin_material_params_t *m, const char *key, double value);

#endif /* FIN_PARAMS_H */
