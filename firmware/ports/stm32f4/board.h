/* The stm32f4 port's drivers, as main.c and hal_stm32.c see them.
 * FACEDOME_EMULATION marks the qemu netduinoplus2 build: qemu emulates
 * USART, timers, SPI, ADC, EXTI and SysTick but not RCC or GPIO, so the
 * clock-ready waits are skipped and the pressure sensor reads zero. */
#ifndef FACEDOME_STM32_BOARD_H
#define FACEDOME_STM32_BOARD_H

#include <stddef.h>
#include <stdint.h>

#define CPU_HZ 168000000u

void clock_init(void);     /* HSE 8 MHz -> PLL -> 168 MHz, flash wait states */
void systick_init(void);   /* 1 kHz interrupt + sub-ms counter read = 1 MHz ticks */
void watchdog_init(void);  /* IWDG, 500 ms */
void watchdog_kick(void);
uint8_t reset_cause_read(void);   /* RCC_CSR flags -> RESET_*, then cleared */

void usart_init(void);     /* USART1 1 Mbaud, RX interrupt into a ring */
size_t usart_rx(uint8_t *out, size_t max);
void usart_tx_push(const uint8_t *data, size_t n);
void usart_tx_pump(void);  /* moves queued bytes into the UART while it has room */
int usart_tx_idle(void);
int usart_rx_pending(void);

void board_pins_init(void);   /* pins, SPI1, timers, ADC, EXTI (hal_stm32.c) */
/* Drains exposure edges captured by the EXTI interrupt into the core. */
void board_exposure_drain(void);

#endif
