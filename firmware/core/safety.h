/* Latched safety shutdown and the watchdogs that trigger it.
 *
 * Nothing the host sends can lift these limits: the heartbeat timeout can
 * be shortened, never lengthened past FW_HEARTBEAT_TIMEOUT_MS, and while
 * the watchdog is armed not even up to it: the first heartbeat arms it,
 * an expiry (heartbeat_lost) disarms it until the next heartbeat re-arms
 * it, and only an arming heartbeat may choose a longer timeout; a shutdown
 * clears only on request and only once its cause is gone.  On shutdown all
 * LEDs go off and all trigger lines go low before anything is reported. */
#ifndef FACEDOME_SAFETY_H
#define FACEDOME_SAFETY_H

#include <stdint.h>

void safety_init(void);
/* Latches a shutdown (the first reason wins); safe to call repeatedly. */
void safety_shutdown(uint64_t now, uint8_t reason);
int safety_latched(void);
uint8_t safety_reason(void);

/* Heartbeat watchdog: armed by the first heartbeat command.  beat() is
 * that command's effect at a given tick (the simulator's modelled host
 * calls it too). */
void safety_heartbeat_beat(uint64_t tick);
int safety_heartbeat_armed(void);
uint16_t safety_heartbeat_timeout_ms(void);

/* Checks the watchdogs: heartbeat expiry, e-stop.  (The LED on-time cut
 * is the LED bank's own deadline: ledbank.h.) */
void safety_poll(uint64_t now);
/* Tick of the next watchdog expiry, or FW_NO_DEADLINE. */
uint64_t safety_deadline(void);

#endif
