/* Every safety path: argument limits, heartbeat loss and its shorten-only
 * timeout, the LED on-time deadline (also against a late main loop), the
 * flash-rate cap, e-stop, host stop, and when a shutdown may clear. */
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdint.h>
#include <cmocka.h>

#include "fake_hal.h"
#include "fw.h"
#include "ledbank.h"
#include "safety.h"

#define T0 5000000u

static int setup(void **state)
{
    (void)state;
    fake_reset(T0);
    return 0;
}

static int lit_count(void)
{
    int n = 0;
    for (int i = 0; i < 256; i++)
        n += fake_leds[i] != 0;
    return n;
}

static uint8_t shutdown_msg_reason(void)
{
    const struct rx_frame *f = fake_find_msg(MSG_SHUTDOWN, 0);
    assert_non_null(f);
    return f->payload[1];
}

static void step_arguments_rejected(void **state)
{
    (void)state;
    /* led, level */
    assert_int_equal(fake_error_code(fake_plan_step(0, 150, 1, 0, 1000, 40000, 1)), ERR_BAD_ARGUMENT);
    assert_int_equal(fake_error_code(fake_plan_step(0, 254, 1, 0, 1000, 40000, 1)), ERR_BAD_ARGUMENT);
    assert_int_equal(fake_error_code(fake_plan_step(0, 3, 0, 0, 1000, 40000, 1)), ERR_BAD_ARGUMENT);
    assert_int_equal(fake_error_code(fake_plan_step(0, 255, 7, 0, 1000, 40000, 1)), ERR_BAD_ARGUMENT);
    assert_int_equal(fake_error_code(fake_plan_step(0, 3, 1, 0, 0, 40000, 1)), ERR_BAD_ARGUMENT);
    /* on-time: settle + exposure <= 250 ms, including u32 overflow tricks */
    assert_int_equal(fake_error_code(fake_plan_step(0, 3, 1, 1, FW_MAX_LED_ON_US, 400000, 1)),
                     ERR_ON_TIME_TOO_LONG);
    assert_int_equal(fake_error_code(fake_plan_step(0, 3, 1, 0xffffffffu, 2, 400000, 1)),
                     ERR_ON_TIME_TOO_LONG);
    /* period: >= settle + exposure + gap, and >= the flash-rate period */
    assert_int_equal(fake_error_code(fake_plan_step(0, 3, 1, 10000, 30000, 40999, 1)),
                     ERR_PERIOD_TOO_SHORT);
    assert_int_equal(fake_error_code(fake_plan_step(0, 3, 1, 0, 1000, FW_MIN_PERIOD_US - 1, 1)),
                     ERR_PERIOD_TOO_SHORT);
    assert_int_equal(fake_error_code(fake_plan_step(0, 3, 1, 10000, 30000, 41000, 1)), 0);
    const struct rx_frame *f = fake_call_id(CMD_GET_STATUS);
    assert_int_equal(fake_le(f->payload + 4, 2), 1);  /* only the good one stored */
}

static void heartbeat_loss_shuts_down_dark(void **state)
{
    (void)state;
    fake_heartbeat(0);
    for (uint16_t i = 0; i < 40; i++)
        fake_plan_step(i, (uint8_t)i, 255, 1000, 200000, 240000, 0x0003);
    uint64_t start = T0 + 1000;
    fake_plan_start(start);
    fake_run_until(start + 3000000);
    /* Heartbeat at T0, 1000 ms timeout: shut down at the first tick past it. */
    const struct fake_event *last = &fake_events[fake_n_events - 1];
    assert_int_equal(last->kind, 'S');
    assert_string_equal(last->name, "heartbeat_lost");
    assert_int_equal(last->tick, T0 + 1000000 + 1);
    assert_int_equal(shutdown_msg_reason(), REASON_HEARTBEAT_LOST);
    assert_int_equal(lit_count(), 0);
    assert_int_equal(fake_triggers, 0);
    /* LED 4 was lit (step 4 starts at 960 ms); it went off at the shutdown. */
    const struct fake_event *off = &fake_events[fake_n_events - 2];
    assert_int_equal(off->kind, 'L');
    assert_int_equal(off->b, 0);
    assert_int_equal(off->tick, last->tick);
    assert_false(fw_next_deadline() != FW_NO_DEADLINE);
}

static void heartbeat_can_shorten_never_lengthen(void **state)
{
    (void)state;
    assert_int_equal(fake_error_code(fake_heartbeat(FW_HEARTBEAT_TIMEOUT_MS + 1)), ERR_BAD_ARGUMENT);
    assert_int_equal(fake_error_code(fake_heartbeat(FW_MIN_HEARTBEAT_TIMEOUT_MS - 1)), ERR_BAD_ARGUMENT);
    assert_int_equal(fake_error_code(fake_heartbeat(100)), 0);
    fake_run_until(T0 + 100000);
    assert_int_equal(fake_count('S'), 0);
    fake_run_until(T0 + 100001);
    assert_int_equal(fake_count('S'), 1);
}

static void heartbeat_only_shortens_until_the_next_arm(void **state)
{
    (void)state;
    /* Issue 17: after heartbeat(500), heartbeat(1000) lengthened it. */
    assert_int_equal(fake_error_code(fake_heartbeat(500)), 0);
    assert_int_equal(fake_error_code(fake_heartbeat(1000)), ERR_HEARTBEAT_LONGER);
    assert_int_equal(fake_error_code(fake_heartbeat(501)), ERR_HEARTBEAT_LONGER);
    assert_int_equal(safety_heartbeat_timeout_ms(), 500);
    assert_int_equal(fake_error_code(fake_heartbeat(400)), 0);
    assert_int_equal(fake_error_code(fake_heartbeat(400)), 0);  /* equal is no longer */
    assert_int_equal(fake_error_code(fake_heartbeat(0)), 0);    /* keeps 400 */
    fake_run_until(T0 + 400000);
    assert_int_equal(fake_count('S'), 0);
    fake_run_until(T0 + 400001);
    assert_int_equal(safety_reason(), REASON_HEARTBEAT_LOST);
    /* Lapsed, the watchdog is disarmed; the heartbeat that re-arms it may
     * set a longer timeout, and is then held to it. */
    uint64_t t = fake_now + 1000;
    fake_now = t;
    assert_int_equal(fake_error_code(fake_heartbeat(1000)), 0);
    assert_int_equal(safety_heartbeat_timeout_ms(), 1000);
    assert_int_equal(fake_error_code(fake_call_id(CMD_CLEAR_SHUTDOWN)), 0);
    assert_int_equal(fake_error_code(fake_heartbeat(FW_HEARTBEAT_TIMEOUT_MS)), 0);
    fake_run_until(t + 1000000);
    assert_false(safety_latched());
    fake_run_until(t + 1000001);
    assert_int_equal(safety_reason(), REASON_HEARTBEAT_LOST);
}

static void heartbeats_keep_it_alive(void **state)
{
    (void)state;
    fake_heartbeat(0);
    for (int i = 1; i <= 20; i++) {
        fake_run_until(T0 + (uint64_t)i * 500000);
        fake_heartbeat(0);
    }
    assert_int_equal(fake_count('S'), 0);
}

static void led_on_time_cut(void **state)
{
    (void)state;
    /* Light an LED behind the sequencer's back, as a stuck timer would:
     * its own deadline cuts it the tick its on-time reaches the limit. */
    assert_int_equal(ledbank_on(12, 100, T0), 0);
    assert_int_equal(fw_next_deadline(), T0 + FW_MAX_LED_ON_US);
    fake_run_until(T0 + FW_MAX_LED_ON_US - 1);
    assert_int_equal(fake_leds[12], 100);
    fake_run_until(T0 + FW_MAX_LED_ON_US);
    assert_int_equal(fake_leds[12], 0);
    assert_int_equal(shutdown_msg_reason(), REASON_LED_ON_TIME);
    const struct fake_event *off = &fake_events[fake_n_events - 2];
    assert_int_equal(off->kind, 'L');
    assert_int_equal(off->tick, T0 + FW_MAX_LED_ON_US);
}

static void step_reaching_the_on_time_limit_refused(void **state)
{
    (void)state;
    /* Issue 17: settle 0 + exposure 250,000 us was accepted and its LED
     * stayed on past the limit.  Planned on-times must stay below it. */
    assert_int_equal(fake_error_code(fake_plan_step(0, 3, 1, 0, FW_MAX_LED_ON_US, 300000, 1)),
                     ERR_ON_TIME_TOO_LONG);
    assert_int_equal(fake_error_code(fake_plan_step(0, 3, 1, 1, FW_MAX_LED_ON_US - 1, 300000, 1)),
                     ERR_ON_TIME_TOO_LONG);
    assert_int_equal(fake_error_code(fake_plan_step(0, 3, 1, 1, FW_MAX_LED_ON_US - 2, 300000, 1)), 0);
    const struct rx_frame *f = fake_call_id(CMD_GET_STATUS);
    assert_int_equal(fake_le(f->payload + 4, 2), 1);
}

static void late_rise_cannot_stretch_the_pulse(void **state)
{
    (void)state;
    /* A step 1 ms below the limit whose trigger rises 2 ms late (a busy
     * main loop): the sequencer's off would come 1 ms past the limit; the
     * LED bank's deadline cuts it at the limit and latches led_on_time. */
    fake_heartbeat(0);
    fake_plan_step(0, 7, 50, 1000, FW_MAX_LED_ON_US - 2000, 300000, 1);
    uint64_t start = T0 + 1000;
    fake_plan_start(start);
    fake_wake_at(start);
    assert_int_equal(fake_leds[7], 50);
    assert_int_equal(fake_triggers, 0);
    fake_wake_at(start + 3000);
    assert_int_equal(fake_triggers, 1);
    fake_run_until(start + 300000);
    assert_int_equal(shutdown_msg_reason(), REASON_LED_ON_TIME);
    const struct fake_event *e = fake_events;
    size_t i = 0;
    while (!(e[i].kind == 'L' && e[i].b == 0))
        i++;
    assert_int_equal(e[i].tick, start + FW_MAX_LED_ON_US);
    assert_int_equal(fake_count_msgs(MSG_FRAME_REPORT), 0);
}

static void cut_wins_over_a_sequencer_off_in_the_same_pass(void **state)
{
    (void)state;
    /* The main loop wakes once, 2 ms after both the step's LED-off and the
     * on-time deadline: before, the sequencer's off ran first and hid the
     * 252 ms pulse; now the cut runs first and latches. */
    fake_heartbeat(0);
    fake_plan_step(0, 7, 50, 0, FW_MAX_LED_ON_US - 1, 300000, 1);
    uint64_t start = T0 + 1000;
    fake_plan_start(start);
    fake_wake_at(start);
    fake_wake_at(start + FW_MAX_LED_ON_US + 2000);
    assert_int_equal(fake_leds[7], 0);
    assert_int_equal(fake_triggers, 0);
    assert_int_equal(safety_reason(), REASON_LED_ON_TIME);
}

static void any_off_after_the_limit_latches(void **state)
{
    (void)state;
    /* Whoever turns an LED off (an abort here), a pulse that reached the
     * limit is reported. */
    assert_int_equal(ledbank_on(4, 1, T0), 0);
    ledbank_off(T0 + FW_MAX_LED_ON_US - 1);
    assert_false(safety_latched());
    assert_int_equal(ledbank_on(4, 1, T0 + 1000000), 0);
    ledbank_off(T0 + 1000000 + FW_MAX_LED_ON_US);
    assert_int_equal(safety_reason(), REASON_LED_ON_TIME);
}

static void flash_rate_cap(void **state)
{
    (void)state;
    assert_int_equal(ledbank_on(1, 10, T0), 0);
    ledbank_off(T0 + 1000);
    assert_int_equal(ledbank_on(2, 10, T0 + FW_MIN_FLASH_INTERVAL_US - 1), -1);
    assert_int_equal(fake_leds[2], 0);
    assert_int_equal(shutdown_msg_reason(), REASON_FLASH_RATE);
}

static void only_one_led_ever(void **state)
{
    (void)state;
    assert_int_equal(ledbank_on(1, 10, T0), 0);
    assert_int_equal(ledbank_on(2, 10, T0 + FW_MIN_FLASH_INTERVAL_US), 0);
    assert_int_equal(lit_count(), 1);
    assert_int_equal(fake_leds[2], 10);
    /* LED 1 went off before LED 2 came on. */
    assert_int_equal(fake_events[1].kind, 'L');
    assert_int_equal(fake_events[1].a, 1);
    assert_int_equal(fake_events[1].b, 0);
    assert_int_equal(fake_events[2].a, 2);
}

static void restart_right_after_abort_refused(void **state)
{
    (void)state;
    fake_heartbeat(0);
    fake_plan_step(0, 1, 1, 0, 1000, 40000, 1);
    fake_plan_start(T0 + 1000);
    fake_run_until(T0 + 1500);
    fake_call_id(CMD_PLAN_ABORT);
    assert_int_equal(fake_error_code(fake_plan_start(T0 + 10000)), ERR_PERIOD_TOO_SHORT);
    assert_int_equal(fake_error_code(fake_plan_start(T0 + 1000 + FW_MIN_PERIOD_US)), 0);
}

static void estop_latches_until_released(void **state)
{
    (void)state;
    fake_estop = 1;
    fw_poll();
    assert_int_equal(shutdown_msg_reason(), REASON_ESTOP);
    assert_int_equal(fake_error_code(fake_call_id(CMD_CLEAR_SHUTDOWN)), ERR_CAUSE_PRESENT);
    fake_estop = 0;
    assert_int_equal(fake_error_code(fake_call_id(CMD_CLEAR_SHUTDOWN)), 0);
    assert_false(safety_latched());
}

static void host_stop_and_first_reason_wins(void **state)
{
    (void)state;
    fake_call_id(CMD_EMERGENCY_STOP);
    fake_estop = 1;
    fw_poll();
    assert_int_equal(safety_reason(), REASON_HOST_REQUEST);
    assert_int_equal(fake_count_msgs(MSG_SHUTDOWN), 1);
    const struct rx_frame *f = fake_call_id(CMD_GET_STATUS);
    assert_int_equal(f->payload[1], STATE_SHUTDOWN);
    assert_int_equal(f->payload[6], REASON_HOST_REQUEST);
}

static void clear_rules_for_heartbeat_loss(void **state)
{
    (void)state;
    assert_int_equal(fake_error_code(fake_call_id(CMD_CLEAR_SHUTDOWN)), ERR_NOT_SHUTDOWN);
    fake_heartbeat(50);
    fake_run_until(T0 + 60000);
    assert_int_equal(safety_reason(), REASON_HEARTBEAT_LOST);
    assert_int_equal(fake_error_code(fake_call_id(CMD_CLEAR_SHUTDOWN)), ERR_CAUSE_PRESENT);
    assert_int_equal(fake_error_code(fake_heartbeat(0)), 0);  /* allowed in shutdown */
    assert_int_equal(fake_error_code(fake_call_id(CMD_CLEAR_SHUTDOWN)), 0);
    const struct rx_frame *f = fake_call_id(CMD_GET_STATUS);
    assert_int_equal(f->payload[1], STATE_IDLE);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test_setup(step_arguments_rejected, setup),
        cmocka_unit_test_setup(heartbeat_loss_shuts_down_dark, setup),
        cmocka_unit_test_setup(heartbeat_can_shorten_never_lengthen, setup),
        cmocka_unit_test_setup(heartbeats_keep_it_alive, setup),
        cmocka_unit_test_setup(heartbeat_only_shortens_until_the_next_arm, setup),
        cmocka_unit_test_setup(led_on_time_cut, setup),
        cmocka_unit_test_setup(step_reaching_the_on_time_limit_refused, setup),
        cmocka_unit_test_setup(late_rise_cannot_stretch_the_pulse, setup),
        cmocka_unit_test_setup(cut_wins_over_a_sequencer_off_in_the_same_pass, setup),
        cmocka_unit_test_setup(any_off_after_the_limit_latches, setup),
        cmocka_unit_test_setup(flash_rate_cap, setup),
        cmocka_unit_test_setup(only_one_led_ever, setup),
        cmocka_unit_test_setup(restart_right_after_abort_refused, setup),
        cmocka_unit_test_setup(estop_latches_until_released, setup),
        cmocka_unit_test_setup(host_stop_and_first_reason_wins, setup),
        cmocka_unit_test_setup(clear_rules_for_heartbeat_loss, setup),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
