/* The protocol's last words after a CPU fault: EVENT FAULT and STATUS (FAULT, INTERNAL), sent by polling USART2. */
#include "mcu_fault_event.h"

#include "fin_frame.h"
#include "mcu_uart.h"

static void send(const fin_msg_t *m, uint8_t seq)
{
    static uint8_t out[FIN_MAX_ENCODED + 1];
    size_t n = 0;
    if (fin_frame_encode_msg(m, seq, out, sizeof out, &n) == FIN_OK) mcu_uart_send_polled(out, n);
}

void mcu_fault_event_send(const fin_device_t *d, uint64_t now_us)
{
    mcu_uart_drain_polled();
    uint8_t seq = d->tx.seq;
    fin_msg_t m = {.type = FIN_MSG_EVENT};
    m.as.event.kind = FIN_EVENT_KIND_FAULT;
    m.as.event.device_time_us = now_us;
    m.as.event.sample_index = d->sampler.next_index;
    send(&m, seq++);
    fin_msg_t s = {.type = FIN_MSG_STATUS};
    s.as.status.state = FIN_STATE_FAULT;
    s.as.status.fault_flags = (uint16_t)(d->fault_flags | FIN_FAULT_FLAG_INTERNAL);
    s.as.status.device_time_us = now_us;
    s.as.status.samples_dropped = d->sampler.dropped;
    send(&s, seq);
}
