/* The native port's HAL state: a pty master for the link (and optionally
 * an SLCAN pty), a pin-event trace file that the simulated cameras tail,
 * the simulated pneumatics, and a real or virtual clock. */
#ifndef FACEDOME_HAL_NATIVE_H
#define FACEDOME_HAL_NATIVE_H

#include <stdint.h>
#include <stdio.h>

enum native_link { LINK_PTY, LINK_SLCAN };

/* link_fd: non-blocking pty master; trace: open file or NULL. */
void hal_native_init(int link_fd, FILE *trace);
/* Switches to virtual time, starting at `start` ticks. */
void hal_native_virtual_time(uint64_t start);
int hal_native_is_virtual(void);
void hal_native_set_time(uint64_t tick);
/* CLOCK_MONOTONIC in microseconds, whatever the tick clock: the link's
 * idle gap is real time even while virtual time stands still. */
uint64_t hal_native_real_us(void);
/* Where answers go: the link that delivered the last bytes. */
void hal_native_route(enum native_link link);
void hal_native_slcan_fd(int fd);
/* Lines whose exposure-active input is driven from outside (the FIFO);
 * the others echo their trigger as the exposure. */
void hal_native_mark_driven(uint16_t lines);
/* Delivers the echoed trigger edges to the core (after each fw_poll). */
void hal_native_drain_echo(void);
/* An exposure edge from outside, at `tick` (at most now), traced as EXP. */
void hal_native_exposure_in(unsigned line, int high, uint64_t tick);
void hal_native_set_leak(uint16_t leak_permille);

#endif
