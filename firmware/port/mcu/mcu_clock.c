/* STM32F405 clock tree: the PLL to 168 MHz (from the HSE crystal, else the HSI), every wait bounded, HSI fallback. */
#include "mcu_clock.h"

#include "stm32f4_regs.h"

#define HSI_HZ 16000000u
#define PLL_IN_HZ 2000000u   /* VCO input 2 MHz (RM0090: 1-2 MHz, 2 MHz for the least jitter) */
#define PLL_N 168u           /* VCO 336 MHz */
#define PLL_P_DIV2 0u        /* SYSCLK = VCO / 2 = 168 MHz */
#define PLL_Q 7u             /* 48 MHz for USB OTG FS (needs the HSE: the HSI is not accurate enough for USB) */
#define FLASH_WS_168MHZ 5u   /* 3.3 V supply: 5 wait states at 150-168 MHz */

static int wait_set(volatile uint32_t *reg, uint32_t mask, uint32_t want)
{
    for (uint32_t i = 0; i < MCU_CLOCK_WAIT; i++)
        if ((*reg & mask) == want) return 1;
    return 0;
}

static uint32_t ahb_div(uint32_t hpre)
{
    static const uint16_t div[8] = {2, 4, 8, 16, 64, 128, 256, 512};
    return hpre & 0x8u ? div[hpre & 0x7u] : 1u;
}

static uint32_t apb_div(uint32_t ppre)
{
    return ppre & 0x4u ? 2u << (ppre & 0x3u) : 1u;
}

void mcu_clock_read(mcu_clock_t *out)
{
    uint32_t cfgr = RCC_CFGR, sws = (cfgr >> RCC_CFGR_SWS_SHIFT) & 0x3u;
    uint32_t sys = HSI_HZ;
    out->source = MCU_CLOCK_HSI;
    if (sws == 1u && MCU_HSE_HZ) {
        sys = MCU_HSE_HZ;
        out->source = MCU_CLOCK_HSE;
    } else if (sws == 2u) {
        uint32_t pll = RCC_PLLCFGR, m = pll & 0x3Fu, n = (pll >> 6) & 0x1FFu, p = 2u * (((pll >> 16) & 0x3u) + 1u);
        uint32_t in = (pll & RCC_PLLCFGR_SRC_HSE) ? MCU_HSE_HZ : HSI_HZ;
        if (m >= 2u && n >= 50u && in) {
            sys = (uint32_t)((uint64_t)in / m * n / p);
            out->source = MCU_CLOCK_PLL;
        }
    }
    out->sysclk_hz = sys;
    out->hclk_hz = sys / ahb_div((cfgr >> RCC_CFGR_HPRE_SHIFT) & 0xFu);
    uint32_t d1 = apb_div((cfgr >> RCC_CFGR_PPRE1_SHIFT) & 0x7u), d2 = apb_div((cfgr >> RCC_CFGR_PPRE2_SHIFT) & 0x7u);
    out->pclk1_hz = out->hclk_hz / d1;
    out->pclk2_hz = out->hclk_hz / d2;
    out->tim1_hz = d2 == 1u ? out->pclk2_hz : 2u * out->pclk2_hz;
}

/* Back to the HSI at /1 everywhere with the flash wait states kept (safe at any lower clock). */
static void fall_back(void)
{
    RCC_CR |= RCC_CR_HSION;
    wait_set(&RCC_CR, RCC_CR_HSIRDY, RCC_CR_HSIRDY);
    RCC_CFGR &= ~(RCC_CFGR_SW_MASK | (0xFu << RCC_CFGR_HPRE_SHIFT) | (0x7u << RCC_CFGR_PPRE1_SHIFT) |
                  (0x7u << RCC_CFGR_PPRE2_SHIFT));
    wait_set(&RCC_CFGR, RCC_CFGR_SW_MASK << RCC_CFGR_SWS_SHIFT, 0u);
    RCC_CR &= ~RCC_CR_PLLON;
}

static int start_pll(void)
{
    uint32_t in = HSI_HZ, src = 0u;
#if MCU_HSE_HZ
    RCC_CR |= RCC_CR_HSEON;
    if (wait_set(&RCC_CR, RCC_CR_HSERDY, RCC_CR_HSERDY)) {
        in = MCU_HSE_HZ;
        src = RCC_PLLCFGR_SRC_HSE;
    } else {
        RCC_CR &= ~RCC_CR_HSEON; /* no crystal (or no RCC model): the PLL runs from the HSI */
    }
#endif
    RCC_CR &= ~RCC_CR_PLLON;
    if (!wait_set(&RCC_CR, RCC_CR_PLLRDY, 0u)) return 0;
    RCC_PLLCFGR = (in / PLL_IN_HZ) | (PLL_N << 6) | (PLL_P_DIV2 << 16) | src | (PLL_Q << 24);
    RCC_CR |= RCC_CR_PLLON;
    return wait_set(&RCC_CR, RCC_CR_PLLRDY, RCC_CR_PLLRDY);
}

void mcu_clock_init(mcu_clock_t *out)
{
    RCC_APB1ENR |= RCC_APB1ENR_PWREN;
    PWR_CR |= PWR_CR_VOS;
    uint8_t fallback = 1;
    if (start_pll()) {
        FLASH_ACR = FLASH_WS_168MHZ | FLASH_ACR_PRFTEN | FLASH_ACR_ICEN | FLASH_ACR_DCEN;
        if ((FLASH_ACR & FLASH_ACR_LATENCY_MASK) == FLASH_WS_168MHZ) {
            /* AHB /1 (168 MHz), APB1 /4 (42 MHz, its maximum), APB2 /2 (84 MHz, its maximum) */
            RCC_CFGR = (RCC_CFGR & ~((0xFu << RCC_CFGR_HPRE_SHIFT) | (0x7u << RCC_CFGR_PPRE1_SHIFT) |
                                     (0x7u << RCC_CFGR_PPRE2_SHIFT))) |
                       (0x5u << RCC_CFGR_PPRE1_SHIFT) | (0x4u << RCC_CFGR_PPRE2_SHIFT);
            RCC_CFGR = (RCC_CFGR & ~RCC_CFGR_SW_MASK) | 0x2u;
            fallback = !wait_set(&RCC_CFGR, RCC_CFGR_SW_MASK << RCC_CFGR_SWS_SHIFT, 0x2u << RCC_CFGR_SWS_SHIFT);
        }
    }
    if (fallback) fall_back();
    mcu_clock_read(out);
    out->fallback = fallback;
}
