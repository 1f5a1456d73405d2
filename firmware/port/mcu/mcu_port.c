/* Cortex-M4F (STM32F405/F407) port: SysTick clock, USART2 serial, ADC1 inputs, TIM1 PWM motor outputs. */
#include "mcu_port.h"

#include <stdbool.h>

#include "stm32f4_regs.h"

#define RING 1024u /* power of two */

typedef struct {
    uint8_t buf[RING];
    volatile uint32_t head, tail; /* head: next write, tail: next read */
} ring_t;

static ring_t rx_ring, tx_ring;        /* shared with the USART2 interrupt */
static volatile uint32_t systick_ms;   /* incremented by SysTick_Handler */

/* ADC1 channels for FIN_PORT_ADC_* (PA0..PA7 -> IN0..IN7). */
static const uint8_t adc_channel[FIN_PORT_ADC_CHANNELS] = {0, 1, 2, 3, 4, 5, 6, 7};

void SysTick_Handler(void);
void USART2_IRQHandler(void);

void SysTick_Handler(void) { systick_ms++; }

void USART2_IRQHandler(void)
{
    uint32_t sr = USART_SR(USART2_BASE);
    if (sr & USART_SR_RXNE) {
        uint8_t b = (uint8_t)USART_DR(USART2_BASE);
        if (rx_ring.head - rx_ring.tail < RING) rx_ring.buf[rx_ring.head++ & (RING - 1u)] = b;
    }
    if ((sr & USART_SR_TXE) && (USART_CR1(USART2_BASE) & USART_CR1_TXEIE)) {
        if (tx_ring.tail != tx_ring.head) USART_DR(USART2_BASE) = tx_ring.buf[tx_ring.tail++ & (RING - 1u)];
        else USART_CR1(USART2_BASE) &= ~USART_CR1_TXEIE;
    }
}

static uint64_t mcu_now_us(void *ctx)
{
    (void)ctx;
    uint32_t ms, cvr;
    do { /* re-read if a SysTick interrupt came in between */
        ms = systick_ms;
        cvr = SYST_CVR;
    } while (ms != systick_ms);
    uint32_t reload = SYST_RVR + 1u;
    return (uint64_t)ms * 1000u + (uint64_t)(reload - 1u - cvr) * 1000u / reload;
}

static fin_status_t mcu_set_drive(void *ctx, float v_stroke, float v_pitch)
{
    (void)ctx;
    const float volts[2] = {v_stroke, v_pitch};
    uint32_t arr = TIM_ARR(TIM1_BASE);
    for (unsigned i = 0; i < 2; i++) {
        float duty = (volts[i] < 0.0f ? -volts[i] : volts[i]) / MCU_SUPPLY_V;
        if (!(duty < 1.0f)) duty = duty > 0.0f ? 1.0f : 0.0f; /* clip, NaN -> 0 */
        uint32_t ccr = (uint32_t)(duty * (float)arr);
        if (i == 0) TIM_CCR1(TIM1_BASE) = ccr;
        else TIM_CCR2(TIM1_BASE) = ccr;
        /* direction pins PB0 (stroke), PB1 (pitch): BSRR set / reset */
        GPIO_BSRR(GPIOB_BASE) = volts[i] < 0.0f ? (1u << (i + 16u)) : (1u << i);
    }
    return FIN_OK;
}

static fin_status_t mcu_read_adc(void *ctx, uint16_t out[FIN_PORT_ADC_CHANNELS])
{
    (void)ctx;
    for (unsigned i = 0; i < FIN_PORT_ADC_CHANNELS; i++) {
        ADC_SQR3(ADC1_BASE) = adc_channel[i];
        ADC_CR2(ADC1_BASE) |= ADC_CR2_SWSTART;
        uint32_t guard = 100000u;
        while (!(ADC_SR(ADC1_BASE) & ADC_SR_EOC))
            if (--guard == 0) return FIN_ERR_IO;
        out[i] = (uint16_t)((ADC_DR(ADC1_BASE) & 0xFFFu) << 4); /* 12-bit ADC scaled to the 16-bit protocol range */
    }
    return FIN_OK;
}

static size_t mcu_serial_read(void *ctx, uint8_t *buf, size_t cap)
{
    (void)ctx;
    size_t n = 0;
    while (n < cap && rx_ring.tail != rx_ring.head) buf[n++] = rx_ring.buf[rx_ring.tail++ & (RING - 1u)];
    return n;
}

static size_t mcu_serial_write(void *ctx, const uint8_t *buf, size_t len)
{
    (void)ctx;
    size_t n = 0;
    while (n < len && tx_ring.head - tx_ring.tail < RING) tx_ring.buf[tx_ring.head++ & (RING - 1u)] = buf[n++];
    if (n) USART_CR1(USART2_BASE) |= USART_CR1_TXEIE;
    return n;
}

static void gpio_init(void)
{
    RCC_AHB1ENR |= RCC_AHB1ENR_GPIOAEN | RCC_AHB1ENR_GPIOBEN | RCC_AHB1ENR_GPIOCEN;
    /* PA0..PA7 analog (11); PA2/PA3 are then re-assigned to USART2 (AF7), so the pots and load cell move to
       PC0..PC5 on the real board: the channel table above is the place to change. */
    GPIO_MODER(GPIOA_BASE) |= 0xFFFFu;
    GPIO_MODER(GPIOA_BASE) = (GPIO_MODER(GPIOA_BASE) & ~(0xFu << 4)) | (0xAu << 4); /* PA2, PA3 AF */
    GPIO_AFRL(GPIOA_BASE) = (GPIO_AFRL(GPIOA_BASE) & ~(0xFFu << 8)) | (0x77u << 8);
    GPIO_MODER(GPIOA_BASE) = (GPIO_MODER(GPIOA_BASE) & ~(0xFu << 16)) | (0xAu << 16); /* PA8, PA9 AF1 (TIM1) */
    GPIO_AFRH(GPIOA_BASE) = (GPIO_AFRH(GPIOA_BASE) & ~0xFFu) | 0x11u;
    GPIO_MODER(GPIOB_BASE) = (GPIO_MODER(GPIOB_BASE) & ~0xFu) | 0x5u; /* PB0, PB1 outputs (direction) */
}

static void uart_init(void)
{
    RCC_APB1ENR |= RCC_APB1ENR_USART2EN;
    USART_BRR(USART2_BASE) = MCU_CORE_HZ / MCU_UART_BAUD;
    USART_CR1(USART2_BASE) = USART_CR1_UE | USART_CR1_TE | USART_CR1_RE | USART_CR1_RXNEIE;
    NVIC_ISER1 = 1u << (USART2_IRQN - 32u);
}

static void pwm_init(void)
{
    RCC_APB2ENR |= RCC_APB2ENR_TIM1EN;
    TIM_PSC(TIM1_BASE) = 0;
    TIM_ARR(TIM1_BASE) = MCU_CORE_HZ / 20000u - 1u;                /* 20 kHz PWM */
    TIM_CCMR1(TIM1_BASE) = (6u << 4) | (1u << 3) | (6u << 12) | (1u << 11); /* PWM mode 1, preload, CH1+CH2 */
    TIM_CCER(TIM1_BASE) = (1u << 0) | (1u << 4);
    TIM_BDTR(TIM1_BASE) = 1u << 15;                                /* main output enable */
    TIM_EGR(TIM1_BASE) = 1u;
    TIM_CR1(TIM1_BASE) = 1u;
}

static void adc_init(void)
{
    RCC_APB2ENR |= RCC_APB2ENR_ADC1EN;
    ADC_SMPR2(ADC1_BASE) = 0x3FFFFFFFu & 0x12492492u; /* 28 cycles sample time on IN0..IN9 */
    ADC_SQR1(ADC1_BASE) = 0;                          /* one conversion per start */
    ADC_CR2(ADC1_BASE) = ADC_CR2_ADON;
}

fin_status_t mcu_port_init(fin_port_t *port)
{
    if (port == NULL) return FIN_ERR_ARG;
    gpio_init();
    uart_init();
    pwm_init();
    adc_init();
    SYST_RVR = MCU_CORE_HZ / 1000u - 1u;
    SYST_CVR = 0;
    SYST_CSR = 7u; /* core clock, interrupt, enable */
    *port = (fin_port_t){NULL, mcu_now_us, mcu_set_drive, mcu_read_adc, mcu_serial_read, mcu_serial_write};
    return mcu_set_drive(NULL, 0.0f, 0.0f);
}

void mcu_port_idle(void) { __asm volatile("wfi"); }
