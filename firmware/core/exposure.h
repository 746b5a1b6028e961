/* Exposure-active feedback: each camera drives a line back to the MCU
 * while its sensor integrates.  When a step's triggers rise, each of its
 * lines gets a window that closes when the step's period ends; within it
 * the first rising edge is the exposure start and the next falling edge
 * its end.  One exposure_report per line and step: at the falling edge,
 * or at the window's close with EXPOSURE_FLAG_NO_EXPOSURE / _NO_END.
 *
 * Edges arrive with the tick they happened at (timer capture or an ISR
 * timestamp on hardware, the native port's FIFO or its trigger echo), so
 * they may be fed some time after the fact; an edge before a window
 * opened belongs to an earlier frame and only updates the line level,
 * and one at or after its close closes the window first. */
#ifndef FACEDOME_EXPOSURE_H
#define FACEDOME_EXPOSURE_H

#include <stdint.h>

void exposure_init(void);
/* Opens windows for the lines in mask, from arm_tick to close_tick. */
void exposure_arm(uint16_t step, uint16_t mask, uint64_t arm_tick, uint64_t close_tick);
/* lines changed to `high` at tick. */
void exposure_edge(uint64_t tick, uint16_t lines, int high);
/* Closes windows whose close tick has come, reporting what is missing. */
void exposure_poll(uint64_t now);
uint64_t exposure_deadline(void);
/* Drops every open window without a report (plan aborted or shut down). */
void exposure_cancel(void);
int exposure_pending(void);
uint16_t exposure_levels(void);

#endif
