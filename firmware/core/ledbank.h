/* The LED bank: 150 channels, of which at most one is ever lit.
 *
 * "One LED at a time" is structural: the bank holds a single active
 * channel, and lighting one turns the previous one off first.  Every
 * on-edge is also held to the flash-rate cap (FW_MIN_FLASH_INTERVAL_US);
 * a faster edge latches a flash_rate shutdown instead of lighting.
 *
 * Every lit channel carries its own deadline, on_tick + FW_MAX_LED_ON_US
 * (Klipper's max_duration idea): ledbank_poll() at that tick cuts it and
 * latches led_on_time, whatever the sequencer has planned, and fw_poll()
 * runs it before anything else due in the same pass.  An LED that went
 * off by any other path after being on that long latches led_on_time too,
 * so no pulse of FW_MAX_LED_ON_US or more ever passes unreported. */
#ifndef FACEDOME_LEDBANK_H
#define FACEDOME_LEDBANK_H

#include <stdint.h>

void ledbank_init(void);
/* Returns 0 when lit, -1 when refused (a shutdown has been latched). */
int ledbank_on(uint8_t channel, uint8_t level, uint64_t now);
void ledbank_off(uint64_t now);
/* The on-time cut: the lit channel off and led_on_time latched once its
 * deadline has come. */
void ledbank_poll(uint64_t now);
/* The lit channel's on-time deadline, or FW_NO_DEADLINE. */
uint64_t ledbank_deadline(void);
/* The lit channel, or -1. */
int ledbank_active(void);
/* Tick the active channel was lit at (valid while one is lit). */
uint64_t ledbank_on_tick(void);
/* Tick of the last on-edge, or 0 if none yet; has_flashed says which. */
uint64_t ledbank_last_on_tick(void);
int ledbank_has_flashed(void);

#endif
