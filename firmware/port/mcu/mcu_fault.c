/* Fault capture: HardFault, MemManage, BusFault and UsageFault land here with the fault registers, on a fresh stack. */
#include "mcu_fault.h"

#include <stddef.h>

#include "stm32f4_regs.h"

extern uint32_t _sstack, _estack, _shstack, _ehstack, _sram, _eram;
void HardFault_Handler(void);
void MemManage_Handler(void);
void BusFault_Handler(void);
void UsageFault_Handler(void);
void mcu_fault_capture(uint32_t *frame, uint32_t exc_return);

static mcu_fault_hook_t g_hook;
static mcu_fault_t g_fault;

void mcu_fault_set_hook(mcu_fault_hook_t hook) { g_hook = hook; }
const mcu_fault_t *mcu_fault_last(void) { return &g_fault; }

uint32_t mcu_stack_high_water(void)
{
    const uint32_t *w = &_sstack;
    while (w < &_estack && *w == MCU_STACK_PAINT) w++;
    return (uint32_t)((uintptr_t)&_estack - (uintptr_t)w);
}

uint32_t mcu_stack_reserved(void)
{
    return (uint32_t)((uintptr_t)&_estack - (uintptr_t)&_sstack);
}

uint32_t mcu_handler_stack_high_water(void)
{
    const uint32_t *w = &_shstack;
    while (w < &_ehstack && *w == MCU_STACK_PAINT) w++;
    return (uint32_t)((uintptr_t)&_ehstack - (uintptr_t)w);
}

uint32_t mcu_handler_stack_reserved(void)
{
    return (uint32_t)((uintptr_t)&_ehstack - (uintptr_t)&_shstack);
}

void mcu_stack_repaint_below(const void *sp)
{
    for (uint32_t *w = &_sstack; (const void *)(w + 8) < sp; w++) *w = MCU_STACK_PAINT;
}

void mcu_fault_enable(void)
{
    SCB_SHCSR |= (1u << 16) | (1u << 17) | (1u << 18); /* MEMFAULTENA, BUSFAULTENA, USGFAULTENA */
    SCB_CCR |= SCB_CCR_DIV_0_TRP;
}

/* Every fault vector: take the stack the frame went to (MSP or PSP by EXC_RETURN bit 2), then move MSP to the top
   of the handler stack before any C runs (a fault inside an interrupt may have used it up). */
__attribute__((naked)) void HardFault_Handler(void)
{
    __asm volatile(
        "tst lr, #4\n\t"
        "ite eq\n\t"
        "mrseq r0, msp\n\t"
        "mrsne r0, psp\n\t"
        "mov r1, lr\n\t"
        "ldr r2, =_ehstack\n\t"
        "msr msp, r2\n\t"
        "b mcu_fault_capture\n\t");
}
void MemManage_Handler(void) __attribute__((naked, alias("HardFault_Handler")));
void BusFault_Handler(void) __attribute__((naked, alias("HardFault_Handler")));
void UsageFault_Handler(void) __attribute__((naked, alias("HardFault_Handler")));

void mcu_fault_capture(uint32_t *frame, uint32_t exc_return)
{
    __asm volatile("cpsid i" ::: "memory");
    mcu_fault_t *f = &g_fault;
    uint32_t ipsr;
    __asm volatile("mrs %0, ipsr" : "=r"(ipsr));
    f->exception = ipsr & 0x1FFu;
    f->cfsr = SCB_CFSR;
    f->hfsr = SCB_HFSR;
    f->mmfar = SCB_MMFAR;
    f->bfar = SCB_BFAR;
    f->exc_return = exc_return;
    f->sp = (uint32_t)(uintptr_t)frame;
    uintptr_t lo = (uintptr_t)&_sram, hi = (uintptr_t)&_eram, sp = (uintptr_t)frame;
    f->frame_valid = sp >= lo && sp + 8u * sizeof(uint32_t) <= hi && (sp & 3u) == 0u;
    if (f->frame_valid) {
        f->r0 = frame[0];
        f->r1 = frame[1];
        f->r2 = frame[2];
        f->r3 = frame[3];
        f->r12 = frame[4];
        f->lr = frame[5];
        f->pc = frame[6];
        f->xpsr = frame[7];
    }
    if (g_hook != NULL) g_hook(f);
    for (;;) {
    }
}
