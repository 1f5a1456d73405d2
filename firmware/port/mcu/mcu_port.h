/* Cortex-M4F (STM32F405/F407) port: SysTick clock, USART2 serial, ADC1 inputs, TIM1 PWM motor outputs. */
#ifndef MCU_PORT_H
#define MCU_PORT_H

#include "port.h"

#define MCU_CORE_HZ 16000000u    /* HSI after reset; a PLL setup (168 MHz) is left for the board bring-up */
#define MCU_UART_BAUD 1000000u   /* 1 kHz x 22-byte samples needs ~250 kbaud; USB CDC on the real board */
#define MCU_SUPPLY_V 4.98f       /* H-bridge supply: duty = |V| / supply */

/* Configures the peripherals and fills the port (ctx is unused: the peripherals are the state). */
fin_status_t mcu_port_init(fin_port_t *port);
/* Waits for the next interrupt (SysTick at 1 kHz or serial). */
void mcu_port_idle(void);

#endif /* MCU_PORT_H */
