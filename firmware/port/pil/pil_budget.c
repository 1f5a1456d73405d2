/* The processor-in-the-loop image's budget meter: guest instructions per region (QEMU -icount, read through SysTick)
   and the process stack's high-water mark per region (painting). */
#include "pil_budget.h"

#include <string.h>

#include "mcu_fault.h"
#include "pil_semihost.h"
#include "stm32f4_regs.h"

static volatile uint32_t g_wraps;

void pil_budget_systick(void) { g_wraps++; }

uint64_t pil_budget_ticks(void)
{
    uint32_t w, cvr;
    do {
        w = g_wraps;
        cvr = SYST_CVR;
    } while (w != g_wraps);
    return ((uint64_t)w << 24) + (0xFFFFFFu - cvr);
}

static void known_loop(uint32_t n)
{
    /* exactly two instructions per iteration */
    __asm volatile("1: subs %0, %0, #1\n\tbne 1b" : "+r"(n)::"cc");
}

void pil_budget_init(pil_budget_t *b)
{
    memset(b, 0, sizeof *b);
    b->on = true;
    SYST_RVR = 0xFFFFFFu;
    SYST_CVR = 0;
    SYST_CSR = 7u; /* processor clock, interrupt (wrap count), enable */
    uint64_t t0 = pil_budget_ticks();
    known_loop(PIL_BUDGET_CALIB_INSTR / 2u);
    b->calib_ticks = pil_budget_ticks() - t0;
    if (b->calib_ticks == 0) b->calib_ticks = 1;
}

uint32_t pil_budget_instr(const pil_budget_t *b, uint64_t ticks)
{
    return (uint32_t)((ticks * PIL_BUDGET_CALIB_INSTR + b->calib_ticks / 2u) / b->calib_ticks);
}

void pil_budget_add(pil_budget_t *b, pil_budget_region_t r, uint32_t instr)
{
    pil_budget_stat_t *s = &b->stat[r];
    s->n++;
    s->sum += instr;
    if (instr > s->max) s->max = instr;
}

void pil_budget_clear(pil_budget_t *b)
{
    memset(b->stat, 0, sizeof b->stat);
    b->core_stack_max = 0;
    b->tx_bytes = 0;
}

void pil_budget_report(const pil_budget_t *b)
{
    static const char *const names[PIL_BUDGET_REGIONS] = {"core_step", "core_block", "plant_adc", "plant_step",
                                                          "truth"};
    pil_line_t l = {{0}, 0};
    pil_line_str(&l, "fin-pil: budget");
    for (int r = 0; r < PIL_BUDGET_REGIONS; r++) {
        const pil_budget_stat_t *s = &b->stat[r];
        pil_line_str(&l, " ");
        pil_line_str(&l, names[r]);
        pil_line_str(&l, "=");
        pil_line_u32(&l, s->n);
        pil_line_str(&l, "/");
        pil_line_u64(&l, s->n ? (s->sum + s->n / 2u) / s->n : 0u);
        pil_line_str(&l, "/");
        pil_line_u32(&l, s->max);
    }
    pil_line_str(&l, " tx_bytes=");
    pil_line_u32(&l, b->tx_bytes);
    pil_line_str(&l, " core_stack=");
    pil_line_u32(&l, b->core_stack_max);
    pil_line_str(&l, " stack_hw=");
    pil_line_u32(&l, mcu_stack_high_water());
    pil_line_str(&l, "/");
    pil_line_u32(&l, mcu_stack_reserved());
    pil_line_str(&l, " handler_stack_hw=");
    pil_line_u32(&l, mcu_handler_stack_high_water());
    pil_line_str(&l, "/");
    pil_line_u32(&l, mcu_handler_stack_reserved());
    pil_line_str(&l, " calib_ticks=");
    pil_line_u64(&l, b->calib_ticks);
    pil_line_flush(&l);
}
