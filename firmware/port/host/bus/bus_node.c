/* A fin node on fin-bus: fin-sim's lockstep (README "Time and pacing"), one node at a time, never blocking. */
#define _DEFAULT_SOURCE
#include "bus_node.h"

#include <stdio.h>
#include <string.h>
#include <time.h>

#include "host_config.h"

static uint64_t node_now(void *ctx) { return ((bus_node_t *)ctx)->t_us; }
static fin_status_t node_drive(void *ctx, float vs, float vp) { return fin_plant_set_drive(&((bus_node_t *)ctx)->plant, vs, vp); }
static fin_status_t node_adc(void *ctx, uint16_t out[FIN_PORT_ADC_CHANNELS]) { return fin_plant_read_adc(&((bus_node_t *)ctx)->plant, out); }

/* The device's serial pair is the node's CAN link. */
static size_t node_serial_read(void *ctx, uint8_t *b, size_t cap) { return fin_can_link_serial_read(&((bus_node_t *)ctx)->link, b, cap); }
static size_t node_serial_write(void *ctx, const uint8_t *b, size_t len) { return fin_can_link_serial_write(&((bus_node_t *)ctx)->link, b, len); }

/* CAN port of the node: reads only released host frames; writes into the node's transmit queue. */
static fin_status_t node_can_read(void *ctx, fin_port_can_frame_t *out)
{
    bus_node_t *n = ctx;
    if (n->rx_released == 0u) return FIN_PENDING;
    *out = n->rxq[n->rx_head];
    n->rx_head = (n->rx_head + 1u) % BUS_RXQ;
    n->rx_len--;
    n->rx_released--;
    n->rx_scanned--;
    return FIN_OK;
}

static fin_status_t node_can_write(void *ctx, const fin_port_can_frame_t *f)
{
    bus_node_t *n = ctx;
    if (n->tx_len == BUS_TXQ) return FIN_ERR_NOSPACE;
    n->txq[(n->tx_head + n->tx_len) % BUS_TXQ] = *f;
    n->tx_len++;
    return FIN_OK;
}

static void device_config(bus_node_t *n, fin_device_config_t *cfg)
{
    char id[32];
    snprintf(id, sizeof id, "n%02u-%.12s", (unsigned)(n->id % 100u), n->mat.name);
    (void)host_config_device(&n->mat, FIN_BUILD_ID, id, cfg);
}

int bus_node_init(bus_node_t *n, uint8_t id, const char *materials_dir, const char *material, uint64_t seed,
                  bool fd, double speed, int grace_ms, int window_blocks)
{
    memset(n, 0, sizeof *n);
    n->id = id;
    snprintf(n->material, sizeof n->material, "%s", material);
    char path[1024];
    snprintf(path, sizeof path, "%s/%s.toml", materials_dir, material);
    if (fin_plant_load_material(path, &n->mat) != FIN_OK || fin_plant_init(&n->plant, &n->mat, seed) != FIN_OK) {
        fprintf(stderr, "fin-bus: node %u: could not load material %s\n", (unsigned)id, path);
        return -1;
    }
    fin_port_can_t can = {n, node_now, node_can_read, node_can_write};
    if (fin_can_link_init(&n->link, &can, id, fd) != FIN_OK) {
        fprintf(stderr, "fin-bus: node id %u outside 1..%u\n", (unsigned)id, FIN_CAN_MAX_NODE);
        return -1;
    }
    fin_port_t port = {n, node_now, node_drive, node_adc, node_serial_read, node_serial_write};
    fin_device_config_t cfg;
    device_config(n, &cfg);
    if (fin_device_init(&n->dev, &cfg, &port) != FIN_OK) return -1;
    n->phase = NODE_RUN;
    n->lockstep = true;
    n->speed = speed;
    n->grace_ms = grace_ms;
    n->window_opt = window_blocks;
    n->wait_since_ms = -1;
    return 0;
}

bool bus_node_deliver(bus_node_t *n, const fin_port_can_frame_t *f)
{
    if (n->rx_len == BUS_RXQ) {
        n->rx_overflow++;
        return false;
    }
    n->rxq[(n->rx_head + n->rx_len) % BUS_RXQ] = *f;
    n->rx_len++;
    return true;
}

/* Releases queued host frames up to the end of the next complete message; returns its type, or -1 if none. */
static int release_next(bus_node_t *n)
{
    while (n->rx_scanned < n->rx_len) {
        const fin_port_can_frame_t *f = &n->rxq[(n->rx_head + n->rx_scanned) % BUS_RXQ];
        n->rx_scanned++;
        fin_can_id_t id;
        fin_can_parse_id(f->id, &id);
        if (id.last) {
            n->rx_released = n->rx_scanned;
            return id.type;
        }
    }
    return -1;
}

static void release_all(bus_node_t *n) { n->rx_released = n->rx_scanned = n->rx_len; }

static int window_blocks(const bus_node_t *n, const fin_device_info_t *info)
{
    if (n->window_opt > 0) return n->window_opt;
    uint64_t w = info->block_period_us ? info->watchdog_us * 4u / 5u / info->block_period_us : 1u;
    return w < 1u ? 1 : (w > 64u ? 64 : (int)w);
}

static int64_t wall_us(void)
{
    struct timespec t;
    clock_gettime(CLOCK_MONOTONIC, &t);
    return (int64_t)t.tv_sec * 1000000 + t.tv_nsec / 1000;
}

/* Wall-clock pacing without sleeping: whether simulated time t_us is due (X times real time; free running with
   speed 0 is real time, as fin-sim). A node more than 100 ms behind is rebased. */
static bool pace_due(bus_node_t *n)
{
    double speed = n->speed > 0.0 ? n->speed : (n->lockstep ? 0.0 : 1.0);
    if (speed <= 0.0) {
        n->paced = false;
        return true;
    }
    int64_t now = wall_us();
    double due = (double)(n->t_us - n->pace_t_us) / speed;
    if (!n->paced || (double)(now - n->pace_wall_us) - due > 100000.0) {
        n->paced = true;
        n->pace_wall_us = now;
        n->pace_t_us = n->t_us;
        return true;
    }
    return (double)(now - n->pace_wall_us) >= due;
}

/* Waits for the next host message (non-blocking): its type, -1 none yet, -2 none within the grace (in session). */
static int next_frame(bus_node_t *n, bool session, int64_t now_ms)
{
    int type = release_next(n);
    if (type >= 0) {
        n->wait_since_ms = -1;
        return type;
    }
    if (n->wait_since_ms < 0) n->wait_since_ms = now_ms;
    if (session && now_ms - n->wait_since_ms >= n->grace_ms) {
        n->wait_since_ms = -1;
        return -2;
    }
    return -1;
}

/* One pass of fin-sim's main loop from the point after the poll: session bookkeeping, then the horizon check. */
static void after_poll(bus_node_t *n, fin_device_info_t *info)
{
    if (info->session && !n->had_session) {
        n->lockstep = true;
        n->credit = window_blocks(n, info);
        n->blocks_seen = info->blocks_sent;
    }
    if (info->session) {
        n->credit -= (int)(info->blocks_sent - n->blocks_seen);
        n->blocks_seen = info->blocks_sent;
        if (!n->lockstep && info->heartbeats != n->hb_seen) {
            n->lockstep = true;
            n->credit = window_blocks(n, info);
        }
    }
    n->phase = (info->session && n->lockstep && n->credit <= 0) ? NODE_HORIZON : NODE_RUN;
}

/* Advances simulated time to the device's next due time (fin-sim's loop tail). */
static void advance(bus_node_t *n, const fin_device_info_t *info)
{
    if (!n->lockstep) release_all(n);
    n->had_session = info->session;
    n->blocks_seen = info->blocks_sent;
    n->hb_seen = info->heartbeats;
    uint64_t t_next = info->next_due_us > n->t_us ? info->next_due_us : n->t_us + 1u;
    fin_plant_step(&n->plant, (double)(t_next - n->t_us) * 1e-6);
    n->t_us = t_next;
}

bool bus_node_run(bus_node_t *n, int max_steps, int64_t now_ms)
{
    bool did = false;
    fin_device_info_t info;
    for (int steps = 0; steps < max_steps;) {
        fin_device_get_info(&n->dev, &info);
        if (n->phase == NODE_PRE || n->phase == NODE_HORIZON) {
            bool pre = n->phase == NODE_PRE;
            int type = next_frame(n, !pre, now_ms);
            if (type == -1) return did;
            did = true;
            if (type == -2) { /* the host went quiet: run on freely */
                n->lockstep = false;
                n->phase = NODE_RUN;
                advance(n, &info);
                continue;
            }
            if (type == FIN_MSG_HEARTBEAT) {
                if (pre) { n->phase = NODE_RUN; advance(n, &info); continue; }
                n->credit++;
                if (n->credit > 0) { n->phase = NODE_RUN; advance(n, &info); }
                continue;
            }
            fin_device_poll(&n->dev); /* same simulated time: handles the frame, sends its answer */
            fin_device_get_info(&n->dev, &info);
            if (pre && info.session) after_poll(n, &info);
            if (n->phase == NODE_RUN) advance(n, &info);
            continue;
        }
        if (n->lockstep && BUS_TXQ - n->tx_len < BUS_TX_ROOM) return did; /* wait for the bus */
        if (!pace_due(n)) return did;
        fin_device_poll(&n->dev);
        fin_device_get_info(&n->dev, &info);
        if (n->t_us % n->dev.control_period_us == 0u) host_truth_step(&n->truth, &n->dev, &info, &n->plant);
        did = true;
        steps++;
        if (!info.session) {
            n->phase = NODE_PRE; /* before a session, time stands still until the host speaks */
            continue;
        }
        after_poll(n, &info);
        if (n->phase == NODE_RUN) advance(n, &info);
    }
    return did;
}

const fin_port_can_frame_t *bus_node_tx_peek(const bus_node_t *n)
{
    return n->tx_len ? &n->txq[n->tx_head] : NULL;
}

void bus_node_tx_pop(bus_node_t *n)
{
    if (n->tx_len == 0u) return;
    n->tx_head = (n->tx_head + 1u) % BUS_TXQ;
    n->tx_len--;
}
