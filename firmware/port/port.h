/* The only seam between the portable core and hardware: clock, actuator outputs, ADC inputs and serial bytes. */
#ifndef FIN_PORT_H
#define FIN_PORT_H

#include <stddef.h>
#include <stdint.h>

#include "fin_status.h"

/* Raw 16-bit ADC channels, in this order (the simulated plant uses the same order, FIN_ADC_* in sim/fin_plant.h). */
enum {
    FIN_PORT_ADC_STROKE_POT = 0,
    FIN_PORT_ADC_PITCH_POT,
    FIN_PORT_ADC_LOAD_X,
    FIN_PORT_ADC_LOAD_Y,
    FIN_PORT_ADC_LOAD_Z,
    FIN_PORT_ADC_STROKE_CURRENT,
    FIN_PORT_ADC_PITCH_CURRENT,
    FIN_PORT_ADC_SUPPLY,
    FIN_PORT_ADC_CHANNELS
};

/* Actuators driven by the core. */
enum { FIN_PORT_ACT_STROKE = 0, FIN_PORT_ACT_PITCH = 1, FIN_PORT_ACTUATORS = 2 };

/* A port: function pointers plus an opaque context. The core calls nothing else that touches hardware.
 * Every function must return quickly (non-blocking); the core never waits on a port.
 * CAN (later issue): a port may add can_read / can_write beside the serial pair; the core will see it
 * as a second byte or frame link, so nothing here changes for serial-only ports. */
typedef struct {
    void *ctx;
    /* Monotonic time in microseconds since boot (from the port: SysTick on the MCU, simulated time on the host). */
    uint64_t (*now_us)(void *ctx);
    /* Motor voltage command per actuator, volts, signed; the port converts to PWM duty and clips to its supply.
     * (0, 0) means actuators off (bridge disabled or coasting). */
    fin_status_t (*set_drive)(void *ctx, float v_stroke, float v_pitch);
    /* All raw ADC channels, sampled now (FIN_PORT_ADC_* order). */
    fin_status_t (*read_adc)(void *ctx, uint16_t out[FIN_PORT_ADC_CHANNELS]);
    /* Serial link: non-blocking. read returns up to cap bytes received (0 if none);
     * write accepts up to len bytes and returns how many it took (0 if its buffer is full). */
    size_t (*serial_read)(void *ctx, uint8_t *buf, size_t cap);
    size_t (*serial_write)(void *ctx, const uint8_t *buf, size_t len);
} fin_port_t;

#endif /* FIN_PORT_H */
