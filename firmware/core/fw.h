/* The portable firmware core as a port sees it: feed bytes in, run due
 * events, sleep until the next deadline. */
#ifndef FACEDOME_FW_H
#define FACEDOME_FW_H

#include <stddef.h>
#include <stdint.h>

#define FW_NO_DEADLINE UINT64_MAX

void fw_init(void);
/* Bytes received from the host, in order, at rx_us on a monotonic real-time
 * microsecond clock (hal_ticks() on an MCU); executes complete commands. */
void fw_rx(uint64_t rx_us, const uint8_t *data, size_t n);
/* An exposure-active edge: `lines` changed to `high` at `tick` (from an
 * input-capture ISR, a FIFO, or the native port's trigger echo). */
void fw_exposure_edge(uint64_t tick, uint16_t lines, int high);
/* Runs every event whose tick has come (sequencer, pump loop, safety). */
void fw_poll(void);
/* Tick of the next scheduled event, or FW_NO_DEADLINE. */
uint64_t fw_next_deadline(void);
/* Non-zero while something the host waits for is scheduled: a plan, its
 * exposure windows, the pump loop.  The heartbeat watchdog alone is not
 * busy (virtual time advances only while busy, see ports/native). */
int fw_busy(void);
/* All LEDs off, triggers low, pump off, vent open, e.g. before exit. */
void fw_all_off(void);
uint32_t fw_rx_errors(void);

#endif
