/* Cortex-M4F (STM32F405/F407) port: 168 MHz clock tree, SysTick clock, USART2 serial, ADC1 inputs, TIM1 PWM outputs. */
#include "mcu_port.h"

#include <stdbool.h>

#include "mcu_clock.h"
#include "mcu_uart.h"
#include "stm32f4_regs.h"

static volatile uint32_t systick_ms;   /* incremented by SysTick_Handler */
static mcu_clock_t g_clock;            /* as the RCC reports it after mcu_clock_init */

/* One ADC input per FIN_PORT_ADC_* channel: the pin map of firmware/README.md ("Pin map"), which
   tests/firmware/test_mcu_pins.py compares with this table. USART2 has PA2/PA3 and TIM1 PA8/PA9, so no ADC input
   is there. */
typedef struct {
    uint32_t gpio;                     /* GPIOx_BASE */
    uint8_t pin;                       /* 0..15 */
    uint8_t channel;                   /* ADC1_INx */
} mcu_adc_pin_t;

static const mcu_adc_pin_t adc_pins[FIN_PORT_ADC_CHANNELS] = {
    [FIN_PORT_ADC_STROKE_POT] = {GPIOA_BASE, 0, 0},       /* PA0 ADC1_IN0 */
    [FIN_PORT_ADC_PITCH_POT] = {GPIOA_BASE, 1, 1},        /* PA1 ADC1_IN1 */
    [FIN_PORT_ADC_LOAD_X] = {GPIOC_BASE, 0, 10},          /* PC0 ADC1_IN10 */
    [FIN_PORT_ADC_LOAD_Y] = {GPIOC_BASE, 1, 11},          /* PC1 ADC1_IN11 */
    [FIN_PORT_ADC_LOAD_Z] = {GPIOC_BASE, 2, 12},          /* PC2 ADC1_IN12 */
    [FIN_PORT_ADC_STROKE_CURRENT] = {GPIOC_BASE, 4, 14},  /* PC4 ADC1_IN14 */
    [FIN_PORT_ADC_PITCH_CURRENT] = {GPIOC_BASE, 5, 15},   /* PC5 ADC1_IN15 */
    [FIN_PORT_ADC_SUPPLY] = {GPIOC_BASE, 3, 13},          /* PC3 ADC1_IN13 */
};

void SysTick_Handler(void);

void SysTick_Handler(void) { systick_ms++; }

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
        ADC_SQR3(ADC1_BASE) = adc_pins[i].channel;
        ADC_CR2(ADC1_BASE) |= ADC_CR2_SWSTART;
        uint32_t guard = 2000u; /* a conversion is ~2 us (40 ADC clocks at 21 MHz): >= 6000 CPU cycles is ample */
        while (!(ADC_SR(ADC1_BASE) & ADC_SR_EOC))
            if (--guard == 0) return FIN_ERR_IO;
        out[i] = (uint16_t)((ADC_DR(ADC1_BASE) & 0xFFFu) << 4); /* 12-bit ADC scaled to the 16-bit protocol range */
    }
    return FIN_OK;
}

static size_t mcu_serial_read(void *ctx, uint8_t *buf, size_t cap)
{
    (void)ctx;
    return mcu_uart_read(buf, cap);
}

static size_t mcu_serial_write(void *ctx, const uint8_t *buf, size_t len)
{
    (void)ctx;
    return mcu_uart_write(buf, len);
}

static void gpio_mode(uint32_t gpio, unsigned pin, uint32_t mode)
{
    GPIO_MODER(gpio) = (GPIO_MODER(gpio) & ~(3u << (2u * pin))) | (mode << (2u * pin));
}

static void gpio_init(void)
{
    RCC_AHB1ENR |= RCC_AHB1ENR_GPIOAEN | RCC_AHB1ENR_GPIOBEN | RCC_AHB1ENR_GPIOCEN;
    for (unsigned i = 0; i < FIN_PORT_ADC_CHANNELS; i++) gpio_mode(adc_pins[i].gpio, adc_pins[i].pin, 3u); /* analog */
    gpio_mode(GPIOA_BASE, 2, 2u); /* PA2 USART2_TX, AF7 */
    gpio_mode(GPIOA_BASE, 3, 2u); /* PA3 USART2_RX, AF7 */
    GPIO_AFRL(GPIOA_BASE) = (GPIO_AFRL(GPIOA_BASE) & ~(0xFFu << 8)) | (0x77u << 8);
    gpio_mode(GPIOA_BASE, 8, 2u); /* PA8 TIM1_CH1 (stroke PWM), AF1 */
    gpio_mode(GPIOA_BASE, 9, 2u); /* PA9 TIM1_CH2 (pitch PWM), AF1 */
    GPIO_AFRH(GPIOA_BASE) = (GPIO_AFRH(GPIOA_BASE) & ~0xFFu) | 0x11u;
    gpio_mode(GPIOB_BASE, 0, 1u); /* PB0 stroke direction, output */
    gpio_mode(GPIOB_BASE, 1, 1u); /* PB1 pitch direction, output */
}

static void pwm_init(void)
{
    RCC_APB2ENR |= RCC_APB2ENR_TIM1EN;
    TIM_PSC(TIM1_BASE) = 0;
    TIM_ARR(TIM1_BASE) = g_clock.tim1_hz / MCU_PWM_HZ - 1u;        /* 20 kHz from the actual timer clock */
    TIM_CCMR1(TIM1_BASE) = (6u << 4) | (1u << 3) | (6u << 12) | (1u << 11); /* PWM mode 1, preload, CH1+CH2 */
    TIM_CCER(TIM1_BASE) = (1u << 0) | (1u << 4);
    TIM_BDTR(TIM1_BASE) = 1u << 15;                                /* main output enable */
    TIM_EGR(TIM1_BASE) = 1u;
    TIM_CR1(TIM1_BASE) = 1u;
}

static void adc_init(void)
{
    RCC_APB2ENR |= RCC_APB2ENR_ADC1EN;
    ADC_CCR = ADC_CCR_ADCPRE_DIV4;                    /* ADCCLK = PCLK2 / 4: 21 MHz at 84 MHz (max 36 MHz) */
    ADC_SMPR2(ADC1_BASE) = 0x3FFFFFFFu & 0x12492492u; /* 28 cycles sample time on IN0..IN9 */
    ADC_SMPR1(ADC1_BASE) = 0x07FFFFFFu & 0x12492492u; /* ... and on IN10..IN18 */
    ADC_SQR1(ADC1_BASE) = 0;                          /* one conversion per start */
    ADC_CR2(ADC1_BASE) = ADC_CR2_ADON;
}

fin_status_t mcu_port_init(fin_port_t *port)
{
    if (port == NULL) return FIN_ERR_ARG;
    mcu_clock_init(&g_clock);
    gpio_init();
    mcu_uart_init(g_clock.pclk1_hz, MCU_UART_BAUD);
    pwm_init();
    adc_init();
    SYST_RVR = g_clock.hclk_hz / 1000u - 1u;
    SYST_CVR = 0;
    SYST_CSR = 7u; /* core clock, interrupt, enable */
    *port = (fin_port_t){NULL, mcu_now_us, mcu_set_drive, mcu_read_adc, mcu_serial_read, mcu_serial_write};
    return mcu_set_drive(NULL, 0.0f, 0.0f);
}

void mcu_port_idle(void)
{
    /* sleep only with nothing left to send: the TXE interrupt may never come (an emulator) */
    mcu_uart_poll();
    if (mcu_uart_tx_pending() == 0) __asm volatile("wfi");
}

void mcu_port_service(void) { mcu_uart_poll(); }

const mcu_clock_t *mcu_port_clock(void) { return &g_clock; }

void mcu_port_safe(void)
{
    TIM_CCR1(TIM1_BASE) = 0;
    TIM_CCR2(TIM1_BASE) = 0;
    TIM_BDTR(TIM1_BASE) &= ~(1u << 15); /* MOE off: both PWM outputs idle */
}
