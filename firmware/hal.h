/* The hardware the portable core needs, and nothing more.
 *
 * Each port (native POSIX process, stm32f4) implements these.  The core
 * calls them from one thread of control (the main loop); the port feeds
 * received bytes in with fw_rx() and runs fw_poll() at fw_next_deadline().
 */
#ifndef FACEDOME_HAL_H
#define FACEDOME_HAL_H

#include <stddef.h>
#include <stdint.h>

/* Monotonic clock, 1 MHz (FW_TICK_HZ), never wraps in practice (64 bit). */
uint64_t hal_ticks(void);

/* Drive one LED channel (0..FW_N_LEDS-1) at level (0 = off).  The core
 * guarantees that at most one channel is non-zero at any time. */
void hal_set_led(uint8_t channel, uint8_t level);

/* Drive all camera trigger lines at once: bit i high = line i asserted. */
void hal_set_triggers(uint16_t mask);

/* Queue bytes to the host.  May drop them when the link is full: the host
 * retransmits commands, and async reports carry their own step numbers.
 * Each call carries exactly one whole frame, so a packet transport (HID
 * report, CAN segments) can send it as a unit. */
void hal_write(const uint8_t *data, size_t n);

/* Why the controller last reset (RESET_* in proto_gen.h). */
uint8_t hal_reset_cause(void);

/* Non-zero while the emergency-stop input is asserted. */
int hal_estop_active(void);

/* Pin-event trace hooks, called right after the pin changed, with the tick
 * it changed at.  Ports without a trace make them empty. */
void hal_trace_led(uint64_t tick, uint8_t channel, uint8_t level);
void hal_trace_triggers(uint64_t tick, uint16_t mask, int rising);
void hal_trace_shutdown(uint64_t tick, const char *reason_name);

/* ---- the sensor head: suction pump, vent valve, fiber source LED */

/* Pump motor duty, 0..FW_PUMP_PWM_MAX (permille). */
void hal_set_pump(uint16_t pwm);
/* The vent valve is normally open: 1 = open (coil off), 0 = closed. */
void hal_set_vent(int open);
/* Fiber source LED level, 0 = off. */
void hal_set_source(uint8_t level);
/* Pressure sensor, 12-bit ADC code: 0 = no vacuum, 4095 = full scale
 * (FW_PRESSURE_FULL_SCALE_KPA_X100) or a broken sensor. */
uint16_t hal_vacuum_adc(void);
void hal_trace_pump(uint64_t tick, uint16_t pwm);
void hal_trace_vent(uint64_t tick, int open);
void hal_trace_source(uint64_t tick, uint8_t level);
void hal_trace_vacuum(uint64_t tick, uint16_t kpa_x100);

#ifdef FACEDOME_SIM_COMMANDS
/* The simulated membrane's extra leak, 1/1000 of the pump's flow. */
void hal_sim_set_leak(uint16_t leak_permille);
#endif

#endif
