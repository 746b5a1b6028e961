/* Virtual time (--virtual-time): the clock is a counter that only the main
 * loop moves.  Input is always handled at the current tick (commands take
 * no time); when no input is pending, the clock jumps straight to the next
 * scheduled event, but only while the firmware is busy (a plan, exposure
 * windows or the pump loop: fw_busy()).  Idle, it stands still, so a host
 * that uploads a plan at its own pace sees the same ticks every run.  The
 * heartbeat watchdog alone never moves the clock; a host heartbeat in
 * virtual time is modelled on the MCU clock with sim_host_heartbeat.
 * "No input pending" races with a host that sends several commands which
 * each make the firmware busy; sim_clock_hold(1) .. (0) brackets them. */
#ifndef FACEDOME_VCLOCK_H
#define FACEDOME_VCLOCK_H

#include <stdint.h>

#define VCLOCK_START_TICK 1000000u

/* The tick to jump to when no input is pending (== now: stand still). */
uint64_t vclock_next(uint64_t now);

#endif
