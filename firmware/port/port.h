/* The only seam between the portable core and hardware: clock, actuator outputs, ADC inputs and serial bytes. */
#ifndef FIN_PORT_H
#define FIN_PORT_H

#include <stddef.h>
#include <stdint.h>

#include "fin_status.h"

/* Raw 16-bit ADC channels, in this order: the protocol's sample fields (domain/channels.toml). The simulated plant's
   FIN_ADC_* (sim/fin_plant.h) must match, checked at compile time in sim/fin_adc_check.c. */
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
 * CAN: see fin_port_can_t below; it is a second, optional seam, so nothing here changes for serial-only ports. */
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

/* CAN (optional, beside the serial pair): a port with a CAN controller fills a fin_port_can_t, and the core's
 * fin_can_link (core/fin_can.h) turns it into serial_read / serial_write for the device, so serial-only ports and
 * the functions above are unchanged. Frames are 29-bit extended data frames of up to 64 bytes. */
#define FIN_PORT_CAN_MAX_DATA 64u
#define FIN_PORT_CAN_FD 0x01u       /* flags: a CAN FD frame (with bit-rate switch where the controller can) */

typedef struct {
    uint32_t id;                    /* 29-bit identifier */
    uint8_t len;                    /* data bytes: 0..8 classic, a valid FD length up to 64 */
    uint8_t flags;                  /* FIN_PORT_CAN_* */
    uint8_t data[FIN_PORT_CAN_MAX_DATA];
} fin_port_can_frame_t;

typedef struct {
    void *ctx;
    /* The same clock as fin_port_t.now_us (reassembly timeouts count it). */
    uint64_t (*now_us)(void *ctx);
    /* Non-blocking: FIN_OK and one received frame in *out, or FIN_PENDING when none is waiting. */
    fin_status_t (*can_read)(void *ctx, fin_port_can_frame_t *out);
    /* Non-blocking: FIN_OK queued for transmission, FIN_ERR_NOSPACE when the mailboxes are full (try later). */
    fin_status_t (*can_write)(void *ctx, const fin_port_can_frame_t *frame);
} fin_port_can_t;

#endif /* FIN_PORT_H */
