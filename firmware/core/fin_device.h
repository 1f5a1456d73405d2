/* The fin controller: state machine, command handling, control loop, sampling, watchdog and safety, on a port. */
#ifndef FIN_DEVICE_H
#define FIN_DEVICE_H

#include <stdbool.h>
#include <stdint.h>

#include "fin_control.h"
#include "fin_frame.h"
#include "fin_gait.h"
#include "fin_limits.h"
#include "fin_messages.h"
#include "fin_sampler.h"
#include "fin_status.h"
#include "fin_tare.h"
#include "fin_tx.h"
#include "fin_watchdog.h"
#include "port.h"

#define FIN_DEVICE_DEFAULT_CONTROL_HZ 1000u
#define FIN_DEVICE_SAMPLES_RESERVE 512u  /* TX bytes kept free for control frames when queueing SAMPLES */

typedef struct {
    uint16_t control_rate_hz;    /* fixed control rate (default 1000) */
    uint16_t sample_rate_hz;     /* default 1000 */
    uint8_t block_samples;       /* default 40 */
    uint16_t channels;           /* FIN_CHANNEL_* bits, default all */
    uint16_t watchdog_ms;        /* default 250 */
    float overcurrent_a;         /* either actuator above this ... */
    uint16_t overcurrent_ms;     /* ... for this long -> FAULT OVERCURRENT */
    fin_calib_t calib;           /* ADC counts -> deg / A */
    fin_pid_config_t pid_stroke; /* dt_s is replaced by the control period */
    fin_pid_config_t pid_pitch;
    char build_id[24 + 1];
    char device_id[16 + 1];
} fin_device_config_t;

/* A snapshot for the port (the host build uses it to pace the simulation and compute SIM_TRUTH). */
typedef struct {
    uint8_t state;               /* fin_state_t */
    uint16_t fault_flags;
    bool session;                /* a HELLO was accepted: SAMPLES stream, the watchdog counts */
    bool gait_active;            /* RUNNING or STOPPING */
    uint16_t cycle;              /* gait cycle of the last control step */
    uint32_t blocks_sent;        /* SAMPLES blocks queued */
    uint32_t heartbeats;         /* HEARTBEATs received */
    uint32_t samples_dropped;
    uint64_t next_due_us;        /* when fin_device_poll next has work (control step or sample) */
    uint64_t block_period_us;    /* simulated time one full SAMPLES block spans */
    uint64_t watchdog_us;        /* heartbeat timeout */
} fin_device_info_t;

typedef struct {
    fin_device_config_t cfg;
    fin_port_t port;
    uint8_t state;
    uint16_t fault_flags;
    bool session;
    fin_frame_decoder_t rx;
    fin_tx_t tx;
    fin_sampler_t sampler;
    fin_watchdog_t watchdog;
    fin_tare_t tare;
    fin_overcurrent_t overcurrent;
    fin_control_t control;
    fin_gait_t gait;
    fin_gait_params_t gait_params;
    fin_gait_setpoint_t sp;
    uint64_t now_us;             /* time of the current poll */
    uint64_t next_control_us;
    uint32_t control_period_us;
    uint32_t heartbeats;
    uint16_t adc[FIN_PORT_ADC_CHANNELS];
    uint64_t adc_time_us;        /* when adc[] was read (UINT64_MAX: never) */
} fin_device_t;

fin_status_t fin_device_config_default(fin_device_config_t *cfg);
/* The port is copied; all its functions must be set. Actuators are switched off. */
fin_status_t fin_device_init(fin_device_t *d, const fin_device_config_t *cfg, const fin_port_t *port);
/* Does everything due at the port's current time: input bytes, control step, sample, output bytes. */
fin_status_t fin_device_poll(fin_device_t *d);
fin_status_t fin_device_get_info(const fin_device_t *d, fin_device_info_t *info);
/* Queues an extra message with the device's sequence numbers (the host build sends SIM_TRUTH this way). */
fin_status_t fin_device_send(fin_device_t *d, const fin_msg_t *msg);

/* Internal, shared by fin_device.c and fin_device_cmd.c. */
/* decoded: FIN_OK, or FIN_ERR_TYPE / FIN_ERR_LENGTH for an intact frame of unknown type / wrong size (NACKed). */
fin_status_t fin_device_handle(fin_device_t *d, const fin_msg_t *msg, uint8_t seq, fin_status_t decoded);
fin_status_t fin_device_reply_status(fin_device_t *d);
fin_status_t fin_device_emit_event(fin_device_t *d, uint8_t kind, uint16_t cycle);
fin_status_t fin_device_enter_fault(fin_device_t *d, uint8_t state, uint16_t flag, uint8_t event_kind);
fin_status_t fin_device_actuators_off(fin_device_t *d);

#endif /* FIN_DEVICE_H */
