/* The core's HAL on the dome controller board (pinout: docs/firmware.md).
 *
 *   LED bank   ten TLC5927 (160 constant-current sinks) on SPI1: PA5 SCK,
 *              PA7 MOSI, PA4 LE (latch); /OE on TIM3_CH1 (PB4) as PWM,
 *              whose duty is the lit LED's level (only one is ever lit).
 *   triggers   PG0..PG15, one BSRR write moves all sixteen at once.
 *   exposure   PF0..PF15 on EXTI0..15, both edges, stamped in the ISR.
 *   pump       TIM4_CH1 (PD12) PWM; source LED TIM4_CH2 (PD13) PWM.
 *   vent       PE3 high = coil on = vent closed (normally-open valve).
 *   pressure   ADC1_IN1 (PA1).   e-stop: PE2, pull-up, high = pressed.
 * GPIO is not emulated in qemu: the pin writes go nowhere there. */
#include "board.h"
#include "fw.h"
#include "hal.h"
#include "proto_gen.h"
#include "regs.h"

#define PWM_TOP 1000u   /* timer counts per PWM period */
#define LED_BYTES 20u   /* 160 bits of shift register */

static uint8_t reset_cause;

static void pin_mode(int port, unsigned pin, unsigned mode, unsigned af)
{
    GPIO_MODER(port) = (GPIO_MODER(port) & ~(3u << (2 * pin))) | (mode << (2 * pin));
    if (mode == 2u)
        GPIO_AFR(port, pin / 8) = (GPIO_AFR(port, pin / 8) & ~(0xfu << (4 * (pin % 8)))) |
                                  (af << (4 * (pin % 8)));
}

static void pwm_init(uint32_t tim, uint32_t psc)
{
    TIM_PSC(tim) = psc;
    TIM_ARR(tim) = PWM_TOP - 1u;
    TIM_CCMR1(tim) = (6u << 4) | (1u << 3) | (6u << 12) | (1u << 11);   /* PWM mode 1, preload */
    TIM_CCER(tim) = 1u | (1u << 4);
    TIM_CR1(tim) = 1u;
}

void board_pins_init(void)
{
    RCC_AHB1ENR |= 0x7fu;                               /* GPIOA..G */
    RCC_APB1ENR |= (1u << 1) | (1u << 2);               /* TIM3, TIM4 */
    RCC_APB2ENR |= (1u << 8) | (1u << 12) | (1u << 14); /* ADC1, SPI1, SYSCFG */
    /* Safe levels before the pins become outputs: vent open, /OE high. */
    GPIO_BSRR(PE) = 1u << (3 + 16);
    for (unsigned i = 0; i < 16; i++)
        pin_mode(PG, i, 1u, 0);
    pin_mode(PE, 3, 1u, 0);
    pin_mode(PA, 4, 1u, 0);
    pin_mode(PA, 5, 2u, 5);
    pin_mode(PA, 7, 2u, 5);
    pin_mode(PB, 4, 2u, 2);
    pin_mode(PD, 12, 2u, 2);
    pin_mode(PD, 13, 2u, 2);
    pin_mode(PA, 1, 3u, 0);
    GPIO_PUPDR(PE) |= 1u << (2 * 2);
    SPI1_CR1 = (1u << 2) | (3u << 3) | (1u << 8) | (1u << 9) | (1u << 6);  /* master, /16, SSM, on */
    /* 84 MHz timer clock / 4 / 1000 = 21 kHz PWM: far above any exposure. */
    pwm_init(TIM3_BASE, 3u);
    pwm_init(TIM4_BASE, 3u);
    TIM_CCR1(TIM3_BASE) = PWM_TOP;                      /* /OE high: all LEDs dark */
    ADC1_SQR3 = 1u;
    ADC1_CR2 = 1u;                                      /* ADON */
    for (unsigned i = 0; i < 4; i++)
        SYSCFG_EXTICR(i) = 0x5555u;                     /* EXTIn <- PFn */
    EXTI_RTSR = EXTI_FTSR = EXTI_IMR = 0xffffu;
    irq_enable(IRQ_EXTI0);
    irq_enable(IRQ_EXTI0 + 1);
    irq_enable(IRQ_EXTI0 + 2);
    irq_enable(IRQ_EXTI0 + 3);
    irq_enable(IRQ_EXTI0 + 4);
    irq_enable(IRQ_EXTI9_5);
    irq_enable(IRQ_EXTI15_10);
    reset_cause = reset_cause_read();
}

void hal_set_led(uint8_t channel, uint8_t level)
{
    /* The core lights one channel at a time and turns the old one off
     * first, so the whole chain holds at most one set bit. */
    static uint8_t lit = 0xff;
    if (level == 0 && channel != lit)
        return;
    TIM_CCR1(TIM3_BASE) = PWM_TOP;                      /* dark while shifting */
    for (int byte = LED_BYTES - 1; byte >= 0; byte--) {
        uint8_t v = (level && channel / 8 == (unsigned)byte) ? (uint8_t)(1u << (channel % 8)) : 0;
        while (!(SPI1_SR & 2u))                         /* TXE */
            ;
        SPI1_DR = v;
    }
    while (SPI1_SR & (1u << 7))                         /* BSY */
        ;
    GPIO_BSRR(PA) = 1u << 4;                            /* LE pulse latches the chain */
    GPIO_BSRR(PA) = 1u << (4 + 16);
    lit = level ? channel : 0xff;
    TIM_CCR1(TIM3_BASE) = PWM_TOP - (uint32_t)level * PWM_TOP / 255u;   /* /OE is active low */
}

void hal_set_triggers(uint16_t mask)
{
    GPIO_BSRR(PG) = (uint32_t)mask | ((uint32_t)(uint16_t)~mask << 16);
}

void hal_write(const uint8_t *data, size_t n) { usart_tx_push(data, n); }
uint8_t hal_reset_cause(void) { return reset_cause; }
int hal_estop_active(void) { return (GPIO_IDR(PE) >> 2) & 1u; }

void hal_set_pump(uint16_t pwm) { TIM_CCR1(TIM4_BASE) = pwm; }
void hal_set_vent(int open) { GPIO_BSRR(PE) = open ? 1u << (3 + 16) : 1u << 3; }
void hal_set_source(uint8_t level) { TIM_CCR2(TIM4_BASE) = (uint32_t)level * PWM_TOP / 255u; }

uint16_t hal_vacuum_adc(void)
{
#ifdef FACEDOME_EMULATION
    return 0;   /* qemu's ADC returns made-up codes: no sensor attached */
#else
    ADC1_CR2 |= 1u << 30;                               /* SWSTART */
    for (int guard = 0; guard < 10000 && !(ADC1_SR & 2u); guard++)
        ;
    /* No conversion is a broken sensor: read it as full scale (limit). */
    return (ADC1_SR & 2u) ? (uint16_t)(ADC1_DR & 0xfffu) : 4095u;
#endif
}

/* Exposure edges: stamped here, handed to the core from the main loop. */
#define EDGE_RING 64u
struct edge { uint64_t tick; uint16_t rise, fall; };
static volatile struct edge edges[EDGE_RING];
static volatile uint32_t e_head, e_tail;

void EXTI_IRQHandler(void)
{
    uint32_t pr = EXTI_PR & 0xffffu;
    EXTI_PR = pr;
    uint16_t level = (uint16_t)GPIO_IDR(PF);
    uint32_t next = (e_head + 1u) % EDGE_RING;
    if (pr && next != e_tail) {
        edges[e_head].tick = hal_ticks();
        edges[e_head].rise = (uint16_t)(pr & level);
        edges[e_head].fall = (uint16_t)(pr & ~level);
        e_head = next;
    }
}

void board_exposure_drain(void)
{
    while (e_tail != e_head) {
        struct edge e = {edges[e_tail].tick, edges[e_tail].rise, edges[e_tail].fall};
        e_tail = (e_tail + 1u) % EDGE_RING;
        if (e.rise)
            fw_exposure_edge(e.tick, e.rise, 1);
        if (e.fall)
            fw_exposure_edge(e.tick, e.fall, 0);
    }
}

/* No trace on hardware: a logic analyser is the trace. */
void hal_trace_led(uint64_t t, uint8_t c, uint8_t l) { (void)t; (void)c; (void)l; }
void hal_trace_triggers(uint64_t t, uint16_t m, int r) { (void)t; (void)m; (void)r; }
void hal_trace_shutdown(uint64_t t, const char *n) { (void)t; (void)n; }
void hal_trace_pump(uint64_t t, uint16_t p) { (void)t; (void)p; }
void hal_trace_vent(uint64_t t, int o) { (void)t; (void)o; }
void hal_trace_source(uint64_t t, uint8_t l) { (void)t; (void)l; }
void hal_trace_vacuum(uint64_t t, uint16_t v) { (void)t; (void)v; }
