/* USART2 (PA2 TX, PA3 RX): interrupt-driven byte rings, with the transmit ring also drained by polling TXE. */
#include "mcu_uart.h"

#include "stm32f4_regs.h"

#define MASK (MCU_UART_RING - 1u)
#define TXE_WAIT 100000u /* polled send: iterations per byte before giving up (~1 ms at 168 MHz; a byte at 1 Mbaud is 10 us) */

typedef struct {
    uint8_t buf[MCU_UART_RING];
    volatile uint32_t head, tail; /* head: next write, tail: next read; free-running counters */
} ring_t;

static ring_t rx, tx;

void USART2_IRQHandler(void);

static uint32_t irq_save(void)
{
    uint32_t primask;
    __asm volatile("mrs %0, primask\n\tcpsid i" : "=r"(primask)::"memory");
    return primask;
}

static void irq_restore(uint32_t primask)
{
    __asm volatile("msr primask, %0" ::"r"(primask) : "memory");
}

/* Both the interrupt and the main loop move tx.tail, so callers outside the interrupt hold PRIMASK. */
static void drain_tx(void)
{
    while (tx.tail != tx.head && (USART_SR(USART2_BASE) & USART_SR_TXE))
        USART_DR(USART2_BASE) = tx.buf[tx.tail++ & MASK];
    if (tx.tail == tx.head) USART_CR1(USART2_BASE) &= ~USART_CR1_TXEIE;
}

void USART2_IRQHandler(void)
{
    uint32_t sr = USART_SR(USART2_BASE);
    if (sr & USART_SR_RXNE) {
        if (rx.head - rx.tail < MCU_UART_RING) rx.buf[rx.head++ & MASK] = (uint8_t)USART_DR(USART2_BASE);
        else USART_CR1(USART2_BASE) &= ~USART_CR1_RXNEIE; /* full: leave the byte in DR until the reader catches up */
    }
    if ((sr & USART_SR_TXE) && (USART_CR1(USART2_BASE) & USART_CR1_TXEIE)) drain_tx();
}

void mcu_uart_init(uint32_t pclk1_hz, uint32_t baud)
{
    RCC_APB1ENR |= RCC_APB1ENR_USART2EN;
    USART_BRR(USART2_BASE) = (pclk1_hz + baud / 2u) / baud; /* USARTDIV in 12.4 fixed point = f / baud */
    USART_CR1(USART2_BASE) = USART_CR1_UE | USART_CR1_TE | USART_CR1_RE | USART_CR1_RXNEIE;
    NVIC_ISER1 = 1u << (USART2_IRQN - 32u);
}

size_t mcu_uart_read(uint8_t *buf, size_t cap)
{
    size_t n = 0;
    while (n < cap && rx.tail != rx.head) buf[n++] = rx.buf[rx.tail++ & MASK];
    if (!(USART_CR1(USART2_BASE) & USART_CR1_RXNEIE) && rx.head - rx.tail < MCU_UART_RING) {
        uint32_t s = irq_save();
        USART_CR1(USART2_BASE) |= USART_CR1_RXNEIE; /* room again: a byte held in DR raises the interrupt now */
        irq_restore(s);
    }
    return n;
}

size_t mcu_uart_write(const uint8_t *buf, size_t len)
{
    size_t n = 0;
    while (n < len && tx.head - tx.tail < MCU_UART_RING) tx.buf[tx.head++ & MASK] = buf[n++];
    if (n) {
        uint32_t s = irq_save();
        USART_CR1(USART2_BASE) |= USART_CR1_TXEIE;
        drain_tx();
        irq_restore(s);
    }
    return n;
}

void mcu_uart_poll(void)
{
    if (tx.tail == tx.head) return;
    uint32_t s = irq_save();
    drain_tx();
    irq_restore(s);
}

size_t mcu_uart_rx_pending(void)
{
    return rx.head - rx.tail;
}

size_t mcu_uart_tx_pending(void)
{
    return tx.head - tx.tail;
}

void mcu_uart_send_polled(const uint8_t *buf, size_t len)
{
    USART_CR1(USART2_BASE) &= ~USART_CR1_TXEIE;
    for (size_t i = 0; i < len; i++) {
        for (uint32_t w = 0; w < TXE_WAIT && !(USART_SR(USART2_BASE) & USART_SR_TXE); w++) {
        }
        USART_DR(USART2_BASE) = buf[i];
    }
}

void mcu_uart_drain_polled(void)
{
    uint32_t n = tx.head - tx.tail;
    if (n > MCU_UART_RING) n = 0;
    while (n--) {
        uint8_t b = tx.buf[tx.tail++ & MASK];
        mcu_uart_send_polled(&b, 1);
    }
}
