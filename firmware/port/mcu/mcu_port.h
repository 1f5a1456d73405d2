/* Cortex-M4F (STM32F405/F407) port: 168 MHz clock tree, SysTick clock, USART2 serial, ADC1 inputs, TIM1 PWM outputs. */
#ifndef MCU_PORT_H
#define MCU_PORT_H

#include "mcu_clock.h"
#include "port.h"

#define MCU_UART_BAUD 1000000u   /* 1 kHz x 22-byte samples needs ~250 kbaud; USB CDC on the real board */
#define MCU_PWM_HZ 20000u        /* TIM1 PWM frequency */
#define MCU_SUPPLY_V 4.98f       /* H-bridge supply: duty = |V| / supply */

/* Clock tree (mcu_clock_init), then the peripherals from the clocks it reports; fills the port (ctx is unused: the
   peripherals are the state). */
fin_status_t mcu_port_init(fin_port_t *port);
/* Main-loop housekeeping: drains the serial transmit ring by polling TXE. */
void mcu_port_service(void);
/* Waits for the next interrupt (SysTick at 1 kHz or serial), once nothing is left to send. */
void mcu_port_idle(void);
/* The clocks the port runs on. */
const mcu_clock_t *mcu_port_clock(void);
/* Fault path: both PWM outputs to zero and the timer's main output off. */
void mcu_port_safe(void);

#endif /* MCU_PORT_H */
