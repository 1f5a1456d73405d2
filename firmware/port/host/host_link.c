/* Host port serial link: a pseudo-terminal master with an input buffer released to the core in lockstep. */
#define _DEFAULT_SOURCE
#include "host_link.h"

#include <errno.h>
#include <fcntl.h>
#include <poll.h>
#include <pty.h>
#include <stdio.h>
#include <string.h>
#include <termios.h>
#include <unistd.h>

static int set_raw(int fd)
{
    struct termios t;
    if (tcgetattr(fd, &t) != 0) return -1;
    cfmakeraw(&t);
    return tcsetattr(fd, TCSANOW, &t);
}

int host_link_open(host_link_t *l)
{
    memset(l, 0, sizeof *l);
    l->blocking_writes = true;
    if (openpty(&l->master, &l->slave, l->slave_path, NULL, NULL) != 0) return -1;
    if (set_raw(l->master) != 0 || set_raw(l->slave) != 0) return -1;
    int flags = fcntl(l->master, F_GETFL);
    if (flags < 0 || fcntl(l->master, F_SETFL, flags | O_NONBLOCK) != 0) return -1;
    fin_frame_decoder_init(&l->scanner);
    return 0;
}

void host_link_close(host_link_t *l)
{
    if (l->slave >= 0) close(l->slave);
    if (l->master >= 0) close(l->master);
    l->slave = l->master = -1;
}

static void compact(host_link_t *l)
{
    if (l->consumed == 0) return;
    memmove(l->in, l->in + l->consumed, l->in_len - l->consumed);
    l->in_len -= l->consumed;
    l->released -= l->consumed;
    l->scanned -= l->consumed;
    l->consumed = 0;
}

int host_link_pull(host_link_t *l, int timeout_ms)
{
    if (l->closed) return -1;
    if (timeout_ms != 0) {
        struct pollfd p = {.fd = l->master, .events = POLLIN};
        int r = poll(&p, 1, timeout_ms);
        if (r == 0) return 0;
        if (r < 0) return errno == EINTR ? 0 : -1;
    }
    if (l->in_len == sizeof l->in) compact(l);
    if (l->in_len == sizeof l->in) return 0; /* the core is not reading: leave the rest in the pty */
    ssize_t n = read(l->master, l->in + l->in_len, sizeof l->in - l->in_len);
    if (n > 0) {
        l->in_len += (size_t)n;
        if (l->slave >= 0) { /* the host is here: from now on its close shows up as EIO */
            close(l->slave);
            l->slave = -1;
        }
        return (int)n;
    }
    if (n == 0 || (errno != EAGAIN && errno != EINTR)) {
        l->closed = true;
        return -1;
    }
    return 0;
}

int host_link_release_next(host_link_t *l)
{
    while (l->scanned < l->in_len) {
        fin_status_t st = fin_frame_decoder_feed(&l->scanner, l->in[l->scanned++], &l->frame, &l->frame_seq);
        if (st == FIN_OK || st == FIN_ERR_TYPE || st == FIN_ERR_LENGTH) {
            l->frame_start = l->released;
            l->released = l->scanned;
            return st == FIN_OK ? l->frame.type : 0;
        }
    }
    return -1;
}

void host_link_cut_frame(host_link_t *l)
{
    size_t n = l->released - l->frame_start;
    if (n == 0 || l->consumed > l->frame_start) return;
    memmove(l->in + l->frame_start, l->in + l->released, l->in_len - l->released);
    l->in_len -= n;
    l->scanned -= n;
    l->released = l->frame_start;
}

void host_link_release_all(host_link_t *l)
{
    while (l->scanned < l->in_len) {
        fin_msg_t msg;
        uint8_t seq;
        fin_frame_decoder_feed(&l->scanner, l->in[l->scanned++], &msg, &seq);
    }
    l->released = l->in_len;
}

size_t host_link_read(void *ctx, uint8_t *buf, size_t cap)
{
    host_link_t *l = ctx;
    size_t n = l->released - l->consumed;
    if (n > cap) n = cap;
    memcpy(buf, l->in + l->consumed, n);
    l->consumed += n;
    if (l->consumed == l->in_len) l->consumed = l->in_len = l->released = l->scanned = 0;
    return n;
}

size_t host_link_write(void *ctx, const uint8_t *buf, size_t len)
{
    host_link_t *l = ctx;
    size_t done = 0;
    while (done < len && !l->closed) {
        ssize_t n = write(l->master, buf + done, len - done);
        if (n > 0) {
            done += (size_t)n;
            continue;
        }
        if (n < 0 && errno == EINTR) continue;
        if (n < 0 && errno != EAGAIN) {
            l->closed = true;
            break;
        }
        if (!l->blocking_writes) break; /* real time: the core keeps the rest, or drops and counts samples */
        /* lockstep: simulated time stands still until the host takes the bytes (or closes its end) */
        struct pollfd p = {.fd = l->master, .events = POLLOUT};
        int r = poll(&p, 1, -1);
        if ((r < 0 && errno != EINTR) || (r > 0 && (p.revents & (POLLHUP | POLLERR)) && !(p.revents & POLLOUT))) {
            l->closed = true;
            break;
        }
        l->write_waits++;
    }
    return done;
}
