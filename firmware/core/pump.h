/* The sensor head's suction loop: pump (PWM), pressure sensor (ADC), the
 * normally-open vent valve and the fiber source LED.
 *
 * A PI loop at FW_PUMP_CONTROL_HZ holds the vacuum at the setpoint; the
 * state goes pumping -> settled once the vacuum has stayed within the
 * tolerance for settle_ms.  Two leaks latch a shutdown: not settled within
 * FW_PUMP_REACH_TIMEOUT_MS + settle_ms (pump_leak), or out of tolerance for
 * FW_PUMP_LOST_MS after settling (vacuum_lost).  Above
 * FW_VACUUM_LIMIT_KPA_X100 (or a sensor at full scale) the loop latches
 * vacuum_limit.  The limit is a compile-time constant and pump_set refuses
 * setpoints above FW_MAX_SETPOINT_KPA_X100: no command can raise it. */
#ifndef FACEDOME_PUMP_H
#define FACEDOME_PUMP_H

#include <stdint.h>

#define PUMP_PERIOD_US (1000000u / FW_PUMP_CONTROL_HZ)
/* Below this the chamber counts as vented and the loop stops. */
#define PUMP_VENTED_KPA_X100 5u
#define PUMP_VAC_TRACE_US 50000u   /* VAC trace lines at 20 Hz */

void pump_init(void);
void pump_poll(uint64_t now);
uint64_t pump_deadline(void);
/* Pump off, vent open, source off.  A pumping or settled pump goes idle;
 * a leak stays reported.  The loop keeps reading until vented. */
void pump_safe(uint64_t now);
/* Non-zero while the control loop is scheduled. */
int pump_running(void);
uint8_t pump_state(void);
uint16_t pump_vacuum(void);

/* ADC code -> kPa of vacuum x 100. */
uint16_t pump_adc_to_kpa_x100(uint16_t adc);

#endif
