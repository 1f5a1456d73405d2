/* Fault capture: HardFault, MemManage, BusFault and UsageFault land here with the fault registers, on a fresh stack. */
#ifndef MCU_FAULT_H
#define MCU_FAULT_H

#include <stdint.h>

typedef struct {
    uint32_t exception;   /* IPSR: 3 HardFault, 4 MemManage, 5 BusFault, 6 UsageFault */
    uint32_t cfsr, hfsr;  /* configurable (MMFSR | BFSR << 8 | UFSR << 16) and hard fault status */
    uint32_t mmfar, bfar; /* fault addresses (valid when MMARVALID / BFARVALID are set in cfsr) */
    uint32_t exc_return;  /* LR on entry */
    uint32_t sp;          /* the stack pointer the exception frame was pushed to */
    uint8_t frame_valid;  /* 0: sp lies outside RAM (a stack overflow): r0..xpsr unknown */
    uint32_t r0, r1, r2, r3, r12, lr, pc, xpsr;
} mcu_fault_t;

/* What the image does with a fault (called once, on the reset stack, interrupts off): actuators off, report.
   It must not return; if it does, the CPU waits in a loop (a real board's independent watchdog would reset it). */
typedef void (*mcu_fault_hook_t)(const mcu_fault_t *fault);
void mcu_fault_set_hook(mcu_fault_hook_t hook);
/* Enables the MemManage, BusFault and UsageFault exceptions (else they escalate to HardFault) and the divide-by-zero
   trap, so the report names the fault class. */
void mcu_fault_enable(void);
/* The last fault captured (for the hook). */
const mcu_fault_t *mcu_fault_last(void);

/* Reset_Handler fills the free stack with this word; the high-water mark is the lowest word no longer holding it. */
#define MCU_STACK_PAINT 0xC0FFEE11u
/* Bytes of the main loop's (process) stack ever used since reset (painting), and its reserved size. */
uint32_t mcu_stack_high_water(void);
uint32_t mcu_stack_reserved(void);
/* The same for the handler (main) stack: interrupts and the fault report. */
uint32_t mcu_handler_stack_high_water(void);
uint32_t mcu_handler_stack_reserved(void);
/* Paints the process stack again below `sp` (minus a margin), so the next high-water reading is of what ran since. */
void mcu_stack_repaint_below(const void *sp);

#endif /* MCU_FAULT_H */
