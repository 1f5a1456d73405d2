/* CAN mapping: identifiers, segmenter and reassembler (same rules and counts as protocol/can.py). */
#include "fin_can.h"

#include <string.h>

#include "fin_frame.h"

static const uint8_t k_fd_lengths[16] = {0, 1, 2, 3, 4, 5, 6, 7, 8, 12, 16, 20, 24, 32, 48, 64};

fin_status_t fin_can_make_id(uint8_t type, uint8_t node, bool last, uint8_t msg_seq, uint8_t index, uint32_t *id)
{
    if (id == NULL || node > FIN_CAN_MAX_NODE) return FIN_ERR_ARG;
    *id = ((uint32_t)fin_can_priority(type) << FIN_CAN_PRIORITY_SHIFT) | ((uint32_t)type << FIN_CAN_TYPE_SHIFT) |
          ((uint32_t)node << FIN_CAN_NODE_SHIFT) | ((uint32_t)(last ? 1u : 0u) << FIN_CAN_LAST_SHIFT) |
          ((uint32_t)(msg_seq & FIN_CAN_MSG_SEQ_MASK) << FIN_CAN_MSG_SEQ_SHIFT) |
          ((uint32_t)index << FIN_CAN_INDEX_SHIFT);
    return FIN_OK;
}

fin_status_t fin_can_parse_id(uint32_t id, fin_can_id_t *out)
{
    if (out == NULL) return FIN_ERR_ARG;
    out->priority = (uint8_t)((id >> FIN_CAN_PRIORITY_SHIFT) & FIN_CAN_PRIORITY_MASK);
    out->type = (uint8_t)((id >> FIN_CAN_TYPE_SHIFT) & FIN_CAN_TYPE_MASK);
    out->node = (uint8_t)((id >> FIN_CAN_NODE_SHIFT) & FIN_CAN_NODE_MASK);
    out->last = ((id >> FIN_CAN_LAST_SHIFT) & FIN_CAN_LAST_MASK) != 0u;
    out->msg_seq = (uint8_t)((id >> FIN_CAN_MSG_SEQ_SHIFT) & FIN_CAN_MSG_SEQ_MASK);
    out->index = (uint8_t)((id >> FIN_CAN_INDEX_SHIFT) & FIN_CAN_INDEX_MASK);
    return FIN_OK;
}

uint8_t fin_can_fd_length(size_t n)
{
    for (size_t i = 0; i < sizeof k_fd_lengths; i++)
        if (k_fd_lengths[i] >= n) return k_fd_lengths[i];
    return FIN_CAN_FD_SEGMENT;
}

fin_status_t fin_can_segmenter_init(fin_can_segmenter_t *s, const uint8_t *raw, size_t len, uint8_t node, bool fd)
{
    if (s == NULL || raw == NULL || node > FIN_CAN_MAX_NODE) return FIN_ERR_ARG;
    if (len < FIN_MIN_FRAME || len > FIN_MAX_FRAME) return FIN_ERR_LENGTH;
    *s = (fin_can_segmenter_t){raw, len, 0, node, 0, fd};
    return FIN_OK;
}

fin_status_t fin_can_segmenter_next(fin_can_segmenter_t *s, fin_port_can_frame_t *out)
{
    if (s == NULL || out == NULL) return FIN_ERR_ARG;
    if (s->off >= s->len) return FIN_PENDING;
    size_t size = s->fd ? FIN_CAN_FD_SEGMENT : FIN_CAN_CLASSIC_SEGMENT;
    size_t n = s->len - s->off < size ? s->len - s->off : size;
    bool last = s->off + n == s->len;
    size_t padded = (s->fd && last) ? fin_can_fd_length(n) : n;
    memset(out->data, 0, sizeof out->data);
    memcpy(out->data, s->raw + s->off, n);
    out->len = (uint8_t)padded;
    out->flags = s->fd ? FIN_PORT_CAN_FD : 0u;
    fin_status_t st = fin_can_make_id(s->raw[0], s->node, last, s->raw[1], s->index, &out->id);
    if (st != FIN_OK) return st;
    s->off += n;
    s->index++;
    return FIN_OK;
}

fin_status_t fin_can_rx_init(fin_can_rx_t *rx, uint64_t timeout_us)
{
    if (rx == NULL) return FIN_ERR_ARG;
    memset(rx, 0, sizeof *rx);
    rx->timeout_us = timeout_us;
    return FIN_OK;
}

/* Drops the message in progress, counting it once, and skips its remaining segments silently. */
static void rx_abort(fin_can_rx_t *rx, uint32_t *counter)
{
    (*counter)++;
    rx->skip = true;
    rx->skip_type = rx->type;
    rx->skip_seq = rx->msg_seq;
    rx->active = false;
}

fin_status_t fin_can_rx_poll(fin_can_rx_t *rx, uint64_t now_us)
{
    if (rx == NULL) return FIN_ERR_ARG;
    if (rx->active && now_us - rx->last_us >= rx->timeout_us) rx_abort(rx, &rx->stats.timeout);
    return FIN_OK;
}

/* A complete message: padding only in its last segment and all 0x00, CRC-32, type and seq as in the id. */
static fin_status_t rx_finish(fin_can_rx_t *rx, const fin_can_id_t *id, const uint8_t *raw, size_t len,
                              size_t pad_room, const uint8_t **out, size_t *out_len)
{
    if (len < FIN_MIN_FRAME) { rx->stats.length++; return FIN_PENDING; }
    size_t plen = (size_t)raw[2] | ((size_t)raw[3] << 8);
    size_t need = FIN_MIN_FRAME + plen;
    if (plen > FIN_MAX_PAYLOAD || len < need || len - need >= pad_room) { rx->stats.length++; return FIN_PENDING; }
    for (size_t i = need; i < len; i++)
        if (raw[i] != 0u) { rx->stats.length++; return FIN_PENDING; }
    size_t body = need - FIN_CRC_SIZE;
    uint32_t crc = (uint32_t)raw[body] | ((uint32_t)raw[body + 1] << 8) | ((uint32_t)raw[body + 2] << 16) |
                   ((uint32_t)raw[body + 3] << 24);
    if (fin_crc32(raw, body) != crc || raw[0] != id->type || (raw[1] & FIN_CAN_MSG_SEQ_MASK) != id->msg_seq) {
        rx->stats.integrity++;
        return FIN_PENDING;
    }
    rx->stats.messages++;
    *out = raw;
    *out_len = need;
    return FIN_OK;
}

fin_status_t fin_can_rx_feed(fin_can_rx_t *rx, const fin_port_can_frame_t *f, uint64_t now_us,
                             const uint8_t **raw, size_t *raw_len)
{
    if (rx == NULL || f == NULL || raw == NULL || raw_len == NULL) return FIN_ERR_ARG;
    rx->stats.frames++;
    fin_can_rx_poll(rx, now_us);
    fin_can_id_t id;
    fin_can_parse_id(f->id, &id);
    size_t n = f->len > FIN_PORT_CAN_MAX_DATA ? FIN_PORT_CAN_MAX_DATA : f->len;
    if (n == 0u) { rx->stats.length++; return FIN_PENDING; }
    if (id.index == 0u && id.last) {
        memcpy(rx->single, f->data, n);
        return rx_finish(rx, &id, rx->single, n, n, raw, raw_len);
    }
    if (id.index == 0u) {
        if (rx->active) rx_abort(rx, &rx->stats.lost);
        rx->active = true;
        rx->skip = false;
        rx->type = id.type;
        rx->msg_seq = id.msg_seq;
        rx->next_index = 1;
        memcpy(rx->buf, f->data, n);
        rx->len = n;
        rx->last_us = now_us;
        return FIN_PENDING;
    }
    bool same = rx->active && id.type == rx->type && id.msg_seq == rx->msg_seq;
    if (!same) {
        if (rx->active) rx_abort(rx, &rx->stats.lost);
        bool skipping = rx->skip && rx->skip_type == id.type && rx->skip_seq == id.msg_seq;
        if (!skipping) {
            rx->stats.lost++;
            rx->skip = true;
            rx->skip_type = id.type;
            rx->skip_seq = id.msg_seq;
        }
        if (id.last) rx->skip = false;
        return FIN_PENDING;
    }
    if (id.index != rx->next_index) {
        rx_abort(rx, id.index < rx->next_index ? &rx->stats.out_of_order : &rx->stats.lost);
        return FIN_PENDING;
    }
    if (rx->len + n > sizeof rx->buf) { rx_abort(rx, &rx->stats.length); return FIN_PENDING; }
    memcpy(rx->buf + rx->len, f->data, n);
    rx->len += n;
    rx->next_index++;
    rx->last_us = now_us;
    if (!id.last) return FIN_PENDING;
    rx->active = false;
    return rx_finish(rx, &id, rx->buf, rx->len, n, raw, raw_len);
}
