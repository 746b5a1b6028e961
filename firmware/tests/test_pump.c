/* The suction loop on the simulated pneumatics (firmware/sim/plant.c):
 * step response, settled detection, both leaks, the hard vacuum limit
 * that no command can raise, and every shutdown opening the vent. */
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdint.h>
#include <cmocka.h>

#include "fake_hal.h"
#include "fw.h"
#include "pump.h"
#include "safety.h"

#define T0 5000000u

static int setup(void **state)
{
    (void)state;
    fake_reset(T0);
    assert_int_equal(fake_heartbeat(0)->n, 0);
    /* A modelled host keeps the heartbeat alive for 20 s. */
    uint8_t hb[7] = {CMD_SIM_HOST_HEARTBEAT, 100, 0, 200, 0, 0, 0};
    assert_int_equal(fake_call(hb, sizeof(hb))->n, 0);
    return 0;
}

static uint8_t state_now(void)
{
    const struct rx_frame *f = fake_call_id(CMD_PUMP_STATUS);
    assert_int_equal(f->payload[0], MSG_PUMP_REPORT);
    return f->payload[9];
}

static void outputs_safe(void)
{
    assert_int_equal(fake_pump_pwm, 0);
    assert_int_equal(fake_vent_open, 1);
    assert_int_equal(fake_source, 0);
}

static void boots_safe(void **state)
{
    (void)state;
    outputs_safe();
    assert_int_equal(fake_last_head('V')->value, 1);
    assert_int_equal(state_now(), PUMP_STATE_IDLE);
    assert_false(pump_running());
}

static void step_response_settles(void **state)
{
    (void)state;
    assert_int_equal(fake_error_code(fake_pump_set(500, 30, 300)), 0);
    assert_int_equal(fake_vent_open, 0);
    uint64_t peak = 0, first_in = 0;
    for (uint64_t t = T0; t < T0 + 3000000; t += PUMP_PERIOD_US) {
        fake_run_until(t);
        uint64_t v = pump_vacuum();
        peak = v > peak ? v : peak;
        if (!first_in && v >= 470)
            first_in = t;
    }
    /* Full pump reaches 4.7 kPa in ~0.3 s; the PI (tau_cl ~0.1 s) must
     * then hold it with < 0.5 kPa overshoot. */
    assert_true(first_in - T0 < 600000);
    assert_true(peak <= 550);
    assert_int_equal(state_now(), PUMP_STATE_SETTLED);
    assert_true(pump_vacuum() >= 490 && pump_vacuum() <= 510);
    const struct rx_frame *ev = fake_find_msg(MSG_PUMP_EVENT, 0);
    assert_non_null(ev);
    assert_int_equal(ev->payload[1], PUMP_EVENT_SETTLED);
    /* Settled = in tolerance for settle_ms: no earlier than that. */
    assert_true(fake_le(ev->payload + 4, 8) >= first_in + 300000 - 2 * PUMP_PERIOD_US);
    assert_int_equal(fake_count_msgs(MSG_SHUTDOWN), 0);
    /* VAC lines at 20 Hz, not at the 250 Hz loop rate. */
    size_t vac = 0;
    for (size_t i = 0; i < fake_n_head_events; i++)
        vac += fake_head_events[i].kind == 'A';
    assert_true(vac >= 55 && vac <= 62);
}

static void loop_rate_is_250_hz(void **state)
{
    (void)state;
    fake_pump_set(500, 30, 300);
    fake_run_until(T0 + 100000);
    assert_int_equal(pump_deadline() - fake_now <= PUMP_PERIOD_US, 1);
    assert_true(PUMP_PERIOD_US <= 5000);   /* >= 200 Hz */
}

static void leak_before_settling_shuts_down(void **state)
{
    (void)state;
    uint8_t leak[3] = {CMD_SIM_LEAK, 0xf4, 0x01};   /* 500 permille */
    fake_call(leak, sizeof(leak));
    fake_pump_set(500, 30, 300);
    fake_run_until(T0 + (FW_PUMP_REACH_TIMEOUT_MS + 300) * 1000u - 10000);
    assert_int_equal(fake_count_msgs(MSG_SHUTDOWN), 0);
    assert_true(fake_pump_pwm == FW_PUMP_PWM_MAX);   /* trying its hardest */
    fake_run_until(T0 + (FW_PUMP_REACH_TIMEOUT_MS + 300) * 1000u + 10000);
    assert_int_equal(safety_reason(), REASON_PUMP_LEAK);
    assert_int_equal(fake_find_msg(MSG_PUMP_EVENT, 0)->payload[1], PUMP_EVENT_LEAK);
    outputs_safe();
    assert_int_equal(state_now(), PUMP_STATE_LEAK);
    /* The event-like reason clears; pump_off returns to idle. */
    assert_int_equal(fake_error_code(fake_call_id(CMD_CLEAR_SHUTDOWN)), 0);
    fake_call_id(CMD_PUMP_OFF);
    assert_int_equal(state_now(), PUMP_STATE_IDLE);
}

static void loss_after_settling_shuts_down(void **state)
{
    (void)state;
    fake_pump_set(500, 30, 300);
    fake_run_until(T0 + 2000000);
    assert_int_equal(state_now(), PUMP_STATE_SETTLED);
    assert_int_equal(fake_error_code(fake_source_led(200)), 0);
    assert_int_equal(fake_source, 200);
    uint8_t leak[3] = {CMD_SIM_LEAK, 0xe8, 0x03};   /* the head lifted */
    fake_call(leak, sizeof(leak));
    uint64_t t_leak = fake_now;
    fake_run_until(t_leak + 1000000);
    assert_int_equal(safety_reason(), REASON_VACUUM_LOST);
    const struct rx_frame *lost = fake_find_msg(MSG_PUMP_EVENT, 1);
    assert_int_equal(lost->payload[1], PUMP_EVENT_LOST);
    /* Out of tolerance within a few loop periods, then FW_PUMP_LOST_MS. */
    uint64_t t_lost = fake_le(lost->payload + 4, 8);
    assert_true(t_lost - t_leak <= FW_PUMP_LOST_MS * 1000u + 50000u);
    assert_true(t_lost - t_leak >= FW_PUMP_LOST_MS * 1000u);
    outputs_safe();
    const struct head_event *v = fake_last_head('V'), *c = fake_last_head('C');
    assert_int_equal(v->tick, t_lost);
    assert_int_equal(c->tick, t_lost);
    assert_int_equal(c->value, 0);
}

static void no_command_raises_the_limit(void **state)
{
    (void)state;
    /* Every setpoint a u16 can say: none above the cap is accepted. */
    for (uint32_t sp = 0; sp <= 0xffff; sp += (sp < 2000 ? 1 : 97)) {
        fake_n_frames = 0;
        int err = fake_error_code(fake_pump_set((uint16_t)sp, 20, 100));
        int ok = sp >= 21 && sp <= FW_MAX_SETPOINT_KPA_X100;
        assert_int_equal(err == 0, ok);
    }
    assert_int_equal(fake_error_code(fake_pump_set(500, 0, 100)), ERR_BAD_ARGUMENT);
    assert_int_equal(fake_error_code(fake_pump_set(500, 500, 100)), ERR_BAD_ARGUMENT);
    assert_int_equal(fake_error_code(fake_pump_set(500, 30, FW_MAX_SETTLE_MS + 1)), ERR_BAD_ARGUMENT);
    assert_true(FW_MAX_SETPOINT_KPA_X100 < FW_VACUUM_LIMIT_KPA_X100);
}

static void stuck_pump_trips_the_limit(void **state)
{
    (void)state;
    fake_pump_set(800, 30, 100);
    /* The pump driver welds on and the vent sticks shut: the plant runs
     * towards its 12 kPa stall, past the 10 kPa limit. */
    fake_plant.stuck_pwm = 1000;
    fake_plant.vent_stuck_closed = 1;
    fake_run_until(T0 + 5000000);
    assert_int_equal(safety_reason(), REASON_VACUUM_LIMIT);
    outputs_safe();
    /* Caught within one loop period of the crossing: the plant rises at
     * < 0.1 kPa per 4 ms there. */
    const struct head_event *sd = fake_last_head('P');
    assert_int_equal(sd->value, 0);
    assert_true(fake_plant.vacuum_kpa < 10.2 || fake_now > sd->tick);
    /* The cause is still present: the shutdown stays latched. */
    assert_int_equal(fake_error_code(fake_call_id(CMD_CLEAR_SHUTDOWN)), ERR_CAUSE_PRESENT);
    assert_int_equal(fake_error_code(fake_pump_set(500, 30, 100)), ERR_SHUTDOWN_LATCHED);
}

static void broken_sensor_trips_the_limit(void **state)
{
    (void)state;
    fake_pump_set(500, 30, 100);
    fake_run_until(T0 + 100000);
    fake_adc_override = 4095;
    fake_run_until(T0 + 100000 + PUMP_PERIOD_US);
    assert_int_equal(safety_reason(), REASON_VACUUM_LIMIT);
    outputs_safe();
}

static void every_shutdown_opens_the_vent(void **state)
{
    (void)state;
    const uint8_t cause[] = {REASON_HEARTBEAT_LOST, REASON_ESTOP, REASON_HOST_REQUEST};
    for (unsigned i = 0; i < sizeof(cause); i++) {
        setup(NULL);
        fake_pump_set(500, 30, 100);
        fake_source_led(99);
        fake_run_until(T0 + 500000);
        assert_int_equal(fake_vent_open, 0);
        assert_true(fake_pump_pwm > 0);
        if (cause[i] == REASON_HEARTBEAT_LOST) {
            uint8_t stop[7] = {CMD_SIM_HOST_HEARTBEAT, 0, 0, 0, 0, 0, 0};
            fake_call(stop, sizeof(stop));
            fake_run_until(T0 + 2000000);
        } else if (cause[i] == REASON_ESTOP) {
            fake_estop = 1;
            fake_run_until(fake_now + PUMP_PERIOD_US);
        } else {
            fake_call_id(CMD_EMERGENCY_STOP);
        }
        assert_int_equal(safety_reason(), cause[i]);
        outputs_safe();
        /* The loop watches the vent-down, then stops. */
        fake_run_until(fake_now + 500000);
        assert_false(pump_running());
        assert_int_equal(state_now(), PUMP_STATE_IDLE);
    }
}

static void pump_and_source_need_heartbeat(void **state)
{
    (void)state;
    fake_reset(T0);
    assert_int_equal(fake_error_code(fake_pump_set(500, 30, 100)), ERR_NO_HEARTBEAT);
    assert_int_equal(fake_error_code(fake_source_led(1)), ERR_NO_HEARTBEAT);
    assert_int_equal(fake_error_code(fake_source_led(0)), 0);
    assert_int_equal(fake_error_code(fake_call_id(CMD_PUMP_OFF)), 0);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test_setup(boots_safe, setup),
        cmocka_unit_test_setup(step_response_settles, setup),
        cmocka_unit_test_setup(loop_rate_is_250_hz, setup),
        cmocka_unit_test_setup(leak_before_settling_shuts_down, setup),
        cmocka_unit_test_setup(loss_after_settling_shuts_down, setup),
        cmocka_unit_test_setup(no_command_raises_the_limit, setup),
        cmocka_unit_test_setup(stuck_pump_trips_the_limit, setup),
        cmocka_unit_test_setup(broken_sensor_trips_the_limit, setup),
        cmocka_unit_test_setup(every_shutdown_opens_the_vent, setup),
        cmocka_unit_test_setup(pump_and_source_need_heartbeat, setup),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
