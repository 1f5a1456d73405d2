/* slcan on a pty: LAWICEL commands (O L C S s Y V N F Z), T/B/D/t frames in, T/B frames out. */
#define _DEFAULT_SOURCE
#include "can_slcan.h"

#include <errno.h>
#include <fcntl.h>
#include <poll.h>
#include <pty.h>
#include <stdio.h>
#include <string.h>
#include <termios.h>
#include <unistd.h>

static const uint8_t k_fd_len[16] = {0, 1, 2, 3, 4, 5, 6, 7, 8, 12, 16, 20, 24, 32, 48, 64};

static int set_raw(int fd)
{
    struct termios t;
    if (tcgetattr(fd, &t) != 0) return -1;
    cfmakeraw(&t);
    return tcsetattr(fd, TCSANOW, &t);
}

int slcan_open(slcan_t *s)
{
    memset(s, 0, sizeof *s);
    if (openpty(&s->master, &s->slave, s->slave_path, NULL, NULL) != 0) return -1;
    if (set_raw(s->master) != 0 || set_raw(s->slave) != 0) return -1;
    int flags = fcntl(s->master, F_GETFL);
    if (flags < 0 || fcntl(s->master, F_SETFL, flags | O_NONBLOCK) != 0) return -1;
    return 0;
}

void slcan_close(slcan_t *s)
{
    if (s->slave >= 0) close(s->slave);
    if (s->master >= 0) close(s->master);
    s->slave = s->master = -1;
}

static void put(slcan_t *s, const char *text)
{
    size_t n = strlen(text);
    if (s->out_len + n <= sizeof s->out) {
        memcpy(s->out + s->out_len, text, n);
        s->out_len += n;
    }
}

size_t slcan_out_space(const slcan_t *s) { return sizeof s->out - s->out_len; }

bool slcan_put_frame(slcan_t *s, const fin_port_can_frame_t *f)
{
    char line[SLCAN_LINE_MAX];
    bool fd = (f->flags & FIN_PORT_CAN_FD) != 0u;
    unsigned dlc = 0;
    while (dlc < 15u && k_fd_len[dlc] < f->len) dlc++;
    int n = snprintf(line, sizeof line, "%c%08X%X", fd ? 'B' : 'T', (unsigned)f->id, fd ? dlc : (unsigned)f->len);
    for (size_t i = 0; i < f->len && n > 0 && (size_t)n + 3 < sizeof line; i++)
        n += snprintf(line + n, sizeof line - (size_t)n, "%02X", f->data[i]);
    line[n++] = '\r';
    if (s->out_len + (size_t)n > sizeof s->out) return false;
    memcpy(s->out + s->out_len, line, (size_t)n);
    s->out_len += (size_t)n;
    s->frames_out++;
    return true;
}

static int hexval(char c)
{
    if (c >= '0' && c <= '9') return c - '0';
    if (c >= 'a' && c <= 'f') return c - 'a' + 10;
    if (c >= 'A' && c <= 'F') return c - 'A' + 10;
    return -1;
}

/* Parses a T/D/B line (extended id; t/d/b standard ids are accepted and ignored by the mapping's routing). */
static bool parse_frame(const char *l, size_t n, fin_port_can_frame_t *f)
{
    bool ext = l[0] == 'T' || l[0] == 'D' || l[0] == 'B';
    bool fd = l[0] == 'd' || l[0] == 'D' || l[0] == 'b' || l[0] == 'B';
    size_t idn = ext ? 8u : 3u;
    if (n < 1u + idn + 1u) return false;
    uint32_t id = 0;
    for (size_t i = 1; i <= idn; i++) {
        int v = hexval(l[i]);
        if (v < 0) return false;
        id = id << 4 | (uint32_t)v;
    }
    int dlc = hexval(l[1 + idn]);
    if (dlc < 0 || (!fd && dlc > 8)) return false;
    size_t len = fd ? k_fd_len[dlc] : (size_t)dlc;
    if (n != 2u + idn + 2u * len) return false;
    memset(f, 0, sizeof *f);
    f->id = ext ? id : (id | 0x80000000u); /* standard ids marked: no mapping frame has bit 31 */
    f->len = (uint8_t)len;
    f->flags = fd ? FIN_PORT_CAN_FD : 0u;
    for (size_t i = 0; i < len; i++) {
        int hi = hexval(l[2 + idn + 2 * i]), lo = hexval(l[3 + idn + 2 * i]);
        if (hi < 0 || lo < 0) return false;
        f->data[i] = (uint8_t)(hi << 4 | lo);
    }
    return true;
}

static void handle_line(slcan_t *s, slcan_frame_fn fn, void *ctx)
{
    const char *l = s->line;
    size_t n = s->line_len;
    if (n == 0u) return;
    fin_port_can_frame_t f;
    switch (l[0]) {
    case 'O': case 'L': s->open = true; put(s, "\r"); break;
    case 'C': s->open = false; put(s, "\r"); break;
    case 'S': case 's': case 'Y': case 'Z': case 'X': case 'M': case 'm': put(s, "\r"); break;
    case 'V': put(s, "V1013\r"); break;
    case 'N': put(s, "NFBUS\r"); break;
    case 'F': put(s, "F00\r"); break;
    case 't': case 'T': case 'd': case 'D': case 'b': case 'B':
        if (!s->open || !parse_frame(l, n, &f)) {
            s->bad_lines++;
            put(s, "\a");
            break;
        }
        s->frames_in++;
        if ((f.id & 0x80000000u) == 0u) fn(ctx, &f);
        break;
    default: s->bad_lines++; put(s, "\a"); break;
    }
}

int slcan_service(slcan_t *s, int timeout_ms, slcan_frame_fn fn, void *ctx)
{
    if (s->closed) return -1;
    struct pollfd p = {.fd = s->master, .events = (short)(POLLIN | (s->out_len ? POLLOUT : 0))};
    if (poll(&p, 1, timeout_ms) < 0 && errno != EINTR) return -1;
    char buf[4096];
    for (;;) {
        ssize_t r = read(s->master, buf, sizeof buf);
        if (r > 0) {
            if (s->slave >= 0) { /* the host is here: from now on its close shows up as EIO */
                close(s->slave);
                s->slave = -1;
            }
            for (ssize_t i = 0; i < r; i++) {
                char c = buf[i];
                if (c == '\r' || c == '\n') {
                    handle_line(s, fn, ctx);
                    s->line_len = 0;
                } else if (s->line_len < sizeof s->line - 1u) {
                    s->line[s->line_len++] = c;
                }
            }
            continue;
        }
        if (r == 0 || (errno != EAGAIN && errno != EINTR)) {
            s->closed = true;
            return -1;
        }
        break;
    }
    while (s->out_len > 0u) {
        ssize_t w = write(s->master, s->out, s->out_len);
        if (w <= 0) break;
        memmove(s->out, s->out + w, s->out_len - (size_t)w);
        s->out_len -= (size_t)w;
    }
    return 0;
}
