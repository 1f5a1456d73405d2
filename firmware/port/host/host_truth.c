/* SIM_TRUTH: per-cycle true means from the plant, sent by the host build at each gait cycle boundary. */
#include "host_truth.h"

#include <string.h>

static fin_status_t flush(host_truth_t *h, fin_device_t *dev)
{
    fin_status_t st = FIN_OK;
    if (h->open && h->n > 0) {
        fin_msg_t m = {.type = FIN_MSG_SIM_TRUTH};
        fin_msg_sim_truth_t *t = &m.as.sim_truth;
        double n = (double)h->n;
        t->cycle = h->cycle;
        t->thrust_n = (float)(h->thrust / n);
        t->lift_n = (float)(h->lift / n);
        t->side_n = (float)(h->side / n);
        t->power_w = (float)(h->power / n);
        t->stroke_amplitude_deg = (float)((h->stroke_max - h->stroke_min) / 2.0);
        t->pitch_amplitude_deg = (float)((h->pitch_max - h->pitch_min) / 2.0);
        st = fin_device_send(dev, &m);
    }
    memset(h, 0, sizeof *h);
    return st;
}

fin_status_t host_truth_step(host_truth_t *h, fin_device_t *dev, const fin_device_info_t *info,
                             const fin_plant_t *plant)
{
    if (!info->gait_active) return h->open ? flush(h, dev) : FIN_OK;
    fin_status_t st = FIN_OK;
    if (h->open && h->cycle != info->cycle) st = flush(h, dev);
    fin_plant_truth_t t;
    fin_plant_truth(plant, &t);
    if (!h->open) {
        h->open = true;
        h->cycle = info->cycle;
        h->stroke_min = h->stroke_max = t.stroke_deg;
        h->pitch_min = h->pitch_max = t.pitch_deg;
    }
    h->n++;
    h->thrust += t.thrust_n;
    h->lift += t.lift_n;
    h->side += t.side_n;
    h->power += t.power_w;
    if (t.stroke_deg < h->stroke_min) h->stroke_min = t.stroke_deg;
    if (t.stroke_deg > h->stroke_max) h->stroke_max = t.stroke_deg;
    if (t.pitch_deg < h->pitch_min) h->pitch_min = t.pitch_deg;
    if (t.pitch_deg > h->pitch_max) h->pitch_max = t.pitch_deg;
    return st;
}
