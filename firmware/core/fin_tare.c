/* Tare: averages the unloaded load cell (raw counts, 3 axes) over N samples. */
#include "fin_tare.h"

#include <stddef.h>
#include <string.h>

fin_status_t fin_tare_begin(fin_tare_t *t, uint16_t samples)
{
    if (t == NULL) return FIN_ERR_ARG;
    if (samples < FIN_LIMIT_TARE_SAMPLES_MIN || samples > FIN_LIMIT_TARE_SAMPLES_MAX) return FIN_ERR_RANGE;
    memset(t, 0, sizeof *t);
    t->target = samples;
    t->active = true;
    return FIN_OK;
}

fin_status_t fin_tare_add(fin_tare_t *t, uint16_t x, uint16_t y, uint16_t z, bool *done)
{
    if (t == NULL || done == NULL) return FIN_ERR_ARG;
    *done = false;
    if (!t->active) return FIN_ERR_STATE;
    t->sum[0] += x;
    t->sum[1] += y;
    t->sum[2] += z;
    t->count++;
    if (t->count >= t->target) {
        t->active = false;
        *done = true;
    }
    return FIN_OK;
}

fin_status_t fin_tare_result(const fin_tare_t *t, fin_msg_tare_result_t *out)
{
    if (t == NULL || out == NULL) return FIN_ERR_ARG;
    if (t->count == 0) return FIN_ERR_STATE;
    double n = (double)t->count;
    out->offset_x = (float)((double)t->sum[0] / n);
    out->offset_y = (float)((double)t->sum[1] / n);
    out->offset_z = (float)((double)t->sum[2] / n);
    out->samples = t->count;
    return FIN_OK;
}

fin_status_t fin_tare_cancel(fin_tare_t *t)
{
    if (t == NULL) return FIN_ERR_ARG;
    t->active = false;
    return FIN_OK;
}
