/* fin-pil: the processor-in-the-loop image. The firmware core and the simulated plant (sim/, the same sources as
 * fin-sim) compiled for the Cortex-M4F and run in QEMU (netduinoplus2), serving the protocol on USART2 in lockstep
 * as fin-sim does on its pty (firmware/README.md, "Processor in the loop"). At the port seam the plant takes the
 * place of the ADC and the PWM; time is the plant's simulated time, never the emulator's clock. */
#include <stdlib.h>
#include <string.h>

#include "fin_device.h"
#include "fin_fixture.h"
#include "fin_material_table.h"
#include "fin_plant.h"
#include "host_config.h"
#include "host_fixture.h"
#include "host_input.h"
#include "host_truth.h"
#include "mcu_clock.h"
#include "mcu_fault.h"
#include "mcu_fault_event.h"
#include "mcu_uart.h"
#include "pil_budget.h"
#include "pil_semihost.h"
#include "stm32f4_regs.h"

#ifndef FIN_BUILD_ID
#define FIN_BUILD_ID "fin-pil-dev"
#endif
#define PIL_BAUD 1000000u

int main(void);
void SysTick_Handler(void);
void pil_budget_systick(void);

typedef struct {
    const char *material;
    uint64_t seed;
    int grace_ms;                /* wall-clock wait for a frame at a horizon point in a session (fin-sim's) */
    int window_blocks;           /* 0: as many blocks as fit in 80 % of the watchdog time */
    int board_truth;             /* print the board's true gains, offsets and cross-talk (exact bits) and exit */
    int budget;                  /* measure instructions and stack per region (run under -icount shift=0) */
    const char *inject;          /* fault-injection build only: "hardfault" or "stack" when the first gait starts */
} pil_opts_t;

typedef struct {
    uint64_t t_us;
    fin_plant_t plant;
    fin_fixture_t fixture;
    host_input_t input;
} pil_sim_t;

static pil_sim_t g_sim;
static fin_device_t g_dev;
static pil_budget_t g_budget;
static uint64_t g_excluded_ticks;  /* port callbacks (plant, serial) inside a measured poll */

void SysTick_Handler(void) { pil_budget_systick(); }

static void fail(const char *what, const char *detail)
{
    pil_line_t l = {{0}, 0};
    pil_line_str(&l, "fin-pil: ");
    pil_line_str(&l, what);
    pil_line_str(&l, detail);
    pil_line_flush(&l);
    pil_semihost_exit(PIL_EXIT_USAGE);
}

/* ---------------------------------------------------------------- the port: the plant at the seam */

static uint64_t port_now(void *ctx) { return ((pil_sim_t *)ctx)->t_us; }

static fin_status_t port_drive(void *ctx, float vs, float vp)
{
    return fin_plant_set_drive(&((pil_sim_t *)ctx)->plant, vs, vp);
}

static fin_status_t port_adc(void *ctx, uint16_t out[FIN_PORT_ADC_CHANNELS])
{
    pil_sim_t *s = ctx;
    if (!g_budget.on) return fin_fixture_read_adc(&s->fixture, &s->plant, out);
    uint64_t t0 = pil_budget_ticks();
    fin_status_t st = fin_fixture_read_adc(&s->fixture, &s->plant, out);
    uint64_t dt = pil_budget_ticks() - t0;
    g_excluded_ticks += dt;
    pil_budget_add(&g_budget, PIL_BUDGET_PLANT_ADC, pil_budget_instr(&g_budget, dt));
    return st;
}

static size_t port_read(void *ctx, uint8_t *b, size_t n) { return host_input_read(&((pil_sim_t *)ctx)->input, b, n); }

/* Lockstep never drops: the bytes go out before simulated time moves on (QEMU's USART writes synchronously). */
static size_t port_write(void *ctx, const uint8_t *b, size_t n)
{
    (void)ctx;
    uint64_t t0 = g_budget.on ? pil_budget_ticks() : 0;
    size_t done = 0;
    while (done < n) {
        done += mcu_uart_write(b + done, n - done);
        mcu_uart_poll();
    }
    while (mcu_uart_tx_pending()) mcu_uart_poll();
    if (g_budget.on) {
        g_excluded_ticks += pil_budget_ticks() - t0;
        g_budget.tx_bytes += (uint32_t)n;
    }
    return n;
}

/* ---------------------------------------------------------------- host input, wall clock */

static uint32_t wall_ms(void) { return pil_semihost_clock_cs() * 10u; }

/* Moves what USART2 received into the lockstep buffer; returns the bytes moved. */
static size_t pull(void)
{
    uint8_t buf[64];
    size_t moved = 0, space;
    while ((space = host_input_space(&g_sim.input)) > 0) {
        size_t n = mcu_uart_read(buf, space < sizeof buf ? space : sizeof buf);
        if (n == 0) break;
        host_input_append(&g_sim.input, buf, n);
        moved += n;
    }
    return moved;
}

/* Sleeps until an interrupt (a received byte or SysTick), unless a byte is already waiting. */
static void idle(void)
{
    __asm volatile("cpsid i" ::: "memory");
    if (mcu_uart_rx_pending() == 0) __asm volatile("wfi");
    __asm volatile("cpsie i" ::: "memory");
}

/* fin-sim's wait_frame: the next complete frame released (its type, 0 for one the core NACKs), or -1 when none came
   within grace_ms (-1: wait forever). */
static int wait_frame(int grace_ms)
{
    uint32_t t0 = grace_ms >= 0 ? wall_ms() : 0;
    for (;;) {
        int type = host_input_release_next(&g_sim.input);
        if (type >= 0) return type;
        if (grace_ms >= 0 && wall_ms() - t0 >= (uint32_t)grace_ms) return -1;
        if (pull() == 0) {
            if (host_input_full(&g_sim.input)) { /* a full buffer without a frame end: the garbage goes to the core */
                host_input_release_all(&g_sim.input);
                return 0;
            }
            idle();
        }
    }
}

/* fin-sim's horizon: time stands still while the host's frames are applied one by one, until a HEARTBEAT. */
static int horizon(bool session, int grace_ms)
{
    for (;;) {
        int type = wait_frame(session ? grace_ms : -1);
        if (type < 0) return 0;
        if (type == FIN_MSG_HEARTBEAT) return 1;
        if (type == FIN_MSG_SIM_FIXTURE) host_fixture_take(&g_sim.input, &g_dev, &g_sim.fixture, &g_sim.plant);
        fin_device_poll(&g_dev);
        fin_device_info_t info;
        fin_device_get_info(&g_dev, &info);
        if (!session && info.session) return 1;
    }
}

static void release_input(void)
{
    bool any = false;
    int type;
    while ((type = host_input_release_next(&g_sim.input)) >= 0) {
        any = true;
        if (type == FIN_MSG_SIM_FIXTURE) host_fixture_take(&g_sim.input, &g_dev, &g_sim.fixture, &g_sim.plant);
    }
    if (!any && host_input_full(&g_sim.input)) host_input_release_all(&g_sim.input);
}

/* Free running (a silent host): simulated time follows the wall clock, as fin-sim --speed max does then. */
typedef struct {
    bool based;
    uint64_t t0_us;
    uint32_t wall0_ms;
} pace_t;

static void pace_wait(pace_t *p, uint64_t t_us, bool lockstep)
{
    if (lockstep) {
        p->based = false;
        return;
    }
    uint32_t now = wall_ms();
    uint64_t due_ms = (t_us - p->t0_us) / 1000u;
    if (!p->based || t_us < p->t0_us || (uint64_t)(now - p->wall0_ms) > due_ms + 100u) {
        p->based = true;
        p->t0_us = t_us;
        p->wall0_ms = now;
        return;
    }
    while ((uint64_t)(wall_ms() - p->wall0_ms) < due_ms) idle();
}

static int window_blocks(const pil_opts_t *o, const fin_device_info_t *info)
{
    if (o->window_blocks > 0) return o->window_blocks;
    uint64_t n = info->block_period_us ? info->watchdog_us * 4u / 5u / info->block_period_us : 1u;
    return n < 1u ? 1 : (n > 64u ? 64 : (int)n);
}

/* ---------------------------------------------------------------- faults */

static void on_fault(const mcu_fault_t *f)
{
    fin_plant_set_drive(&g_sim.plant, 0.0f, 0.0f); /* actuators off first */
    mcu_fault_event_send(&g_dev, g_sim.t_us);
    pil_line_t l = {{0}, 0};
    pil_line_str(&l, "fin-pil: FAULT exception=");
    pil_line_u32(&l, f->exception);
    pil_line_str(&l, " cfsr=");
    pil_line_hex(&l, f->cfsr);
    pil_line_str(&l, " hfsr=");
    pil_line_hex(&l, f->hfsr);
    pil_line_str(&l, " mmfar=");
    pil_line_hex(&l, f->mmfar);
    pil_line_str(&l, " bfar=");
    pil_line_hex(&l, f->bfar);
    pil_line_str(&l, " sp=");
    pil_line_hex(&l, f->sp);
    pil_line_str(&l, " exc_return=");
    pil_line_hex(&l, f->exc_return);
    if (f->frame_valid) {
        pil_line_str(&l, " pc=");
        pil_line_hex(&l, f->pc);
        pil_line_str(&l, " lr=");
        pil_line_hex(&l, f->lr);
        pil_line_str(&l, " xpsr=");
        pil_line_hex(&l, f->xpsr);
        pil_line_str(&l, " r0=");
        pil_line_hex(&l, f->r0);
    } else {
        pil_line_str(&l, " frame=lost (the stack pointer left RAM: stack overflow)");
    }
    pil_line_str(&l, " t_us=");
    pil_line_u64(&l, g_sim.t_us);
    pil_line_flush(&l);
    pil_semihost_exit(PIL_EXIT_FAULT);
}

#ifdef FIN_PIL_FAULT_INJECTION
static volatile uint32_t g_depth_limit = UINT32_MAX; /* volatile: the compiler cannot prove the recursion endless */

static uint32_t recurse(uint32_t depth)
{
    volatile uint32_t pad[16];
    pad[0] = depth;
    if (depth >= g_depth_limit) return pad[0];
    return recurse(depth + 1u) + pad[0];
}

static void inject(const char *kind)
{
    if (kind == NULL) return;
    if (strcmp(kind, "hardfault") == 0) (void)*(volatile uint32_t *)0x60000000u; /* nothing there: a bus error */
    if (strcmp(kind, "stack") == 0) (void)recurse(0);
}
#endif

/* ---------------------------------------------------------------- command line */

static char g_cmdline[256];

static uint64_t parse_u64(const char *s, const char *opt)
{
    char *end = NULL;
    unsigned long long v = strtoull(s, &end, 0);
    if (end == s || *end) fail("bad option value for ", opt);
    return (uint64_t)v;
}

static void parse_args(pil_opts_t *o)
{
    *o = (pil_opts_t){NULL, 1, 2000, 0, 0, 0, NULL};
    if (pil_semihost_cmdline(g_cmdline, sizeof g_cmdline) != 0) fail("no command line (semihosting off?)", "");
    char *argv[24];
    int argc = 0;
    for (char *p = g_cmdline; *p && argc < 24;) { /* split at spaces in place (strtok would pull in malloc) */
        while (*p == ' ') *p++ = '\0';
        if (*p) argv[argc++] = p;
        while (*p && *p != ' ') p++;
    }
    for (int i = 1; i < argc; i++) {
        const char *a = argv[i], *v = i + 1 < argc ? argv[i + 1] : NULL;
        if (strcmp(a, "--board-truth") == 0) { o->board_truth = 1; continue; }
        if (strcmp(a, "--budget") == 0) { o->budget = 1; continue; }
        if (v == NULL) fail("option needs a value: ", a);
        i++;
        if (strcmp(a, "--material") == 0) o->material = v;
        else if (strcmp(a, "--seed") == 0) o->seed = parse_u64(v, a);
        else if (strcmp(a, "--grace-ms") == 0) o->grace_ms = (int)parse_u64(v, a);
        else if (strcmp(a, "--window-blocks") == 0) o->window_blocks = (int)parse_u64(v, a);
#ifdef FIN_PIL_FAULT_INJECTION
        else if (strcmp(a, "--inject-fault") == 0) o->inject = v;
#endif
        else fail("unknown option ", a);
    }
    if (o->material == NULL) fail("--material is required", "");
    if (o->grace_ms < 1 || o->window_blocks < 0) fail("bad --grace-ms or --window-blocks", "");
}

static void unknown_material(const char *name)
{
    pil_line_t l = {{0}, 0};
    pil_line_str(&l, "fin-pil: unknown material '");
    pil_line_str(&l, name);
    pil_line_str(&l, "' (valid: ");
    for (unsigned i = 0; i < FIN_MATERIAL_TABLE_COUNT; i++) {
        pil_line_str(&l, i ? ", " : "");
        pil_line_str(&l, fin_material_table[i].name);
    }
    pil_line_str(&l, "; from the generated table firmware/sim/generated/fin_material_table.c)");
    pil_line_flush(&l);
    pil_semihost_exit(PIL_EXIT_USAGE);
}

/* --board-truth: the exact bits of the board's gains, offsets and cross-talk (tests compare them with fin-sim's). */
static void print_board(const fin_plant_t *p)
{
    pil_line_t l = {{0}, 0};
    const double *groups[3] = {p->sensors.gain, p->sensors.offset, &p->sensors.xtalk[0][0]};
    const int counts[3] = {FIN_SENSOR_CHANNELS, FIN_SENSOR_CHANNELS, 9};
    const char *names[3] = {"fin-pil: board gain", " offset_counts", " crosstalk"};
    for (int g = 0; g < 3; g++) {
        pil_line_str(&l, names[g]);
        for (int i = 0; i < counts[g]; i++) {
            uint64_t bits;
            memcpy(&bits, &groups[g][i], sizeof bits);
            pil_line_str(&l, i ? "," : "=");
            pil_line_hex64(&l, bits);
        }
    }
    pil_line_flush(&l);
}

/* ---------------------------------------------------------------- main */

static void measured_poll(void)
{
    if (!g_budget.on) {
        fin_device_poll(&g_dev);
        return;
    }
    fin_device_info_t before, after;
    fin_device_get_info(&g_dev, &before);
    uint64_t next_control = g_dev.next_control_us;
    uint32_t *sp;
    __asm volatile("mov %0, sp" : "=r"(sp));
    mcu_stack_repaint_below(sp);
    g_excluded_ticks = 0;
    uint64_t t0 = pil_budget_ticks();
    fin_device_poll(&g_dev);
    uint64_t dt = pil_budget_ticks() - t0 - g_excluded_ticks;
    uint32_t depth = mcu_stack_high_water(); /* the process stack in use at the deepest point of this poll */
    fin_device_get_info(&g_dev, &after);
    if (before.gait_active && after.gait_active && g_dev.next_control_us != next_control) {
        bool block = after.blocks_sent != before.blocks_sent;
        pil_budget_add(&g_budget, block ? PIL_BUDGET_CORE_BLOCK : PIL_BUDGET_CORE_STEP, pil_budget_instr(&g_budget, dt));
        if (depth > g_budget.core_stack_max) g_budget.core_stack_max = depth;
    }
}

int main(void)
{
    pil_opts_t o;
    mcu_fault_enable();
    mcu_fault_set_hook(on_fault);
    parse_args(&o);
    const fin_material_t *mat = fin_material_table_find(o.material);
    if (mat == NULL) unknown_material(o.material);
    if (fin_plant_init(&g_sim.plant, mat, o.seed) != FIN_OK) fail("plant init failed for ", o.material);
    if (o.board_truth) {
        print_board(&g_sim.plant);
        pil_semihost_exit(PIL_EXIT_OK);
    }
    fin_fixture_init(&g_sim.fixture, &g_sim.plant);
    host_input_init(&g_sim.input);
    mcu_clock_t clk;
    mcu_clock_init(&clk);
    mcu_uart_init(clk.pclk1_hz, PIL_BAUD);
    if (o.budget) pil_budget_init(&g_budget);
    else {
        SYST_RVR = clk.hclk_hz / 1000u - 1u; /* only wakes idle() up: time is the plant's */
        SYST_CVR = 0;
        SYST_CSR = 7u;
    }
    fin_device_config_t cfg;
    char id[32] = "pil-";
    strncat(id, mat->name, 12);
    host_config_device(mat, FIN_BUILD_ID, id, &cfg);
    fin_port_t port = {&g_sim, port_now, port_drive, port_adc, port_read, port_write};
    if (fin_device_init(&g_dev, &cfg, &port) != FIN_OK) fail("device init failed", "");
    pil_line_t l = {{0}, 0};
    pil_line_str(&l, "fin-pil: ready material=");
    pil_line_str(&l, mat->name);
    pil_line_str(&l, " seed=");
    pil_line_u64(&l, o.seed);
    pil_line_str(&l, " build=" FIN_BUILD_ID " sysclk_hz=");
    pil_line_u32(&l, clk.sysclk_hz);
    pil_line_str(&l, clk.fallback ? " clock=hsi-fallback" : " clock=pll");
    pil_line_flush(&l);

    pace_t pace = {false, 0, 0};
    host_truth_t truth;
    memset(&truth, 0, sizeof truth);
    bool lockstep = true, had_session = false, was_active = false;
    int credit = 0;
    fin_device_info_t info;
    fin_device_get_info(&g_dev, &info);
    uint32_t blocks_seen = info.blocks_sent, hb_seen = info.heartbeats;
    for (;;) {
        measured_poll();
        fin_device_get_info(&g_dev, &info);
        if (g_sim.t_us % g_dev.control_period_us == 0) {
            uint64_t t0 = g_budget.on ? pil_budget_ticks() : 0;
            host_truth_step(&truth, &g_dev, &info, &g_sim.plant);
            if (g_budget.on && info.gait_active)
                pil_budget_add(&g_budget, PIL_BUDGET_TRUTH, pil_budget_instr(&g_budget, pil_budget_ticks() - t0));
        }
        if (info.gait_active != was_active) {
#ifdef FIN_PIL_FAULT_INJECTION
            if (info.gait_active) inject(o.inject);
#endif
            if (!info.gait_active && g_budget.on) {
                pil_budget_report(&g_budget);
                pil_budget_clear(&g_budget);
            }
            was_active = info.gait_active;
        }
        if (!info.session) {
            horizon(false, o.grace_ms); /* before a session, time stands still */
            fin_device_get_info(&g_dev, &info);
        }
        if (info.session && !had_session) { /* a session opened: a fresh lockstep window */
            lockstep = true;
            credit = window_blocks(&o, &info);
            blocks_seen = info.blocks_sent;
        }
        if (info.session) {
            credit -= (int)(info.blocks_sent - blocks_seen);
            if (!lockstep && info.heartbeats != hb_seen) { /* the host is back: lockstep again */
                lockstep = true;
                credit = window_blocks(&o, &info);
            }
            while (lockstep && credit <= 0) {
                if (horizon(true, o.grace_ms)) credit++;
                else lockstep = false; /* a silent host: run on in real time (the watchdog counts) */
            }
            fin_device_get_info(&g_dev, &info);
            if (!lockstep) {
                pull();
                release_input();
            }
        }
        had_session = info.session;
        blocks_seen = info.blocks_sent;
        hb_seen = info.heartbeats;
        uint64_t t_next = info.next_due_us > g_sim.t_us ? info.next_due_us : g_sim.t_us + 1;
        uint64_t t0 = g_budget.on ? pil_budget_ticks() : 0;
        fin_fixture_step(&g_sim.fixture, &g_sim.plant, (double)(t_next - g_sim.t_us) * 1e-6);
        if (g_budget.on && info.gait_active)
            pil_budget_add(&g_budget, PIL_BUDGET_PLANT_STEP, pil_budget_instr(&g_budget, pil_budget_ticks() - t0));
        g_sim.t_us = t_next;
        pace_wait(&pace, g_sim.t_us, lockstep);
    }
}
