/* Host heartbeat watchdog: trips once when no heartbeat came for the configured time (time passed in). */
#ifndef FIN_WATCHDOG_H
#define FIN_WATCHDOG_H

#include <stdbool.h>
#include <stdint.h>

#include "fin_status.h"

#define FIN_WATCHDOG_DEFAULT_MS 250u

typedef struct {
    uint64_t timeout_us;
    uint64_t last_feed_us;
    bool armed;                 /* counting (a session is open) */
} fin_watchdog_t;

fin_status_t fin_watchdog_init(fin_watchdog_t *w, uint32_t timeout_ms);
fin_status_t fin_watchdog_set_timeout(fin_watchdog_t *w, uint32_t timeout_ms);
/* Arms (or re-arms) and feeds at now_us. */
fin_status_t fin_watchdog_feed(fin_watchdog_t *w, uint64_t now_us);
fin_status_t fin_watchdog_disarm(fin_watchdog_t *w);
/* *tripped = true once now_us - last feed >= timeout; the watchdog disarms itself when it trips. */
fin_status_t fin_watchdog_check(fin_watchdog_t *w, uint64_t now_us, bool *tripped);

#endif /* FIN_WATCHDOG_H */
