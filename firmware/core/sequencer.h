/* The sequencer: runs an uploaded plan of steps on the MCU clock.
 *
 * Step k starts at t0(k) = start_tick + sum of the earlier period_us:
 *   t0                          LED on (none for a dark frame)
 *   t0 + settle_us              the step's trigger lines rise
 *   t0 + settle_us + exposure   they fall, the LED goes off, frame_report
 *   t0 + period_us              the next step starts; plan_done after the last
 * Every time is computed from the schedule, never from when the previous
 * event actually ran, so lateness never accumulates.  Steps are checked
 * against the firmware limits when uploaded; a rejected step is not stored.
 * A step's planned on-time, settle + exposure, must stay below
 * FW_MAX_LED_ON_US; a late trigger rise stretches the real one, and the
 * LED bank's own deadline then cuts it and latches led_on_time. */
#ifndef FACEDOME_SEQUENCER_H
#define FACEDOME_SEQUENCER_H

#include <stdint.h>

/* A trigger that rises later than this after its tick gets FRAME_FLAG_LATE. */
#define SEQ_LATE_US 100u

void sequencer_init(void);
/* Runs every due event, reading hal_ticks() at each pin change. */
void sequencer_poll(void);
uint64_t sequencer_deadline(void);
/* Stops a running plan: triggers low, LED off; no plan_done. */
void sequencer_stop(uint64_t now);

int sequencer_running(void);
uint16_t sequencer_step(void);
uint16_t sequencer_n_steps(void);
uint16_t sequencer_triggers(void);

#endif
