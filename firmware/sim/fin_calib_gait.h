/* Runs one commanded gait through fin_gait + fin_control + the plant and reduces it to cycle averages (calibration). */
#ifndef FIN_CALIB_GAIT_H
#define FIN_CALIB_GAIT_H

#include "fin_device.h"
#include "fin_gait.h"
#include "fin_plant.h"

typedef struct {
    double stroke_amp_true_deg, pitch_amp_true_deg; /* half peak-to-peak over the analysis window */
    double stroke_amp_pot_deg, pitch_amp_pot_deg;   /* same from the pot ADC, nominal scaling */
    double thrust_n, lift_n, side_n, power_w;       /* true means over the analysis window */
    double stroke_power_w, pitch_power_w;           /* the two axes' shares of power_w (supply_v x bridge current) */
    double thrust_std_n, power_std_w;               /* cycle-to-cycle std (sample, over the window's cycles) */
    double thrust_adc_n, power_adc_w;               /* from the ADC, nominal scaling, load cell tared at rest */
    double stroke_i_peak_a, pitch_i_peak_a;         /* peak |bridge current| */
    double stroke_rate_peak, pitch_rate_peak;       /* peak |rate| rad/s */
    double fom;                                     /* eta = T v / P, v from the pot-measured stroke amplitude */
} fin_calib_result_t;

typedef struct {
    uint16_t cycles;       /* steady cycles commanded (paper: 10) */
    uint16_t first, last;  /* analysis window, 1-based inclusive (paper: middle five = 3..7) */
    double dt_s;           /* plant step: the configuration's control period (1 ms at 1 kHz) */
    double tare_s;         /* rest period before the gait, used to tare the load cell */
} fin_calib_opts_t;

/* The control period of `cfg` in microseconds, as fin_device_init computes it (0 for a NULL or zero rate). */
uint32_t fin_calib_control_period_us(const fin_device_config_t *cfg);
/* One gait controlled as the device controls it: `cfg` is the device configuration fin-sim gives the core
   (host_config_device: PID gains and derivative filter, nominal pot scaling). FIN_ERR_ARG when dt_s is not the
   configuration's control period. */
fin_status_t fin_calib_run_gait(fin_plant_t *plant, const fin_device_config_t *cfg, const fin_gait_params_t *g,
                                const fin_calib_opts_t *o, fin_calib_result_t *res);

#endif /* FIN_CALIB_GAIT_H */
