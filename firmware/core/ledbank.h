/* The LED bank: 150 channels, of which at most one is ever lit.
 *
 * "One LED at a time" is structural: the bank holds a single active
 * channel, and lighting one turns the previous one off first.  Every
 * on-edge is also held to the flash-rate cap (FW_MIN_FLASH_INTERVAL_US);
 * a faster edge latches a flash_rate shutdown instead of lighting. */
#ifndef FACEDOME_LEDBANK_H
#define FACEDOME_LEDBANK_H

#include <stdint.h>

void ledbank_init(void);
/* Returns 0 when lit, -1 when refused (a shutdown has been latched). */
int ledbank_on(uint8_t channel, uint8_t level, uint64_t now);
void ledbank_off(uint64_t now);
/* The lit channel, or -1. */
int ledbank_active(void);
/* Tick the active channel was lit at (valid while one is lit). */
uint64_t ledbank_on_tick(void);
/* Tick of the last on-edge, or 0 if none yet; has_flashed says which. */
uint64_t ledbank_last_on_tick(void);
int ledbank_has_flashed(void);

#endif
