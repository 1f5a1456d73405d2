/* Wall-clock pacing of simulated time: X times real time with absolute deadlines, or as fast as possible. */
#define _DEFAULT_SOURCE
#include "host_pace.h"

#include <errno.h>

void host_pace_init(host_pace_t *p, double speed)
{
    p->speed = speed;
    p->based = false;
    p->t0_us = 0;
}

static double since(const struct timespec *a, const struct timespec *b)
{
    return (double)(b->tv_sec - a->tv_sec) + (double)(b->tv_nsec - a->tv_nsec) * 1e-9;
}

void host_pace_wait(host_pace_t *p, uint64_t t_us, bool lockstep)
{
    double speed = p->speed > 0.0 ? p->speed : (lockstep ? 0.0 : 1.0);
    if (speed <= 0.0) {
        p->based = false;
        return;
    }
    struct timespec now;
    clock_gettime(CLOCK_MONOTONIC, &now);
    double due = (double)(t_us - p->t0_us) * 1e-6 / speed;
    if (!p->based || t_us < p->t0_us || since(&p->wall0, &now) - due > 0.1) {
        p->wall0 = now;
        p->t0_us = t_us;
        p->based = true;
        return;
    }
    double ahead = due - since(&p->wall0, &now);
    if (ahead < 50e-6) return;
    struct timespec target = p->wall0;
    double whole = (double)(long)due;
    target.tv_sec += (time_t)whole;
    target.tv_nsec += (long)((due - whole) * 1e9);
    if (target.tv_nsec >= 1000000000L) {
        target.tv_sec++;
        target.tv_nsec -= 1000000000L;
    }
    while (clock_nanosleep(CLOCK_MONOTONIC, TIMER_ABSTIME, &target, NULL) == EINTR) {
    }
}
