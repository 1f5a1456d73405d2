/* Host port serial link: a pseudo-terminal master feeding the lockstep input buffer (host_input.h). */
#define _DEFAULT_SOURCE
#include "host_link.h"

#include <errno.h>
#include <fcntl.h>
#include <poll.h>
#include <pty.h>
#include <stdio.h>
#include <string.h>
#include <sys/stat.h>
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
    host_input_init(&l->input);
    /* a parent that started us with a pipe on stdin (bench/transport/child.py) is watched through it: its exit,
       however it dies, closes the pipe, which is how a host that vanished before its first byte is noticed */
    struct stat st;
    l->watch_fd = (fstat(STDIN_FILENO, &st) == 0 && S_ISFIFO(st.st_mode)) ? STDIN_FILENO : -1;
    return 0;
}

/* Before the host's first byte our own slave fd hides its close from the master: the parent's pipe says instead.
   poll with events 0 reports only POLLHUP/POLLERR/POLLNVAL, so nothing is read from stdin. */
static bool parent_gone(const host_link_t *l, int timeout_ms)
{
    if (l->slave < 0 || l->watch_fd < 0) return false;
    struct pollfd p = {.fd = l->watch_fd, .events = 0};
    return poll(&p, 1, timeout_ms) > 0 && (p.revents & (POLLHUP | POLLERR | POLLNVAL));
}

void host_link_close(host_link_t *l)
{
    if (l->slave >= 0) close(l->slave);
    if (l->master >= 0) close(l->master);
    l->slave = l->master = -1;
}

int host_link_pull(host_link_t *l, int timeout_ms)
{
    if (l->closed) return -1;
    if (timeout_ms != 0) {
        struct pollfd p[2] = {{.fd = l->master, .events = POLLIN}, {.fd = l->watch_fd, .events = 0}};
        nfds_t n = (l->slave >= 0 && l->watch_fd >= 0) ? 2 : 1;
        int r = poll(p, n, timeout_ms);
        if (r == 0) return 0;
        if (r < 0) return errno == EINTR ? 0 : -1;
        if (n == 2 && (p[1].revents & (POLLHUP | POLLERR | POLLNVAL)) && !(p[0].revents & POLLIN)) {
            l->closed = true; /* the parent is gone and never wrote: nobody will */
            return -1;
        }
    } else if (parent_gone(l, 0)) {
        l->closed = true;
        return -1;
    }
    host_input_t *b = &l->input;
    size_t space = host_input_space(b);
    if (space == 0) return 0; /* the core is not reading: leave the rest in the pty */
    ssize_t n = read(l->master, b->in + b->in_len, space);
    if (n > 0) {
        b->in_len += (size_t)n;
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
        int r = poll(&p, 1, l->slave >= 0 && l->watch_fd >= 0 ? 200 : -1);
        if (r == 0 && parent_gone(l, 0)) {
            l->closed = true;
            break;
        }
        if ((r < 0 && errno != EINTR) || (r > 0 && (p.revents & (POLLHUP | POLLERR)) && !(p.revents & POLLOUT))) {
            l->closed = true;
            break;
        }
        l->write_waits++;
    }
    return done;
}
