/* The dome controller: init, then one loop that feeds received bytes and
 * captured edges to the core, runs due events, kicks the watchdog, and
 * sleeps until the next interrupt (SysTick wakes it every millisecond, so
 * no deadline is ever more than 1 ms late for want of a timer). */
#include "board.h"
#include "fw.h"
#include "hal.h"
#include "regs.h"

int main(void)
{
    clock_init();
    systick_init();
    board_pins_init();
    usart_init();
    fw_init();
    watchdog_init();
    irq_on();
    uint8_t buf[64];
    for (;;) {
        watchdog_kick();
        size_t n = usart_rx(buf, sizeof(buf));
        board_exposure_drain();
        fw_poll();
        if (n)
            fw_rx(hal_ticks(), buf, n);
        usart_tx_pump();
        /* Sleep only with nothing to do; an interrupt between the check and
         * the WFI still wakes it, as WFI wakes on pending interrupts. */
        irq_off();
        uint64_t due = fw_next_deadline();
        if (usart_tx_idle() && hal_ticks() < due && !usart_rx_pending())
            wait_for_interrupt();
        irq_on();
    }
}
