/* USART2 (PA2 TX, PA3 RX): interrupt-driven byte rings, with the transmit ring also drained by polling TXE. */
#ifndef MCU_UART_H
#define MCU_UART_H

#include <stddef.h>
#include <stdint.h>

#define MCU_UART_RING 1024u /* bytes per direction; a power of two */

/* Baud divisor from the APB1 clock the RCC reports (mcu_clock_t.pclk1_hz), 16x oversampling, rounded. */
void mcu_uart_init(uint32_t pclk1_hz, uint32_t baud);
/* Up to cap received bytes; 0 when none. */
size_t mcu_uart_read(uint8_t *buf, size_t cap);
/* Queues up to len bytes (as many as the ring holds) and starts sending; returns how many it took. */
size_t mcu_uart_write(const uint8_t *buf, size_t len);
/* Moves queued bytes into the data register while TXE is set. Called from the main loop: the TXE interrupt is not
   the only way out, since QEMU's STM32 USART model never raises it (DESIGN.md section 5). */
void mcu_uart_poll(void);
/* Bytes received and not read yet. */
size_t mcu_uart_rx_pending(void);
/* Bytes still queued for sending. */
size_t mcu_uart_tx_pending(void);
/* Fault path (interrupts may be off, the rings suspect): sends bytes by polling TXE, each wait bounded. */
void mcu_uart_send_polled(const uint8_t *buf, size_t len);
/* Fault path: sends what is still queued (so a frame under way is finished) by polling; a corrupt ring is dropped. */
void mcu_uart_drain_polled(void);

#endif /* MCU_UART_H */
