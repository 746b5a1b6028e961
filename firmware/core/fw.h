/* The portable firmware core as a port sees it: feed bytes in, run due
 * events, sleep until the next deadline. */
#ifndef FACEDOME_FW_H
#define FACEDOME_FW_H

#include <stddef.h>
#include <stdint.h>

#define FW_NO_DEADLINE UINT64_MAX

void fw_init(void);
/* Bytes received from the host, in order; executes complete commands. */
void fw_rx(const uint8_t *data, size_t n);
/* Runs every event whose tick has come (sequencer, safety timers). */
void fw_poll(void);
/* Tick of the next scheduled event, or FW_NO_DEADLINE. */
uint64_t fw_next_deadline(void);
/* All LEDs off and triggers low, e.g. before the process exits. */
void fw_all_off(void);
uint32_t fw_rx_errors(void);

#endif
