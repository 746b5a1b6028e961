/* Clocks, tick, watchdog and reset cause. */
#include "board.h"
#include "proto_gen.h"
#include "regs.h"

static volatile uint32_t ms;

void clock_init(void)
{
    /* 5 wait states at 168 MHz / 3.3 V, prefetch and caches on. */
    FLASH_ACR = 5u | (1u << 8) | (1u << 9) | (1u << 10);
    RCC_CR |= 1u << 16;                      /* HSEON */
#ifndef FACEDOME_EMULATION
    while (!(RCC_CR & (1u << 17)))           /* HSERDY: never set in qemu */
        ;
#endif
    /* PLL: 8 MHz / M=8 * N=336 / P=2 = 168 MHz, Q=7 -> 48 MHz for USB. */
    RCC_PLLCFGR = 8u | (336u << 6) | (0u << 16) | (1u << 22) | (7u << 24);
    RCC_CR |= 1u << 24;                      /* PLLON */
#ifndef FACEDOME_EMULATION
    while (!(RCC_CR & (1u << 25)))
        ;
#endif
    /* AHB /1, APB1 /4 (42 MHz), APB2 /2 (84 MHz), system clock = PLL. */
    RCC_CFGR = (5u << 10) | (4u << 13) | 2u;
#ifndef FACEDOME_EMULATION
    while ((RCC_CFGR & (3u << 2)) != (2u << 2))
        ;
#endif
}

void systick_init(void)
{
    SYST_RVR = CPU_HZ / 1000u - 1u;
    SYST_CVR = 0;
    /* Highest priority, so an EXTI capture's hal_ticks() never reads a
     * wrapped counter before the millisecond count moved on. */
    SCB_SHPR3 &= 0x00ffffffu;
    SYST_CSR = 7u;                           /* processor clock, interrupt, enable */
}

void SysTick_Handler(void)
{
    ms++;
}

uint64_t hal_ticks(void)
{
    uint32_t m, v;
    do {
        m = ms;
        v = SYST_CVR;
    } while (m != ms);
    return (uint64_t)m * 1000u + (SYST_RVR - v) / (CPU_HZ / 1000000u);
}

void watchdog_init(void)
{
    IWDG_KR = 0xCCCCu;    /* start (LSI ~32 kHz) */
    IWDG_KR = 0x5555u;    /* unlock PR and RLR */
    IWDG_PR = 3u;         /* /32: ~1 kHz */
    IWDG_RLR = 500u;      /* ~500 ms */
    IWDG_KR = 0xAAAAu;
}

void watchdog_kick(void)
{
    IWDG_KR = 0xAAAAu;
}

uint8_t reset_cause_read(void)
{
    uint32_t csr = RCC_CSR;
    RCC_CSR = csr | (1u << 24);   /* RMVF: the next reset reads fresh flags */
    if (csr & ((1u << 29) | (1u << 30)))
        return RESET_WATCHDOG;    /* IWDG or WWDG */
    if (csr & (1u << 28))
        return RESET_SOFTWARE;
    if (csr & ((1u << 27) | (1u << 25)))
        return RESET_POWER_ON;    /* POR/PDR or BOR */
    if (csr & (1u << 26))
        return RESET_PIN;
    return RESET_UNKNOWN;         /* qemu: RCC reads as zero */
}
