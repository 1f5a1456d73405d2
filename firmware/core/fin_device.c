/* The fin controller: initialisation, the poll loop (control step, sampling, safety) and outgoing messages. */
#include "fin_device.h"

#include <string.h>

fin_status_t fin_device_config_default(fin_device_config_t *cfg)
{
    if (cfg == NULL) return FIN_ERR_ARG;
    memset(cfg, 0, sizeof *cfg);
    cfg->control_rate_hz = FIN_DEVICE_DEFAULT_CONTROL_HZ;
    cfg->sample_rate_hz = FIN_SAMPLER_DEFAULT_RATE_HZ;
    cfg->block_samples = FIN_SAMPLER_DEFAULT_BLOCK;
    cfg->channels = FIN_SAMPLER_ALL_CHANNELS;
    cfg->watchdog_ms = FIN_WATCHDOG_DEFAULT_MS;
    cfg->overcurrent_a = 4.5f;
    cfg->overcurrent_ms = 100;
    fin_control_default_calib(&cfg->calib);
    const fin_pid_config_t pid = {40.0f, 0.0f, 0.8f, 0.0f, 0.001f, 0.002f, 4.98f, 4.98f};
    cfg->pid_stroke = pid;
    cfg->pid_pitch = pid;
    memcpy(cfg->build_id, "finbench-core-dev", sizeof "finbench-core-dev");
    memcpy(cfg->device_id, "fin-0", sizeof "fin-0");
    return FIN_OK;
}

fin_status_t fin_device_init(fin_device_t *d, const fin_device_config_t *cfg, const fin_port_t *port)
{
    if (d == NULL || cfg == NULL || port == NULL || port->now_us == NULL || port->set_drive == NULL ||
        port->read_adc == NULL || port->serial_read == NULL || port->serial_write == NULL)
        return FIN_ERR_ARG;
    if (cfg->control_rate_hz < 10 || cfg->control_rate_hz > 10000) return FIN_ERR_RANGE;
    memset(d, 0, sizeof *d);
    d->cfg = *cfg;
    d->cfg.build_id[sizeof d->cfg.build_id - 1] = '\0';
    d->cfg.device_id[sizeof d->cfg.device_id - 1] = '\0';
    d->port = *port;
    d->state = FIN_STATE_IDLE;
    d->control_period_us = 1000000u / cfg->control_rate_hz;
    d->cfg.pid_stroke.dt_s = (float)d->control_period_us * 1e-6f;
    d->cfg.pid_pitch.dt_s = d->cfg.pid_stroke.dt_s;
    d->now_us = port->now_us(port->ctx);
    d->next_control_us = d->now_us;
    d->adc_time_us = UINT64_MAX;
    uint16_t ticks = (uint16_t)((uint32_t)cfg->overcurrent_ms * 1000u / d->control_period_us);
    fin_status_t st = fin_frame_decoder_init(&d->rx);
    if (st == FIN_OK) st = fin_tx_init(&d->tx);
    if (st == FIN_OK) st = fin_sampler_init(&d->sampler, cfg->sample_rate_hz, cfg->block_samples, cfg->channels,
                                            d->now_us, 0);
    if (st == FIN_OK) st = fin_watchdog_init(&d->watchdog, cfg->watchdog_ms);
    if (st == FIN_OK) st = fin_limits_current_init(&d->overcurrent, cfg->overcurrent_a, ticks ? ticks : 1u);
    if (st == FIN_OK) st = fin_control_init(&d->control, &d->cfg.calib, &d->cfg.pid_stroke, &d->cfg.pid_pitch);
    if (st == FIN_OK) st = fin_device_actuators_off(d);
    return st;
}

fin_status_t fin_device_actuators_off(fin_device_t *d)
{
    return d->port.set_drive(d->port.ctx, 0.0f, 0.0f);
}

fin_status_t fin_device_send(fin_device_t *d, const fin_msg_t *msg)
{
    if (d == NULL || msg == NULL) return FIN_ERR_ARG;
    return fin_tx_send(&d->tx, msg, 0);
}

fin_status_t fin_device_reply_status(fin_device_t *d)
{
    fin_msg_t m = {.type = FIN_MSG_STATUS};
    m.as.status.state = d->state;
    m.as.status.fault_flags = d->fault_flags;
    m.as.status.device_time_us = d->now_us;
    m.as.status.samples_dropped = d->sampler.dropped;
    return fin_tx_send(&d->tx, &m, 0);
}

fin_status_t fin_device_emit_event(fin_device_t *d, uint8_t kind, uint16_t cycle)
{
    fin_msg_t m = {.type = FIN_MSG_EVENT};
    m.as.event.kind = kind;
    m.as.event.device_time_us = d->now_us;
    m.as.event.cycle = cycle;
    m.as.event.sample_index = d->sampler.next_index;
    return fin_tx_send(&d->tx, &m, 0);
}

fin_status_t fin_device_enter_fault(fin_device_t *d, uint8_t state, uint16_t flag, uint8_t event_kind)
{
    fin_status_t st = fin_device_actuators_off(d);
    fin_tare_cancel(&d->tare);
    fin_control_reset(&d->control);
    d->state = state;
    d->fault_flags = (uint16_t)(d->fault_flags | flag);
    d->sp.cycle = 0;
    fin_device_emit_event(d, event_kind, d->sp.cycle);
    fin_device_reply_status(d);
    return st;
}

static fin_status_t read_adc_now(fin_device_t *d)
{
    if (d->adc_time_us == d->now_us) return FIN_OK;
    d->adc_time_us = d->now_us;
    return d->port.read_adc(d->port.ctx, d->adc);
}

static void gait_finished(fin_device_t *d)
{
    uint8_t kind = d->state == FIN_STATE_STOPPING ? FIN_EVENT_KIND_STOPPED : FIN_EVENT_KIND_GAIT_DONE;
    uint16_t cycle = d->sp.cycle;
    fin_device_actuators_off(d);
    fin_control_reset(&d->control);
    d->state = FIN_STATE_IDLE;
    memset(&d->sp, 0, sizeof d->sp);
    fin_device_emit_event(d, kind, cycle);
    fin_device_reply_status(d);
}

static fin_status_t control_gait(fin_device_t *d)
{
    fin_status_t st = fin_gait_eval(&d->gait, d->now_us, &d->sp);
    if (st != FIN_OK) return fin_device_enter_fault(d, FIN_STATE_FAULT, FIN_FAULT_FLAG_INTERNAL, FIN_EVENT_KIND_FAULT);
    if (d->sp.done) {
        gait_finished(d);
        return FIN_OK;
    }
    if (d->sp.cycle_boundary) fin_device_emit_event(d, FIN_EVENT_KIND_CYCLE_BOUNDARY, d->sp.cycle);
    /* a SET_GAIT accepted while RUNNING took effect: GAIT_STARTED names the new gait's first cycle */
    if (d->sp.gait_changed) fin_device_emit_event(d, FIN_EVENT_KIND_GAIT_STARTED, d->sp.cycle);
    float vs = 0.0f, vp = 0.0f;
    st = fin_control_step(&d->control, &d->sp, d->adc, &vs, &vp);
    if (st != FIN_OK) return fin_device_enter_fault(d, FIN_STATE_FAULT, FIN_FAULT_FLAG_INTERNAL, FIN_EVENT_KIND_FAULT);
    return d->port.set_drive(d->port.ctx, vs, vp);
}

static fin_status_t control_step(fin_device_t *d)
{
    fin_status_t st = read_adc_now(d);
    bool safe = d->state == FIN_STATE_FAULT || d->state == FIN_STATE_ESTOP;
    /* a sensor that keeps failing faults once: latched, the actuators just stay off (no EVENT every step) */
    if (st != FIN_OK && safe) return fin_device_actuators_off(d);
    if (st != FIN_OK) return fin_device_enter_fault(d, FIN_STATE_FAULT, FIN_FAULT_FLAG_SENSOR, FIN_EVENT_KIND_FAULT);
    bool trip = false;
    fin_watchdog_check(&d->watchdog, d->now_us, &trip);
    if (trip && !safe)
        return fin_device_enter_fault(d, FIN_STATE_FAULT, FIN_FAULT_FLAG_WATCHDOG, FIN_EVENT_KIND_WATCHDOG_TRIP);
    float is = 0.0f, ip = 0.0f;
    fin_control_currents(&d->control, d->adc, &is, &ip);
    fin_limits_current_update(&d->overcurrent, is, ip, &trip);
    if (trip && !safe)
        return fin_device_enter_fault(d, FIN_STATE_FAULT, FIN_FAULT_FLAG_OVERCURRENT, FIN_EVENT_KIND_FAULT);
    if (d->state == FIN_STATE_RUNNING || d->state == FIN_STATE_STOPPING) return control_gait(d);
    return fin_device_actuators_off(d);
}

static int16_t cdeg(float deg)
{
    float c = deg * 100.0f;
    if (!(c > -32767.0f)) c = -32767.0f; /* NaN too */
    if (c > 32767.0f) c = 32767.0f;
    return (int16_t)(c < 0.0f ? c - 0.5f : c + 0.5f);
}

static fin_status_t sample_step(fin_device_t *d)
{
    fin_status_t st = read_adc_now(d);
    if (st != FIN_OK) return st;
    bool ready = false, tared = false;
    bool gait = d->state == FIN_STATE_RUNNING || d->state == FIN_STATE_STOPPING;
    st = fin_sampler_take(&d->sampler, d->adc, gait ? cdeg(d->sp.stroke_deg) : 0, gait ? cdeg(d->sp.pitch_deg) : 0,
                          gait ? d->sp.cycle : 0, d->session, &ready);
    if (st != FIN_OK) return st;
    if (d->tare.active) {
        fin_tare_add(&d->tare, d->adc[FIN_PORT_ADC_LOAD_X], d->adc[FIN_PORT_ADC_LOAD_Y], d->adc[FIN_PORT_ADC_LOAD_Z],
                     &tared);
        if (tared) {
            fin_msg_t m = {.type = FIN_MSG_TARE_RESULT};
            fin_tare_result(&d->tare, &m.as.tare_result);
            fin_tx_send(&d->tx, &m, 0);
            fin_device_emit_event(d, FIN_EVENT_KIND_TARE_DONE, 0);
        }
    }
    if (ready) {
        bool sent = fin_tx_send(&d->tx, &d->sampler.block, FIN_DEVICE_SAMPLES_RESERVE) == FIN_OK;
        fin_sampler_done(&d->sampler, sent);
    }
    return FIN_OK;
}

static fin_status_t read_input(fin_device_t *d)
{
    uint8_t buf[64];
    size_t n;
    while ((n = d->port.serial_read(d->port.ctx, buf, sizeof buf)) > 0) {
        if (n > sizeof buf) return FIN_ERR_IO;
        for (size_t i = 0; i < n; i++) {
            fin_msg_t msg;
            uint8_t seq = 0;
            fin_status_t st = fin_frame_decoder_feed(&d->rx, buf[i], &msg, &seq);
            if (st == FIN_OK || st == FIN_ERR_TYPE || st == FIN_ERR_LENGTH) {
                fin_device_handle(d, &msg, seq, st);
            }
        }
    }
    return FIN_OK;
}

fin_status_t fin_device_poll(fin_device_t *d)
{
    if (d == NULL) return FIN_ERR_ARG;
    d->now_us = d->port.now_us(d->port.ctx);
    fin_status_t st = read_input(d);
    if (st == FIN_OK && d->now_us >= d->next_control_us) {
        st = control_step(d);
        while (d->next_control_us <= d->now_us) d->next_control_us += d->control_period_us;
    }
    uint64_t t_sample = 0;
    fin_sampler_next_us(&d->sampler, &t_sample);
    if (st == FIN_OK && d->now_us >= t_sample) st = sample_step(d);
    fin_status_t st_tx = fin_tx_flush(&d->tx, &d->port);
    return st != FIN_OK ? st : st_tx;
}

fin_status_t fin_device_get_info(const fin_device_t *d, fin_device_info_t *info)
{
    if (d == NULL || info == NULL) return FIN_ERR_ARG;
    info->state = d->state;
    info->fault_flags = d->fault_flags;
    info->session = d->session;
    info->gait_active = d->state == FIN_STATE_RUNNING || d->state == FIN_STATE_STOPPING;
    info->cycle = d->sp.cycle;
    info->blocks_sent = d->sampler.blocks;
    info->heartbeats = d->heartbeats;
    info->samples_dropped = d->sampler.dropped;
    uint64_t t_sample = 0;
    fin_sampler_next_us(&d->sampler, &t_sample);
    info->next_due_us = t_sample < d->next_control_us ? t_sample : d->next_control_us;
    info->block_period_us = (uint64_t)d->sampler.block_samples * 1000000u / d->sampler.rate_hz;
    info->watchdog_us = d->watchdog.timeout_us;
    return FIN_OK;
}
