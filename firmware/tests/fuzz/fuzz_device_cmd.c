/* libFuzzer harness: arbitrary bytes into fin_device through a fake port; the core never crashes, never drives
 * outside its limits, and never moves an actuator in IDLE, ARMED, FAULT or ESTOP. */
#include <math.h>
#include <stddef.h>
#include <stdint.h>
#include <stdlib.h>
#include <string.h>

#include "fin_device.h"

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size);

typedef struct {
    uint64_t t_us;
    const uint8_t *in;
    size_t in_len, in_pos;
    float vs, vp;
} fuzz_port_t;

static uint64_t p_now(void *c) { return ((fuzz_port_t *)c)->t_us; }
static fin_status_t p_drive(void *c, float vs, float vp)
{
    fuzz_port_t *p = c;
    if (!isfinite(vs) || !isfinite(vp) || fabsf(vs) > 100.0f || fabsf(vp) > 100.0f) abort();
    p->vs = vs;
    p->vp = vp;
    return FIN_OK;
}
static fin_status_t p_adc(void *c, uint16_t out[FIN_PORT_ADC_CHANNELS])
{
    fuzz_port_t *p = c;
    for (int i = 0; i < FIN_PORT_ADC_CHANNELS; i++) out[i] = (uint16_t)(32768u + (p->t_us * 7u + (unsigned)i) % 97u);
    return FIN_OK;
}
static size_t p_read(void *c, uint8_t *b, size_t cap)
{
    fuzz_port_t *p = c;
    size_t n = p->in_len - p->in_pos;
    if (n > cap) n = cap;
    if (n > 61) n = 61; /* arrive in pieces, as a serial port delivers */
    memcpy(b, p->in + p->in_pos, n);
    p->in_pos += n;
    return n;
}
static size_t p_write(void *c, const uint8_t *b, size_t n)
{
    (void)c;
    (void)b;
    return n;
}

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size)
{
    static fin_device_t dev;
    fuzz_port_t p = {0, data, size, 0, 0.0f, 0.0f};
    fin_device_config_t cfg;
    if (fin_device_config_default(&cfg) != FIN_OK) abort();
    fin_port_t port = {&p, p_now, p_drive, p_adc, p_read, p_write};
    if (fin_device_init(&dev, &cfg, &port) != FIN_OK) abort();
    /* the seed corpus (frames from the shared vectors) reaches the session states; 4 s of device time at most */
    for (int step = 0; step < 4000 && (p.in_pos < p.in_len || step < 50); step++) {
        p.t_us += 1000;
        if (fin_device_poll(&dev) != FIN_OK) abort();
        bool moving_ok = dev.state == FIN_STATE_RUNNING || dev.state == FIN_STATE_STOPPING;
        if (!moving_ok && (p.vs != 0.0f || p.vp != 0.0f)) abort();
    }
    return 0;
}
