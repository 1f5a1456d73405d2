/* STM32F405 clock tree: the PLL to 168 MHz (from the HSE crystal, else the HSI), every wait bounded, HSI fallback. */
#ifndef MCU_CLOCK_H
#define MCU_CLOCK_H

#include <stdint.h>

/* The board's crystal (Hz); 0 builds without trying the HSE. The PLL input is brought to 2 MHz (PLLM = in / 2 MHz). */
#ifndef MCU_HSE_HZ
#define MCU_HSE_HZ 8000000u
#endif
#define MCU_TARGET_SYSCLK_HZ 168000000u
/* Iterations each ready-flag wait may spin (~20-40 ms at the 16 MHz HSI; HSE start-up is ~2 ms, PLL lock ~0.1 ms). */
#define MCU_CLOCK_WAIT 60000u

typedef enum { MCU_CLOCK_HSI = 0, MCU_CLOCK_HSE = 1, MCU_CLOCK_PLL = 2 } mcu_clock_source_t;

typedef struct {
    mcu_clock_source_t source;  /* what the RCC reports driving SYSCLK (SWS) */
    uint32_t sysclk_hz, hclk_hz; /* core and AHB (SysTick counts hclk) */
    uint32_t pclk1_hz, pclk2_hz; /* APB1 (USART2) and APB2 (TIM1, ADC1) */
    uint32_t tim1_hz;            /* TIM1's kernel clock: pclk2, doubled when APB2 is divided */
    uint8_t fallback;            /* 1: the PLL or the switch to it did not come up in time; HSI kept */
} mcu_clock_t;

/* Brings SYSCLK to 168 MHz (HCLK 168, APB1 42, APB2 84 MHz; 5 flash wait states, voltage scale 1) and fills `out`
   with the clocks as the RCC reports them afterwards: on a part (or an emulator) whose RCC does not answer, that is
   the 16 MHz HSI, and everything derived from `out` (baud rate, SysTick, PWM period) follows it. */
void mcu_clock_init(mcu_clock_t *out);
/* The clocks as the RCC registers say now (SWS, PLLCFGR, prescalers). */
void mcu_clock_read(mcu_clock_t *out);

#endif /* MCU_CLOCK_H */
