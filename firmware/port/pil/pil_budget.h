/* The processor-in-the-loop image's budget meter: guest instructions per region (QEMU -icount, read through SysTick)
   and the process stack's high-water mark per region (painting). */
#ifndef PIL_BUDGET_H
#define PIL_BUDGET_H

#include <stdbool.h>
#include <stdint.h>

typedef enum {
    PIL_BUDGET_CORE_STEP = 0,   /* fin_device_poll with a control step (and a sample), no SAMPLES block queued */
    PIL_BUDGET_CORE_BLOCK,      /* the same poll when it also queued a SAMPLES block (encode, CRC, COBS) */
    PIL_BUDGET_PLANT_ADC,       /* the plant's sensor board sampled (the port's read_adc) */
    PIL_BUDGET_PLANT_STEP,      /* the plant advanced by one control period (fin_fixture_step) */
    PIL_BUDGET_TRUTH,           /* SIM_TRUTH accumulation (host_truth_step) */
    PIL_BUDGET_REGIONS
} pil_budget_region_t;

typedef struct {
    uint32_t n;
    uint64_t sum;
    uint32_t max;
} pil_budget_stat_t;

typedef struct {
    bool on;
    uint64_t calib_ticks;        /* SysTick ticks for PIL_BUDGET_CALIB_INSTR instructions */
    pil_budget_stat_t stat[PIL_BUDGET_REGIONS];
    uint32_t core_stack_max;     /* deepest process stack seen inside fin_device_poll (bytes below its caller's sp) */
    uint32_t tx_bytes;           /* bytes the core handed to the serial port while measured */
} pil_budget_t;

#define PIL_BUDGET_CALIB_INSTR 2000000u

/* SysTick free-running over 24 bits with a wrap count; under `-icount shift=0` its ticks are instructions times a
   constant, which a loop of known length measures (calib_ticks). */
void pil_budget_init(pil_budget_t *b);
uint64_t pil_budget_ticks(void);
/* Instructions in a tick count. */
uint32_t pil_budget_instr(const pil_budget_t *b, uint64_t ticks);
void pil_budget_add(pil_budget_t *b, pil_budget_region_t r, uint32_t instr);
/* One console line: every region's count, mean and max instructions, the stacks' high-water marks. */
void pil_budget_report(const pil_budget_t *b);
void pil_budget_clear(pil_budget_t *b);

#endif /* PIL_BUDGET_H */
