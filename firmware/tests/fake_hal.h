/* A fake HAL for the unit tests: a clock the test sets, pins it records,
 * and a host side that sends commands and reads back what the core sent. */
#ifndef FACEDOME_FAKE_HAL_H
#define FACEDOME_FAKE_HAL_H

#include <stddef.h>
#include <stdint.h>

#include "plant.h"
#include "proto_gen.h"

struct fake_event {
    uint64_t tick;
    char kind;         /* 'L' LED, 'T' triggers, 'S' shutdown */
    uint32_t a, b;     /* LED: channel, level; TRIG: mask, rising */
    const char *name;  /* SHUTDOWN: reason name */
};

struct rx_frame {
    uint8_t seq;
    uint8_t payload[64];
    size_t n;
};

#define FAKE_MAX_EVENTS 8192
#define FAKE_MAX_FRAMES 2048

extern uint64_t fake_now;
extern int fake_estop;
extern struct fake_event fake_events[FAKE_MAX_EVENTS];
extern size_t fake_n_events;
extern uint8_t fake_leds[256];
extern uint16_t fake_triggers;
extern struct rx_frame fake_frames[FAKE_MAX_FRAMES];  /* MCU -> host */
extern size_t fake_n_frames;

/* The sensor head: its outputs as driven, its trace (kept apart from
 * fake_events so the LED/trigger tests see only their own pins), and the
 * simulated pneumatics the pressure sensor reads. */
struct head_event {
    uint64_t tick;
    char kind;         /* 'P' pump pwm, 'V' vent open, 'C' source level, 'A' vacuum */
    uint32_t value;
};
#define FAKE_MAX_HEAD_EVENTS 16384
extern struct head_event fake_head_events[FAKE_MAX_HEAD_EVENTS];
extern size_t fake_n_head_events;
extern uint16_t fake_pump_pwm;
extern int fake_vent_open;
extern uint8_t fake_source;
extern struct plant fake_plant;
/* >= 0: the ADC reads this code instead of the plant (a broken sensor). */
extern int fake_adc_override;

/* Fresh clock at `now`, fresh pins, fw_init(). */
void fake_reset(uint64_t now);
/* Raw bytes to the firmware. */
void fake_rx(const uint8_t *data, size_t n);
/* Sends payload in a frame with the next host seq; returns the MCU's
 * answer frame (the last frame it sent), or NULL if it sent nothing. */
const struct rx_frame *fake_call(const uint8_t *payload, size_t n);
const struct rx_frame *fake_call_id(uint8_t cmd_id);
const struct rx_frame *fake_heartbeat(uint16_t timeout_ms);
const struct rx_frame *fake_plan_step(uint16_t index, uint8_t led, uint8_t level,
                                      uint32_t settle_us, uint32_t exposure_us,
                                      uint32_t period_us, uint16_t mask);
const struct rx_frame *fake_plan_start(uint64_t start_tick);
const struct rx_frame *fake_pump_set(uint16_t setpoint, uint16_t tolerance, uint16_t settle_ms);
const struct rx_frame *fake_source_led(uint8_t level);
/* Last head event of a kind, or NULL. */
const struct head_event *fake_last_head(char kind);
/* Error code of an answer (0 when it is not an error message). */
int fake_error_code(const struct rx_frame *f);
/* Advances the clock to `tick`, running every event at its exact deadline. */
void fake_run_until(uint64_t tick);
/* A late main loop: the clock jumps to `tick` and one pass runs there,
 * with every event due since then (none ran at its own deadline). */
void fake_wake_at(uint64_t tick);
/* Number of recorded events of one kind, and frames with a msg id. */
size_t fake_count(char kind);
size_t fake_count_msgs(uint8_t msg_id);
const struct rx_frame *fake_find_msg(uint8_t msg_id, size_t nth);
uint64_t fake_le(const uint8_t *p, int nbytes);

#endif
