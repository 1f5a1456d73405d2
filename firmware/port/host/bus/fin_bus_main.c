/* fin-bus: several simulated fin nodes (real core + own plant each) on one CAN bus, served as an slcan adapter. */
#define _DEFAULT_SOURCE
#include <errno.h>
#include <getopt.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

#include "bus_node.h"
#include "can_slcan.h"

#ifndef FIN_SIM_MATERIALS_DIR
#define FIN_SIM_MATERIALS_DIR "sim/materials"
#endif

#define BUS_MAX_NODES 8

static bus_node_t g_nodes[BUS_MAX_NODES]; /* large: static storage */
static int g_count;
static slcan_t g_slcan;

static void usage(FILE *f)
{
    fprintf(f, "usage: fin-bus --node ID:MATERIAL[:SEED] [--node ...] [--fd] [--speed X|max] [--materials-dir DIR]"
               " [--grace-ms MS] [--window-blocks N]\n"
               "  one process, one CAN bus, up to %d fin nodes (ids 1..%u); prints PORT /dev/pts/N (an slcan"
               " adapter)\n", BUS_MAX_NODES, FIN_CAN_MAX_NODE);
}

typedef struct {
    const char *spec[BUS_MAX_NODES];
    int count;
    const char *materials_dir;
    bool fd;
    double speed;
    int grace_ms, window_blocks;
} bus_opts_t;

static int parse_args(int argc, char **argv, bus_opts_t *o)
{
    static const struct option opts[] = {
        {"node", required_argument, 0, 'n'},     {"fd", no_argument, 0, 'f'},
        {"speed", required_argument, 0, 'x'},    {"materials-dir", required_argument, 0, 'd'},
        {"grace-ms", required_argument, 0, 'g'}, {"window-blocks", required_argument, 0, 'w'},
        {"help", no_argument, 0, 'h'},           {0, 0, 0, 0}};
    *o = (bus_opts_t){{0}, 0, FIN_SIM_MATERIALS_DIR, false, 0.0, 2000, 0};
    int c;
    char *end = NULL;
    while ((c = getopt_long(argc, argv, "n:fx:d:g:w:h", opts, NULL)) != -1) {
        switch (c) {
        case 'n':
            if (o->count == BUS_MAX_NODES) { fprintf(stderr, "fin-bus: at most %d nodes\n", BUS_MAX_NODES); return 2; }
            o->spec[o->count++] = optarg;
            break;
        case 'f': o->fd = true; break;
        case 'x':
            if (strcmp(optarg, "max") == 0) o->speed = 0.0;
            else if ((o->speed = strtod(optarg, &end)) <= 0.0 || *end) goto bad;
            break;
        case 'd': o->materials_dir = optarg; break;
        case 'g': o->grace_ms = (int)strtol(optarg, &end, 10); if (*end || o->grace_ms < 1) goto bad; break;
        case 'w': o->window_blocks = (int)strtol(optarg, &end, 10); if (*end || o->window_blocks < 1) goto bad; break;
        case 'h': usage(stdout); exit(0);
        default: usage(stderr); return 2;
        }
    }
    if (o->count == 0) { fprintf(stderr, "fin-bus: at least one --node ID:MATERIAL is required\n"); return 2; }
    return 0;
bad:
    fprintf(stderr, "fin-bus: bad option value %s\n", argv[optind - 1]);
    return 2;
}

/* "ID:MATERIAL[:SEED]" -> a node. */
static int add_node(const bus_opts_t *o, const char *spec)
{
    char buf[128];
    snprintf(buf, sizeof buf, "%s", spec);
    char *material = strchr(buf, ':');
    if (material == NULL) { fprintf(stderr, "fin-bus: --node %s: want ID:MATERIAL[:SEED]\n", spec); return 2; }
    *material++ = '\0';
    char *seed_s = strchr(material, ':');
    uint64_t seed = 1;
    char *end = NULL;
    if (seed_s != NULL) {
        *seed_s++ = '\0';
        seed = strtoull(seed_s, &end, 0);
        if (*end) { fprintf(stderr, "fin-bus: --node %s: bad seed\n", spec); return 2; }
    }
    long id = strtol(buf, &end, 10);
    if (*end || id < 1 || id > (long)FIN_CAN_MAX_NODE) {
        fprintf(stderr, "fin-bus: --node %s: id must be 1..%u\n", spec, FIN_CAN_MAX_NODE);
        return 2;
    }
    for (int i = 0; i < g_count; i++)
        if (g_nodes[i].id == (uint8_t)id) { fprintf(stderr, "fin-bus: node id %ld given twice\n", id); return 2; }
    char path[1024];
    snprintf(path, sizeof path, "%s/%s.toml", o->materials_dir, material);
    FILE *f = fopen(path, "r");
    if (f == NULL) {
        fprintf(stderr, "fin-bus: unknown material '%s' (no %s)\n", material, path);
        return 2;
    }
    fclose(f);
    if (bus_node_init(&g_nodes[g_count], (uint8_t)id, o->materials_dir, material, seed, o->fd, o->speed,
                      o->grace_ms, o->window_blocks) != 0)
        return 2;
    g_count++;
    return 0;
}

/* A frame the host transmitted: to its node, or to every node for the broadcast id; device-direction ignored. */
static void route(void *ctx, const fin_port_can_frame_t *f)
{
    (void)ctx;
    fin_can_id_t id;
    fin_can_parse_id(f->id, &id);
    if (id.type >= 0x80u) return;
    for (int i = 0; i < g_count; i++)
        if (id.node == FIN_CAN_BROADCAST_NODE || id.node == g_nodes[i].id) bus_node_deliver(&g_nodes[i], f);
}

/* Arbitration: while the adapter has room, the pending frame with the lowest identifier goes on the wire. */
static bool arbitrate(void)
{
    bool moved = false;
    while (slcan_out_space(&g_slcan) > SLCAN_LINE_MAX && g_slcan.open) {
        bus_node_t *win = NULL;
        for (int i = 0; i < g_count; i++) {
            const fin_port_can_frame_t *f = bus_node_tx_peek(&g_nodes[i]);
            if (f != NULL && (win == NULL || f->id < bus_node_tx_peek(win)->id)) win = &g_nodes[i];
        }
        if (win == NULL || !slcan_put_frame(&g_slcan, bus_node_tx_peek(win))) break;
        bus_node_tx_pop(win);
        moved = true;
    }
    return moved;
}

static int64_t wall_ms(void)
{
    struct timespec t;
    clock_gettime(CLOCK_MONOTONIC, &t);
    return (int64_t)t.tv_sec * 1000 + t.tv_nsec / 1000000;
}

int main(int argc, char **argv)
{
    bus_opts_t o;
    int rc = parse_args(argc, argv, &o);
    if (rc) return rc;
    for (int i = 0; i < o.count; i++)
        if ((rc = add_node(&o, o.spec[i])) != 0) return rc;
    if (slcan_open(&g_slcan) != 0) {
        fprintf(stderr, "fin-bus: openpty failed: %s\n", strerror(errno));
        return 1;
    }
    printf("PORT %s\n", g_slcan.slave_path);
    for (int i = 0; i < g_count; i++) printf("NODE %u %s\n", (unsigned)g_nodes[i].id, g_nodes[i].material);
    fflush(stdout);
    int wait_ms = 0;
    for (;;) {
        if (slcan_service(&g_slcan, wait_ms, route, NULL) < 0) break;
        bool busy = false;
        int64_t now = wall_ms();
        if (g_slcan.open)
            for (int i = 0; i < g_count; i++) busy |= bus_node_run(&g_nodes[i], 200, now);
        busy |= arbitrate();
        wait_ms = busy ? 0 : 2;
    }
    slcan_close(&g_slcan);
    return 0;
}
