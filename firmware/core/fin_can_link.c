/* CAN link: device output bytes -> frames -> CAN segments; host CAN segments -> checked frames -> device bytes. */
#include "fin_can_link.h"

#include <string.h>

fin_status_t fin_can_link_init(fin_can_link_t *l, const fin_port_can_t *can, uint8_t node, bool fd)
{
    if (l == NULL || can == NULL || can->now_us == NULL || can->can_read == NULL || can->can_write == NULL ||
        node == FIN_CAN_BROADCAST_NODE || node > FIN_CAN_MAX_NODE)
        return FIN_ERR_ARG;
    memset(l, 0, sizeof *l);
    l->can = *can;
    l->node = node;
    l->fd = fd;
    return fin_can_rx_init(&l->rx, FIN_CAN_TIMEOUT_US);
}

/* Hands segments to the port until it refuses one or the frame is done. Returns whether all were taken. */
static bool link_push(fin_can_link_t *l)
{
    for (;;) {
        if (!l->have_pending) {
            if (!l->seg_active) return true;
            if (fin_can_segmenter_next(&l->seg, &l->pending) != FIN_OK) {
                l->seg_active = false;
                return true;
            }
            l->have_pending = true;
        }
        if (l->can.can_write(l->can.ctx, &l->pending) != FIN_OK) return false;
        l->have_pending = false;
        l->tx_frames++;
    }
}

/* A complete stuffed chunk from the device: un-stuff and start segmenting it. */
static void link_chunk_done(fin_can_link_t *l)
{
    size_t n = 0;
    if (l->chunk_len > 0u && !l->chunk_overflow &&
        fin_cobs_decode(l->chunk, l->chunk_len, l->tx_raw, sizeof l->tx_raw, &n) == FIN_OK &&
        fin_can_segmenter_init(&l->seg, l->tx_raw, n, l->node, l->fd) == FIN_OK)
        l->seg_active = true;
    else if (l->chunk_len > 0u)
        l->tx_dropped++;
    l->chunk_len = 0;
    l->chunk_overflow = false;
}

size_t fin_can_link_serial_write(void *ctx, const uint8_t *buf, size_t len)
{
    fin_can_link_t *l = ctx;
    size_t used = 0;
    while (used < len) {
        if (!link_push(l)) break; /* the bus is busy: the core keeps the rest in its ring */
        uint8_t b = buf[used++];
        if (b == 0u) {
            link_chunk_done(l);
        } else if (l->chunk_len < sizeof l->chunk) {
            l->chunk[l->chunk_len++] = b;
        } else {
            l->chunk_overflow = true;
        }
    }
    link_push(l);
    return used;
}

/* Reads CAN frames until one host message for this node completes; stuffs it into rx_out. */
static void link_pull(fin_can_link_t *l)
{
    fin_port_can_frame_t f;
    uint64_t now = l->can.now_us(l->can.ctx);
    fin_can_rx_poll(&l->rx, now);
    while (l->can.can_read(l->can.ctx, &f) == FIN_OK) {
        fin_can_id_t id;
        fin_can_parse_id(f.id, &id);
        if (id.type >= 0x80u || (id.node != l->node && id.node != FIN_CAN_BROADCAST_NODE)) {
            l->rx_ignored++;
            continue;
        }
        const uint8_t *raw = NULL;
        size_t raw_len = 0, n = 0;
        if (fin_can_rx_feed(&l->rx, &f, now, &raw, &raw_len) != FIN_OK) continue;
        l->rx_out[0] = 0x00;
        if (fin_cobs_encode(raw, raw_len, l->rx_out + 1, sizeof l->rx_out - 2, &n) != FIN_OK) continue;
        l->rx_out[n + 1] = 0x00;
        l->rx_out_len = n + 2;
        l->rx_out_off = 0;
        return;
    }
}

size_t fin_can_link_serial_read(void *ctx, uint8_t *buf, size_t cap)
{
    fin_can_link_t *l = ctx;
    size_t got = 0;
    while (got < cap) {
        if (l->rx_out_off == l->rx_out_len) {
            l->rx_out_off = l->rx_out_len = 0;
            link_pull(l);
            if (l->rx_out_len == 0u) break;
        }
        size_t n = l->rx_out_len - l->rx_out_off;
        if (n > cap - got) n = cap - got;
        memcpy(buf + got, l->rx_out + l->rx_out_off, n);
        l->rx_out_off += n;
        got += n;
    }
    return got;
}
