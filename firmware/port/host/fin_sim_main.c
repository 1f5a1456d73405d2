/* fin-sim: the real firmware core against the simulated plant, serving the protocol on a pseudo-terminal. */
#define _DEFAULT_SOURCE
#include <dirent.h>
#include <errno.h>
#include <getopt.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

#include "fin_device.h"
#include "fin_fixture.h"
#include "fin_plant.h"
#include "host_config.h"
#include "host_fixture.h"
#include "host_link.h"
#include "host_pace.h"
#include "host_truth.h"

#ifndef FIN_SIM_MATERIALS_DIR
#define FIN_SIM_MATERIALS_DIR "sim/materials"
#endif
#ifndef FIN_BUILD_ID
#define FIN_BUILD_ID "fin-sim-dev"
#endif

typedef struct {
    const char *material;
    const char *materials_dir;
    uint64_t seed;
    double speed;                /* 0 = as fast as possible */
    int grace_ms;                /* wall-clock wait for a heartbeat at a horizon point */
    int window_blocks;           /* SAMPLES blocks the simulation may run ahead of the host's heartbeats (0: auto) */
    bool board_truth;            /* print the board's true ADC gains and offsets (JSON) and exit: for tests */
    bool no_fixture;             /* SIM_FIXTURE goes to the core, which NACKs it as a real controller does */
} sim_opts_t;

typedef struct {
    uint64_t t_us;
    fin_plant_t plant;
    fin_fixture_t fixture;       /* SIM_FIXTURE: calibration poses and loads */
    host_link_t link;
} sim_t;

static sim_t g_sim; /* large (plant + buffers): static storage, reached only through the port's ctx */

static uint64_t port_now(void *ctx) { return ((sim_t *)ctx)->t_us; }
static fin_status_t port_drive(void *ctx, float vs, float vp) { return fin_plant_set_drive(&((sim_t *)ctx)->plant, vs, vp); }
static fin_status_t port_adc(void *ctx, uint16_t out[FIN_PORT_ADC_CHANNELS])
{
    sim_t *s = ctx;
    return fin_fixture_read_adc(&s->fixture, &s->plant, out);
}

static bool g_fixture_enabled = true; /* --no-fixture clears it */
static size_t port_read(void *ctx, uint8_t *b, size_t n) { return host_input_read(&((sim_t *)ctx)->link.input, b, n); }
static size_t port_write(void *ctx, const uint8_t *b, size_t n) { return host_link_write(&((sim_t *)ctx)->link, b, n); }

static void usage(FILE *f)
{
    fprintf(f, "usage: fin-sim --material NAME [--seed S] [--speed X|max] [--materials-dir DIR] [--grace-ms MS]"
               " [--window-blocks N] [--board-truth] [--no-fixture]\n");
}

/* Lists NAME for each NAME.toml in dir into buf (comma separated); returns whether `want` is among them. */
static int list_materials(const char *dir, const char *want, char *buf, size_t cap)
{
    DIR *d = opendir(dir);
    int found = 0;
    buf[0] = '\0';
    if (d == NULL) return 0;
    struct dirent *e;
    while ((e = readdir(d)) != NULL) {
        size_t n = strlen(e->d_name);
        if (n <= 5 || strcmp(e->d_name + n - 5, ".toml") != 0) continue;
        if (want != NULL && strlen(want) == n - 5 && strncmp(want, e->d_name, n - 5) == 0) found = 1;
        size_t used = strlen(buf);
        snprintf(buf + used, cap - used, "%s%.*s", used ? ", " : "", (int)(n - 5), e->d_name);
    }
    closedir(d);
    return found;
}

static int parse_args(int argc, char **argv, sim_opts_t *o)
{
    static const struct option opts[] = {
        {"material", required_argument, 0, 'm'}, {"seed", required_argument, 0, 's'},
        {"speed", required_argument, 0, 'x'},    {"materials-dir", required_argument, 0, 'd'},
        {"grace-ms", required_argument, 0, 'g'}, {"window-blocks", required_argument, 0, 'w'},
        {"board-truth", no_argument, 0, 'b'},    {"no-fixture", no_argument, 0, 'n'},
        {"help", no_argument, 0, 'h'},           {0, 0, 0, 0}};
    *o = (sim_opts_t){NULL, FIN_SIM_MATERIALS_DIR, 1, 0.0, 2000, 0, false, false};
    int c;
    char *end = NULL;
    while ((c = getopt_long(argc, argv, "m:s:x:d:g:w:bnh", opts, NULL)) != -1) {
        switch (c) {
        case 'm': o->material = optarg; break;
        case 's': o->seed = strtoull(optarg, &end, 0); if (*end) goto bad; break;
        case 'x':
            if (strcmp(optarg, "max") == 0) o->speed = 0.0;
            else if (!((o->speed = strtod(optarg, &end)) > 0.0) || !isfinite(o->speed) || *end) goto bad; /* nan */
            break;
        case 'd': o->materials_dir = optarg; break;
        case 'g': o->grace_ms = (int)strtol(optarg, &end, 10); if (*end || o->grace_ms < 1) goto bad; break;
        case 'w': o->window_blocks = (int)strtol(optarg, &end, 10); if (*end || o->window_blocks < 1) goto bad; break;
        case 'b': o->board_truth = true; break;
        case 'n': o->no_fixture = true; break;
        case 'h': usage(stdout); exit(0);
        default: usage(stderr); return 2;
        }
    }
    if (o->material == NULL) {
        fprintf(stderr, "fin-sim: --material is required\n");
        return 2;
    }
    return 0;
bad:
    fprintf(stderr, "fin-sim: bad option value %s\n", argv[optind - 1]);
    return 2;
}

static fin_status_t device_config(const fin_material_t *m, fin_device_config_t *cfg)
{
    char id[32];
    snprintf(id, sizeof id, "sim-%.12s", m->name);
    return host_config_device(m, FIN_BUILD_ID, id, cfg);
}

/* The lockstep window: as many blocks as fit in 80 % of the watchdog time, so the first heartbeat of a session
   (applied once the window is used up) still arrives before the watchdog trips. */
static int window_blocks(const sim_opts_t *o, const fin_device_info_t *info)
{
    if (o->window_blocks > 0) return o->window_blocks;
    uint64_t n = info->block_period_us ? info->watchdog_us * 4u / 5u / info->block_period_us : 1u;
    return n < 1u ? 1 : (n > 64u ? 64 : (int)n);
}

/* Waits (up to grace_ms; -1 forever) for the next complete frame and releases the input up to it.
   Returns its type (0: one the core will NACK), or -1 when none came in time or the host closed. */
static int wait_frame(host_link_t *l, int grace_ms)
{
    struct timespec t0;
    clock_gettime(CLOCK_MONOTONIC, &t0);
    for (;;) {
        int type = host_input_release_next(&l->input);
        if (type >= 0) return type;
        int left = -1;
        if (grace_ms >= 0) {
            struct timespec t;
            clock_gettime(CLOCK_MONOTONIC, &t);
            long ms = (t.tv_sec - t0.tv_sec) * 1000 + (t.tv_nsec - t0.tv_nsec) / 1000000;
            if (ms >= grace_ms) return -1;
            left = grace_ms - (int)ms;
        }
        int got = host_link_pull(l, left);
        if (got < 0) return -1;
        if (got == 0 && host_input_full(&l->input)) { /* 64 KiB without a frame end: hand the garbage to the core */
            host_input_release_all(&l->input);
            return 0;
        }
    }
}

/* A horizon point: simulated time stands still while the host's frames are applied one by one (each command is
   answered at this very time) until a HEARTBEAT lets time advance by one more block. Before a session
   (no HELLO yet) it waits forever; in a session at most grace_ms for each frame. SIM_FIXTURE is fin-sim's own:
   taken out before the core sees it. Returns 0 when the host went quiet (the caller then runs on freely), 1 otherwise. */
static int horizon(fin_device_t *dev, sim_t *s, bool session, int grace_ms)
{
    for (;;) {
        int type = wait_frame(&s->link, session ? grace_ms : -1);
        if (type < 0) return 0;
        if (type == FIN_MSG_HEARTBEAT) return 1;
        if (type == FIN_MSG_SIM_FIXTURE && g_fixture_enabled)
            host_fixture_take(&s->link.input, dev, &s->fixture, &s->plant);
        fin_device_poll(dev); /* same simulated time: handles the frame, sends its answer */
        fin_device_info_t info;
        fin_device_get_info(dev, &info);
        if (!session && info.session) return 1;
    }
}

/* Free running: every complete frame the host sent so far goes to the core, SIM_FIXTURE to the fixture. */
static void release_input(fin_device_t *dev, sim_t *s)
{
    bool any = false;
    int type;
    while ((type = host_input_release_next(&s->link.input)) >= 0) {
        any = true;
        if (type == FIN_MSG_SIM_FIXTURE && g_fixture_enabled) host_fixture_take(&s->link.input, dev, &s->fixture, &s->plant);
    }
    if (!any && host_input_full(&s->link.input)) host_input_release_all(&s->link.input); /* 64 KiB without a frame */
}

/* --board-truth: the board's true gain (relative to nominal) and offset (counts) per ADC channel, as JSON. */
static void print_board(const fin_plant_t *p)
{
    printf("{\"gain\": [");
    for (int i = 0; i < FIN_SENSOR_CHANNELS; i++) printf("%s%.17g", i ? ", " : "", p->sensors.gain[i]);
    printf("], \"offset_counts\": [");
    for (int i = 0; i < FIN_SENSOR_CHANNELS; i++) printf("%s%.17g", i ? ", " : "", p->sensors.offset[i]);
    printf("], \"crosstalk\": [");
    for (int a = 0; a < 3; a++)
        for (int b = 0; b < 3; b++) printf("%s%.17g", a || b ? ", " : "", p->sensors.xtalk[a][b]);
    printf("]}\n");
}

int main(int argc, char **argv)
{
    sim_opts_t o;
    int rc = parse_args(argc, argv, &o);
    if (rc) return rc;
    char names[512], path[1024];
    if (!list_materials(o.materials_dir, o.material, names, sizeof names)) {
        fprintf(stderr, "fin-sim: unknown material '%s' (valid: %s; from %s)\n", o.material,
                names[0] ? names : "none found", o.materials_dir);
        return 2;
    }
    snprintf(path, sizeof path, "%s/%s.toml", o.materials_dir, o.material);
    static fin_material_t mat;
    if (fin_plant_load_material(path, &mat) != FIN_OK || fin_plant_init(&g_sim.plant, &mat, o.seed) != FIN_OK) {
        fprintf(stderr, "fin-sim: could not load material %s\n", path);
        return 2;
    }
    if (o.board_truth) {
        print_board(&g_sim.plant);
        return 0;
    }
    fin_fixture_init(&g_sim.fixture, &g_sim.plant);
    g_fixture_enabled = !o.no_fixture;
    if (host_link_open(&g_sim.link) != 0) {
        fprintf(stderr, "fin-sim: openpty failed: %s\n", strerror(errno));
        return 1;
    }
    static fin_device_t dev;
    fin_device_config_t cfg;
    device_config(&mat, &cfg);
    fin_port_t port = {&g_sim, port_now, port_drive, port_adc, port_read, port_write};
    if (fin_device_init(&dev, &cfg, &port) != FIN_OK) {
        fprintf(stderr, "fin-sim: device init failed\n");
        return 1;
    }
    printf("PORT %s\n", g_sim.link.slave_path);
    fflush(stdout);

    host_pace_t pace;
    host_pace_init(&pace, o.speed);
    host_truth_t truth = {0};
    /* --speed 1 is the board: real time, no waiting for heartbeats, output the host does not take is dropped and
       counted (STATUS.samples_dropped). Every other speed is lockstep and never drops a sample. */
    const bool realtime = o.speed == 1.0;
    bool lockstep = !realtime, had_session = false;
    int credit = 0;
    fin_device_info_t info;
    fin_device_get_info(&dev, &info);
    uint32_t blocks_seen = info.blocks_sent, hb_seen = info.heartbeats;
    while (!g_sim.link.closed) {
        fin_device_poll(&dev);
        fin_device_get_info(&dev, &info);
        if (g_sim.t_us % dev.control_period_us == 0) host_truth_step(&truth, &dev, &info, &g_sim.plant);
        if (!info.session) {
            horizon(&dev, &g_sim, false, o.grace_ms); /* before a session, time stands still */
            fin_device_get_info(&dev, &info);
        }
        if (info.session && !had_session && !realtime) { /* a session opened: a fresh lockstep window */
            lockstep = true;
            credit = window_blocks(&o, &info);
            blocks_seen = info.blocks_sent;
        }
        if (info.session) {
            credit -= (int)(info.blocks_sent - blocks_seen);
            if (!lockstep && !realtime && info.heartbeats != hb_seen) { /* the host is back: lockstep again */
                lockstep = true;
                credit = window_blocks(&o, &info);
            }
            while (lockstep && credit <= 0) {
                if (horizon(&dev, &g_sim, true, o.grace_ms)) credit++;
                else lockstep = false; /* a silent host: run on (the watchdog counts), still never dropping */
            }
            fin_device_get_info(&dev, &info);
            if (!lockstep) {
                host_link_pull(&g_sim.link, 0);
                release_input(&dev, &g_sim);
            }
            g_sim.link.blocking_writes = !realtime;
        }
        had_session = info.session;
        blocks_seen = info.blocks_sent;
        hb_seen = info.heartbeats;
        uint64_t t_next = info.next_due_us > g_sim.t_us ? info.next_due_us : g_sim.t_us + 1;
        fin_fixture_step(&g_sim.fixture, &g_sim.plant, (double)(t_next - g_sim.t_us) * 1e-6);
        g_sim.t_us = t_next;
        host_pace_wait(&pace, g_sim.t_us, lockstep);
    }
    host_link_close(&g_sim.link);
    return 0;
}
