/* Host heartbeat watchdog: trips once when no heartbeat came for the configured time (time passed in). */
#include "fin_watchdog.h"

#include <stddef.h>

fin_status_t fin_watchdog_init(fin_watchdog_t *w, uint32_t timeout_ms)
{
    if (w == NULL || timeout_ms == 0) return FIN_ERR_ARG;
    w->timeout_us = (uint64_t)timeout_ms * 1000u;
    w->last_feed_us = 0;
    w->armed = false;
    return FIN_OK;
}

fin_status_t fin_watchdog_set_timeout(fin_watchdog_t *w, uint32_t timeout_ms)
{
    if (w == NULL || timeout_ms == 0) return FIN_ERR_ARG;
    w->timeout_us = (uint64_t)timeout_ms * 1000u;
    return FIN_OK;
}

fin_status_t fin_watchdog_feed(fin_watchdog_t *w, uint64_t now_us)
{
    if (w == NULL) return FIN_ERR_ARG;
    w->last_feed_us = now_us;
    w->armed = true;
    return FIN_OK;
}

fin_status_t fin_watchdog_disarm(fin_watchdog_t *w)
{
    if (w == NULL) return FIN_ERR_ARG;
    w->armed = false;
    return FIN_OK;
}

fin_status_t fin_watchdog_check(fin_watchdog_t *w, uint64_t now_us, bool *tripped)
{
    if (w == NULL || tripped == NULL) return FIN_ERR_ARG;
    *tripped = w->armed && now_us >= w->last_feed_us && now_us - w->last_feed_us >= w->timeout_us;
    if (*tripped) w->armed = false;
    return FIN_OK;
}
