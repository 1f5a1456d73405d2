/* Cortex-M4F startup: vector table, stack painting, .data/.bss initialisation, FPU enable, then main. */
#include <stdint.h>

#include "mcu_fault.h"
#include "stm32f4_regs.h"

extern uint32_t _sidata, _sdata, _edata, _sbss, _ebss, _sstack, _estack, _shstack, _ehstack;
int main(void);
void Reset_Handler(void);
void Default_Handler(void);
void SysTick_Handler(void);
void USART2_IRQHandler(void);
void HardFault_Handler(void); /* mcu_fault.c: every fault vector */
void MemManage_Handler(void);
void BusFault_Handler(void);
void UsageFault_Handler(void);

void Default_Handler(void)
{
    for (;;) {
    }
}

void NMI_Handler(void) __attribute__((weak, alias("Default_Handler")));

__attribute__((section(".isr_vector"), used)) static void (*const vectors[16 + 82])(void) = {
    [0] = (void (*)(void))(uintptr_t)&_ehstack, /* MSP: handlers; Reset_Handler moves the main loop to the PSP */
    [1] = Reset_Handler,
    [2] = NMI_Handler,
    [3] = HardFault_Handler,
    [4] = MemManage_Handler, [5] = BusFault_Handler, [6] = UsageFault_Handler,
    [11] = Default_Handler, [12] = Default_Handler, [14] = Default_Handler,
    [15] = SysTick_Handler,
    [16 + USART2_IRQN] = USART2_IRQHandler,
};

void Reset_Handler(void)
{
    uint32_t *sp;
    __asm volatile("mov %0, sp" : "=r"(sp));
    for (uint32_t *w = &_sstack; w < &_estack; w++) *w = MCU_STACK_PAINT; /* mcu_stack_high_water */
    for (uint32_t *w = &_shstack; w < sp - 16; w++) *w = MCU_STACK_PAINT;
    uint32_t *src = &_sidata, *dst = &_sdata;
    while (dst < &_edata) *dst++ = *src++;
    for (dst = &_sbss; dst < &_ebss;) *dst++ = 0;
    SCB_CPACR |= 0xFu << 20; /* CP10, CP11 full access: the FPU (-mfloat-abi=hard) */
    __asm volatile("dsb\n\tisb");
    /* thread mode on the process stack (CONTROL.SPSEL = 1): an overflow of it faults into a handler that still has
       the main stack */
    __asm volatile("msr psp, %0\n\tmovs r0, #2\n\tmsr control, r0\n\tisb" ::"r"(&_estack) : "r0", "memory");
    main();
    for (;;) {
    }
}
