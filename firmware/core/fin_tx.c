/* Output queue: frames encoded with the device's sequence numbers into a ring buffer drained into the port. */
#include "fin_tx.h"

#include <string.h>

#include "fin_frame.h"

fin_status_t fin_tx_init(fin_tx_t *tx)
{
    if (tx == NULL) return FIN_ERR_ARG;
    memset(tx, 0, sizeof *tx);
    return FIN_OK;
}

fin_status_t fin_tx_send(fin_tx_t *tx, const fin_msg_t *msg, size_t reserve)
{
    if (tx == NULL || msg == NULL) return FIN_ERR_ARG;
    size_t n = 0;
    fin_status_t st = fin_frame_encode_msg(msg, tx->seq, tx->scratch, sizeof tx->scratch, &n);
    if (st != FIN_OK) return st;
    if (n + reserve > FIN_TX_RING_SIZE - tx->len) {
        tx->refused++;
        return FIN_ERR_NOSPACE;
    }
    size_t tail = (tx->head + tx->len) % FIN_TX_RING_SIZE;
    size_t first = FIN_TX_RING_SIZE - tail;
    if (first > n) first = n;
    memcpy(&tx->ring[tail], tx->scratch, first);
    memcpy(&tx->ring[0], tx->scratch + first, n - first);
    tx->len += n;
    tx->seq = (uint8_t)(tx->seq + 1u);
    tx->frames++;
    return FIN_OK;
}

fin_status_t fin_tx_flush(fin_tx_t *tx, const fin_port_t *port)
{
    if (tx == NULL || port == NULL || port->serial_write == NULL) return FIN_ERR_ARG;
    while (tx->len > 0) {
        size_t chunk = FIN_TX_RING_SIZE - tx->head;
        if (chunk > tx->len) chunk = tx->len;
        size_t took = port->serial_write(port->ctx, &tx->ring[tx->head], chunk);
        if (took > chunk) return FIN_ERR_IO;
        tx->head = (tx->head + took) % FIN_TX_RING_SIZE;
        tx->len -= took;
        if (took < chunk) break;
    }
    if (tx->len == 0) tx->head = 0;
    return FIN_OK;
}

fin_status_t fin_tx_space(const fin_tx_t *tx, size_t *space)
{
    if (tx == NULL || space == NULL) return FIN_ERR_ARG;
    *space = FIN_TX_RING_SIZE - tx->len;
    return FIN_OK;
}
