/* The fin controller's command handling: every command is ACKed (or answered) or NACKed with a reason. */
#include "fin_device.h"

#include <string.h>

static fin_status_t ack(fin_device_t *d, const fin_msg_t *cmd, uint8_t seq)
{
    fin_msg_t m = {.type = FIN_MSG_ACK};
    m.as.ack.command = cmd->type;
    m.as.ack.command_seq = seq;
    return fin_tx_send(&d->tx, &m, 0);
}

static fin_status_t nack(fin_device_t *d, uint8_t type, uint8_t seq, uint8_t reason)
{
    fin_msg_t m = {.type = FIN_MSG_NACK};
    m.as.nack.command = type;
    m.as.nack.command_seq = seq;
    m.as.nack.reason = reason;
    m.as.nack.state = d->state;
    return fin_tx_send(&d->tx, &m, 0);
}

static bool latched(const fin_device_t *d) { return d->state == FIN_STATE_FAULT || d->state == FIN_STATE_ESTOP; }

/* The reason a command is not valid in the current state (0: valid). `ok_states` is a bit per fin_state_t. */
static uint8_t state_reason(const fin_device_t *d, unsigned ok_states)
{
    if (ok_states & (1u << d->state)) return 0;
    return latched(d) ? FIN_NACK_REASON_FAULT_LATCHED : FIN_NACK_REASON_BAD_STATE;
}

#define S(x) (1u << FIN_STATE_##x)

static fin_status_t on_hello(fin_device_t *d, const fin_msg_t *cmd, uint8_t seq)
{
    if (cmd->as.hello.protocol_major != FIN_PROTOCOL_MAJOR)
        return nack(d, cmd->type, seq, FIN_NACK_REASON_VERSION_MISMATCH);
    fin_msg_t m = {.type = FIN_MSG_INFO};
    fin_msg_info_t *i = &m.as.info;
    i->protocol_major = FIN_PROTOCOL_MAJOR;
    i->protocol_minor = FIN_PROTOCOL_MINOR;
    memcpy(i->firmware_build_id, d->cfg.build_id, sizeof i->firmware_build_id);
    memcpy(i->device_id, d->cfg.device_id, sizeof i->device_id);
    i->sample_rate_hz = d->sampler.rate_hz;
    i->control_rate_hz = d->cfg.control_rate_hz;
    i->block_samples = d->sampler.block_samples;
    i->watchdog_ms = (uint16_t)(d->watchdog.timeout_us / 1000u);
    d->session = true;
    fin_watchdog_feed(&d->watchdog, d->now_us);
    return fin_tx_send(&d->tx, &m, 0);
}

/* IDLE/ARMED: loads the gait (-> ARMED). RUNNING: the running gait changes at the next cycle boundary (blended;
 * fin_gait_retarget), the state stays RUNNING; NACK BAD_STATE once the ramp-out has begun. Out of range: NACK
 * OUT_OF_RANGE and nothing changes. */
static fin_status_t on_set_gait(fin_device_t *d, const fin_msg_t *cmd, uint8_t seq)
{
    uint8_t r = state_reason(d, S(IDLE) | S(ARMED) | S(RUNNING));
    if (r == 0 && d->tare.active) r = FIN_NACK_REASON_BUSY;
    if (r == 0 && fin_limits_check_gait(&cmd->as.set_gait) != FIN_OK) r = FIN_NACK_REASON_OUT_OF_RANGE;
    if (r) return nack(d, cmd->type, seq, r);
    const fin_msg_set_gait_t *g = &cmd->as.set_gait;
    fin_gait_params_t p = {g->frequency_hz, g->stroke_amplitude_deg, g->pitch_amplitude_deg,
                           g->stroke_pitch_offset_deg, g->cycles, g->direction, 0.0f};
    if (d->state == FIN_STATE_RUNNING) {
        fin_status_t st = fin_gait_retarget(&d->gait, &p, d->now_us);
        if (st != FIN_OK)
            return nack(d, cmd->type, seq,
                        st == FIN_ERR_STATE ? FIN_NACK_REASON_BAD_STATE : FIN_NACK_REASON_OUT_OF_RANGE);
        d->gait_params = p;
        return ack(d, cmd, seq);
    }
    d->gait_params = p;
    d->state = FIN_STATE_ARMED;
    ack(d, cmd, seq);
    return fin_device_reply_status(d);
}

static fin_status_t on_start(fin_device_t *d, const fin_msg_t *cmd, uint8_t seq)
{
    uint8_t r = state_reason(d, S(ARMED));
    if (r == 0 && !d->session) r = FIN_NACK_REASON_BAD_STATE; /* no HELLO: no watchdog would guard the motion */
    if (r == 0 && d->tare.active) r = FIN_NACK_REASON_BUSY;
    if (r == 0 && fin_gait_start(&d->gait, &d->gait_params, d->now_us) != FIN_OK) r = FIN_NACK_REASON_OUT_OF_RANGE;
    if (r) return nack(d, cmd->type, seq, r);
    fin_control_reset(&d->control);
    d->state = FIN_STATE_RUNNING;
    memset(&d->sp, 0, sizeof d->sp);
    ack(d, cmd, seq);
    fin_device_emit_event(d, FIN_EVENT_KIND_GAIT_STARTED, 0);
    return fin_device_reply_status(d);
}

static fin_status_t on_stop(fin_device_t *d, const fin_msg_t *cmd, uint8_t seq)
{
    uint8_t r = state_reason(d, S(IDLE) | S(ARMED) | S(RUNNING) | S(STOPPING));
    if (r) return nack(d, cmd->type, seq, r);
    uint8_t before = d->state;
    if (before == FIN_STATE_RUNNING && fin_gait_stop(&d->gait, d->now_us) == FIN_OK) d->state = FIN_STATE_STOPPING;
    if (before == FIN_STATE_ARMED) d->state = FIN_STATE_IDLE;
    fin_tare_cancel(&d->tare);
    ack(d, cmd, seq);
    return d->state != before ? fin_device_reply_status(d) : FIN_OK;
}

static fin_status_t on_estop(fin_device_t *d, const fin_msg_t *cmd, uint8_t seq)
{
    ack(d, cmd, seq);
    return fin_device_enter_fault(d, FIN_STATE_ESTOP, FIN_FAULT_FLAG_ESTOP, FIN_EVENT_KIND_ESTOP);
}

static fin_status_t on_tare(fin_device_t *d, const fin_msg_t *cmd, uint8_t seq)
{
    uint8_t r = state_reason(d, S(IDLE) | S(ARMED));
    if (r == 0 && d->tare.active) r = FIN_NACK_REASON_BUSY;
    if (r == 0 && fin_limits_check_tare(&cmd->as.tare) != FIN_OK) r = FIN_NACK_REASON_OUT_OF_RANGE;
    if (r) return nack(d, cmd->type, seq, r);
    fin_tare_begin(&d->tare, cmd->as.tare.samples);
    return ack(d, cmd, seq);
}

static fin_status_t on_configure(fin_device_t *d, const fin_msg_t *cmd, uint8_t seq)
{
    uint8_t r = state_reason(d, S(IDLE));
    if (r == 0 && d->tare.active) r = FIN_NACK_REASON_BUSY;
    if (r == 0 && fin_limits_check_configure(&cmd->as.configure) != FIN_OK) r = FIN_NACK_REASON_OUT_OF_RANGE;
    if (r) return nack(d, cmd->type, seq, r);
    const fin_msg_configure_t *c = &cmd->as.configure;
    if (d->sampler.block.as.samples.count > 0) { /* send the partial block before the layout changes */
        bool sent = fin_tx_send(&d->tx, &d->sampler.block, FIN_DEVICE_SAMPLES_RESERVE) == FIN_OK;
        d->sampler.blocks++;
        fin_sampler_done(&d->sampler, sent);
    }
    uint64_t t_next = 0;
    fin_sampler_next_us(&d->sampler, &t_next);
    fin_sampler_init(&d->sampler, c->sample_rate_hz, c->block_samples, c->channels, t_next, d->sampler.next_index);
    fin_watchdog_set_timeout(&d->watchdog, c->watchdog_ms);
    return ack(d, cmd, seq);
}

static fin_status_t on_clear_fault(fin_device_t *d, const fin_msg_t *cmd, uint8_t seq)
{
    if (!latched(d)) return nack(d, cmd->type, seq, FIN_NACK_REASON_BAD_STATE);
    d->state = FIN_STATE_IDLE;
    d->fault_flags = 0;
    if (d->session) fin_watchdog_feed(&d->watchdog, d->now_us);
    ack(d, cmd, seq);
    return fin_device_reply_status(d);
}

fin_status_t fin_device_handle(fin_device_t *d, const fin_msg_t *msg, uint8_t seq, fin_status_t decoded)
{
    if (d == NULL || msg == NULL) return FIN_ERR_ARG;
    if (decoded == FIN_ERR_TYPE) return nack(d, msg->type, seq, FIN_NACK_REASON_UNKNOWN_COMMAND);
    if (decoded != FIN_OK) return nack(d, msg->type, seq, FIN_NACK_REASON_BAD_PAYLOAD);
    switch (msg->type) {
    case FIN_MSG_HELLO: return on_hello(d, msg, seq);
    case FIN_MSG_SET_GAIT: return on_set_gait(d, msg, seq);
    case FIN_MSG_START: return on_start(d, msg, seq);
    case FIN_MSG_STOP: return on_stop(d, msg, seq);
    case FIN_MSG_ESTOP: return on_estop(d, msg, seq);
    case FIN_MSG_TARE: return on_tare(d, msg, seq);
    case FIN_MSG_HEARTBEAT:
        d->heartbeats++;
        return d->session ? fin_watchdog_feed(&d->watchdog, d->now_us) : FIN_OK;
    case FIN_MSG_CONFIGURE: return on_configure(d, msg, seq);
    case FIN_MSG_GET_STATUS: return fin_device_reply_status(d);
    case FIN_MSG_CLEAR_FAULT: return on_clear_fault(d, msg, seq);
    default: return nack(d, msg->type, seq, FIN_NACK_REASON_UNKNOWN_COMMAND);
    }
}
