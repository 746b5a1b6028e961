/* The STM32F405 registers this port touches (RM0090), by address: a
 * handful, so no vendor header is needed. */
#ifndef FACEDOME_STM32_REGS_H
#define FACEDOME_STM32_REGS_H

#include <stdint.h>

#define REG(addr) (*(volatile uint32_t *)(addr))

/* RCC */
#define RCC_BASE 0x40023800u
#define RCC_CR REG(RCC_BASE + 0x00)
#define RCC_PLLCFGR REG(RCC_BASE + 0x04)
#define RCC_CFGR REG(RCC_BASE + 0x08)
#define RCC_AHB1ENR REG(RCC_BASE + 0x30)
#define RCC_APB1ENR REG(RCC_BASE + 0x40)
#define RCC_APB2ENR REG(RCC_BASE + 0x44)
#define RCC_CSR REG(RCC_BASE + 0x74)
#define FLASH_ACR REG(0x40023C00u)

/* GPIO ports A..G, 0x400 apart */
#define GPIO_BASE(port) (0x40020000u + 0x400u * (uint32_t)(port))
#define GPIO_MODER(p) REG(GPIO_BASE(p) + 0x00)
#define GPIO_PUPDR(p) REG(GPIO_BASE(p) + 0x0C)
#define GPIO_IDR(p) REG(GPIO_BASE(p) + 0x10)
#define GPIO_ODR(p) REG(GPIO_BASE(p) + 0x14)
#define GPIO_BSRR(p) REG(GPIO_BASE(p) + 0x18)
#define GPIO_AFR(p, i) REG(GPIO_BASE(p) + 0x20 + 4u * (uint32_t)(i))
enum { PA, PB, PC, PD, PE, PF, PG };

/* USART1 (APB2, 84 MHz) */
#define USART1_BASE 0x40011000u
#define USART_SR REG(USART1_BASE + 0x00)
#define USART_DR REG(USART1_BASE + 0x04)
#define USART_BRR REG(USART1_BASE + 0x08)
#define USART_CR1 REG(USART1_BASE + 0x0C)
#define USART_SR_RXNE (1u << 5)
#define USART_SR_TXE (1u << 7)
#define USART_SR_ORE (1u << 3)

/* SPI1: the TLC5927 chain */
#define SPI1_BASE 0x40013000u
#define SPI1_CR1 REG(SPI1_BASE + 0x00)
#define SPI1_SR REG(SPI1_BASE + 0x08)
#define SPI1_DR REG(SPI1_BASE + 0x0C)

/* General-purpose timers */
#define TIM3_BASE 0x40000400u
#define TIM4_BASE 0x40000800u
#define TIM_CR1(t) REG((t) + 0x00)
#define TIM_CCMR1(t) REG((t) + 0x18)
#define TIM_CCER(t) REG((t) + 0x20)
#define TIM_PSC(t) REG((t) + 0x28)
#define TIM_ARR(t) REG((t) + 0x2C)
#define TIM_CCR1(t) REG((t) + 0x34)
#define TIM_CCR2(t) REG((t) + 0x38)

/* ADC1 */
#define ADC1_BASE 0x40012000u
#define ADC1_SR REG(ADC1_BASE + 0x00)
#define ADC1_CR2 REG(ADC1_BASE + 0x08)
#define ADC1_SQR3 REG(ADC1_BASE + 0x34)
#define ADC1_DR REG(ADC1_BASE + 0x4C)

/* EXTI and SYSCFG: the exposure-active inputs */
#define EXTI_IMR REG(0x40013C00u)
#define EXTI_RTSR REG(0x40013C08u)
#define EXTI_FTSR REG(0x40013C0Cu)
#define EXTI_PR REG(0x40013C14u)
#define SYSCFG_EXTICR(i) REG(0x40013808u + 4u * (uint32_t)(i))

/* IWDG */
#define IWDG_KR REG(0x40003000u)
#define IWDG_PR REG(0x40003004u)
#define IWDG_RLR REG(0x40003008u)

/* Cortex-M4 core */
#define SYST_CSR REG(0xE000E010u)
#define SYST_RVR REG(0xE000E014u)
#define SYST_CVR REG(0xE000E018u)
#define NVIC_ISER(i) REG(0xE000E100u + 4u * (uint32_t)(i))
#define NVIC_IPR8(irq) (*(volatile uint8_t *)(0xE000E400u + (uint32_t)(irq)))
#define SCB_SHPR3 REG(0xE000ED20u)

#define IRQ_USART1 37
#define IRQ_EXTI0 6
#define IRQ_EXTI9_5 23
#define IRQ_EXTI15_10 40

static inline void irq_enable(int irq) { NVIC_ISER(irq / 32) = 1u << (irq % 32); }
static inline void irq_off(void) { __asm__ volatile("cpsid i" ::: "memory"); }
static inline void irq_on(void) { __asm__ volatile("cpsie i" ::: "memory"); }
static inline void wait_for_interrupt(void) { __asm__ volatile("wfi"); }

#endif
