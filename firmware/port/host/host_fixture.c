/* fin-sim's SIM_FIXTURE: intercepted before the core (a real controller NACKs it), applied to the plant, answered. */
#include "host_fixture.h"

static uint8_t refusal(const fin_device_t *dev, uint8_t kind)
{
    if (kind == FIN_FIXTURE_KIND_RELEASE || dev->state == FIN_STATE_IDLE) return 0;
    return dev->state == FIN_STATE_FAULT || dev->state == FIN_STATE_ESTOP ? FIN_NACK_REASON_FAULT_LATCHED
                                                                           : FIN_NACK_REASON_BAD_STATE;
}

fin_status_t host_fixture_take(host_input_t *l, fin_device_t *dev, fin_fixture_t *fx, fin_plant_t *plant)
{
    const fin_msg_sim_fixture_t c = l->frame.as.sim_fixture;
    uint8_t seq = l->frame_seq;
    host_input_cut_frame(l);
    uint8_t reason = refusal(dev, c.kind);
    const double force[3] = {c.force_x_n, c.force_y_n, c.force_z_n};
    if (reason == 0 && fin_fixture_apply(fx, plant, c.kind, c.stroke_deg, c.pitch_deg, force, c.motors_off != 0))
        reason = FIN_NACK_REASON_OUT_OF_RANGE;
    fin_msg_t m = {.type = reason ? FIN_MSG_NACK : FIN_MSG_ACK};
    if (reason) {
        m.as.nack = (fin_msg_nack_t){FIN_MSG_SIM_FIXTURE, seq, reason, dev->state};
    } else {
        m.as.ack.command = FIN_MSG_SIM_FIXTURE;
        m.as.ack.command_seq = seq;
    }
    return fin_device_send(dev, &m);
}
