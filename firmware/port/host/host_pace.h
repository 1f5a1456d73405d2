/* Wall-clock pacing of simulated time: X times real time with absolute deadlines, or as fast as possible. */
#ifndef HOST_PACE_H
#define HOST_PACE_H

#include <stdbool.h>
#include <stdint.h>
#include <time.h>

typedef struct {
    double speed;                /* sim seconds per wall second; 0 = as fast as possible */
    struct timespec wall0;       /* wall time at which sim time t0_us was due */
    uint64_t t0_us;
    bool based;
} host_pace_t;

void host_pace_init(host_pace_t *p, double speed);
/* Sleeps until sim time t_us is due. Free running (no lockstep) with speed 0 paces at real time. A simulation more
   than 100 ms of wall time behind (after a stall) is rebased instead of catching up in a burst. */
void host_pace_wait(host_pace_t *p, uint64_t t_us, bool lockstep);

#endif /* HOST_PACE_H */
