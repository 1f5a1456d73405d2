/* Tare: averages the unloaded load cell (raw counts, 3 axes) over N samples. */
#ifndef FIN_TARE_H
#define FIN_TARE_H

#include <stdbool.h>
#include <stdint.h>

#include "fin_messages.h"
#include "fin_status.h"

typedef struct {
    uint64_t sum[3];
    uint16_t target;
    uint16_t count;
    bool active;
} fin_tare_t;

/* Starts averaging over `samples` samples; FIN_ERR_RANGE outside FIN_LIMIT_TARE_SAMPLES_*. */
fin_status_t fin_tare_begin(fin_tare_t *t, uint16_t samples);
/* Adds one sample (load x, y, z counts); *done = true when the target count is reached (tare stops). */
fin_status_t fin_tare_add(fin_tare_t *t, uint16_t x, uint16_t y, uint16_t z, bool *done);
/* Mean counts per axis so far. */
fin_status_t fin_tare_result(const fin_tare_t *t, fin_msg_tare_result_t *out);
fin_status_t fin_tare_cancel(fin_tare_t *t);

#endif /* FIN_TARE_H */
