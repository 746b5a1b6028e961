/* Virtual time, as the native port's --virtual-time runs it (vclock.c):
 * the clock jumps from event to event while the firmware is busy and
 * stands still when it is idle.  A 2 x 150-step plan fires every trigger
 * at exactly its scheduled tick, and a modelled host heartbeat that stops
 * turns everything off within the timeout plus one pump-loop period. */
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdint.h>
#include <cmocka.h>

#include "fake_hal.h"
#include "fw.h"
#include "pump.h"
#include "vclock.h"

#define N_LED 150
#define PERIOD 40000u
static const uint32_t exposure_us[2] = {4000, 24000};

static int setup(void **state)
{
    (void)state;
    fake_reset(VCLOCK_START_TICK);
    fake_heartbeat(0);
    return 0;
}

static void model_host(uint16_t period_ms, uint32_t count)
{
    uint8_t b[7] = {CMD_SIM_HOST_HEARTBEAT, (uint8_t)period_ms, (uint8_t)(period_ms >> 8),
                    (uint8_t)count, (uint8_t)(count >> 8), (uint8_t)(count >> 16), 0};
    assert_int_equal(fake_error_code(fake_call(b, sizeof(b))), 0);
}

/* The native main loop with no input pending; returns the jumps made. */
static size_t run_virtual(void)
{
    size_t jumps = 0;
    for (;;) {
        fw_poll();
        uint64_t next = vclock_next(fake_now);
        if (next == fake_now)
            return jumps;
        fake_now = next;
        jumps++;
    }
}

static void upload_two_passes(void)
{
    for (uint16_t k = 0; k < 2 * N_LED; k++)
        assert_int_equal(fake_error_code(fake_plan_step(k, (uint8_t)(k % N_LED), 255, 1000,
                                                        exposure_us[k / N_LED], PERIOD, 0x0003)), 0);
}

static void idle_clock_stands_still(void **state)
{
    (void)state;
    model_host(100, 5);
    assert_int_equal(run_virtual(), 0);
    assert_int_equal(fake_now, VCLOCK_START_TICK);
}

static void every_trigger_on_its_tick(void **state)
{
    (void)state;
    model_host(100, 140);   /* 14 s of heartbeats for a 12 s plan */
    upload_two_passes();
    uint64_t start = fake_now + 100000;
    assert_int_equal(fake_error_code(fake_plan_start(start)), 0);
    fake_n_events = 0;
    size_t jumps = run_virtual();
    assert_int_equal(fake_count_msgs(MSG_PLAN_DONE), 1);
    assert_int_equal(fake_count_msgs(MSG_SHUTDOWN), 0);
    /* Rises and falls: exactly at t0 + settle and + exposure. */
    size_t rises = 0;
    for (size_t i = 0; i < fake_n_events; i++) {
        const struct fake_event *e = &fake_events[i];
        if (e->kind != 'T')
            continue;
        size_t k = rises;
        uint64_t t0 = start + (uint64_t)k * PERIOD;
        if (e->b) {
            assert_int_equal(e->tick, t0 + 1000);
        } else {
            assert_int_equal(e->tick, t0 + 1000 + exposure_us[k / N_LED]);
            rises++;
        }
    }
    assert_int_equal(rises, 2 * N_LED);
    for (size_t k = 0; k < 2 * N_LED; k++) {
        const struct rx_frame *r = fake_find_msg(MSG_FRAME_REPORT, k);
        assert_int_equal(r->payload[21] & FRAME_FLAG_LATE, 0);
    }
    /* Ends at the end of the last period and then stands still. */
    assert_int_equal(fake_now, start + 2u * N_LED * PERIOD);
    /* One jump per edge, window close and heartbeat, not per microsecond. */
    assert_true(jumps < 2 * N_LED * 6 + 200);
}

static void heartbeat_loss_turns_everything_off(void **state)
{
    (void)state;
    const uint16_t hb_ms = 100;
    model_host(hb_ms, 30);   /* the host "dies" after 3 s */
    upload_two_passes();
    fake_pump_set(500, 30, 200);
    fake_source_led(50);
    uint64_t start = fake_now + 100000;
    assert_int_equal(fake_error_code(fake_plan_start(start)), 0);
    run_virtual();
    uint64_t last_beat = VCLOCK_START_TICK + 30u * hb_ms * 1000u;
    const struct rx_frame *sd = fake_find_msg(MSG_SHUTDOWN, 0);
    assert_non_null(sd);
    assert_int_equal(sd->payload[1], REASON_HEARTBEAT_LOST);
    const struct fake_event *s = NULL;
    for (size_t i = 0; i < fake_n_events; i++)
        if (fake_events[i].kind == 'S')
            s = &fake_events[i];
    assert_non_null(s);
    assert_true(s->tick > last_beat + FW_HEARTBEAT_TIMEOUT_MS * 1000u);
    assert_true(s->tick <= last_beat + FW_HEARTBEAT_TIMEOUT_MS * 1000u + PUMP_PERIOD_US);
    /* Everything off at that very tick. */
    assert_int_equal(fake_triggers, 0);
    for (int ch = 0; ch < 256; ch++)
        assert_int_equal(fake_leds[ch], 0);
    assert_int_equal(fake_last_head('P')->tick, s->tick);
    assert_int_equal(fake_last_head('P')->value, 0);
    assert_int_equal(fake_last_head('V')->value, 1);
    assert_int_equal(fake_last_head('C')->value, 0);
    /* Vented, the loop stops and so does the clock. */
    assert_false(fw_busy());
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test_setup(idle_clock_stands_still, setup),
        cmocka_unit_test_setup(every_trigger_on_its_tick, setup),
        cmocka_unit_test_setup(heartbeat_loss_turns_everything_off, setup),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
