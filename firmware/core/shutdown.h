/* Shutdown handlers: how each output is made safe, registered by its module.
 *
 * A module that drives an output (the sequencer's triggers, the LED bank,
 * the pump) registers, in its init, the function that makes that output safe.
 * An emergency stop (safety_shutdown) and the port's exit (fw_all_off) run
 * every registered handler, so neither needs to know which modules exist.
 * The handlers run in the order of their slots, not of registration: the
 * sequencer stops first (no step starts while the bank goes dark), then the
 * LEDs, then the pump.  (The shape of Klipper's shutdown handlers.) */
#ifndef FACEDOME_SHUTDOWN_H
#define FACEDOME_SHUTDOWN_H

#include <stdint.h>

enum shutdown_slot {
    SHUTDOWN_SEQUENCER,
    SHUTDOWN_LEDS,
    SHUTDOWN_PUMP,
    SHUTDOWN_N_SLOTS
};

typedef void (*shutdown_handler)(uint64_t now);

/* Sets the handler of `slot` (again at every init: the same function). */
void shutdown_register(enum shutdown_slot slot, shutdown_handler handler);

/* Runs every registered handler, in slot order. */
void shutdown_run(uint64_t now);

#endif
