/* Sequencer timing on a fake clock: every LED and trigger edge at exactly
 * its scheduled tick, frame reports with the actual edge ticks, plan_done
 * once at the end; abort and the plan_start/plan_step checks. */
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdint.h>
#include <cmocka.h>

#include "fake_hal.h"
#include "fw.h"

#define T0 5000000u

static int setup(void **state)
{
    (void)state;
    fake_reset(T0);
    assert_int_equal(fake_heartbeat(0)->n, 0);
    return 0;
}

struct st { uint8_t led, level; uint32_t settle, exposure, period; uint16_t mask; };

static const struct st plan10[10] = {
    {0, 255, 2000, 10000, 40000, 0x0003},
    {1, 200, 0, 20000, 40000, 0x0001},
    {2, 255, 5000, 30000, 50000, 0x0002},
    {255, 0, 1000, 10000, 40000, 0x0003},   /* dark frame */
    {149, 10, 3000, 15000, 34000, 0x0003},
    {5, 255, 2000, 10000, 40000, 0x0000},   /* LED without triggers */
    {6, 1, 2000, 200000, 250000, 0x0003},
    {7, 255, 2000, 10000, 40000, 0x8001},
    {8, 255, 247999, 2000, 260000, 0x0003}, /* one tick below the on-time cap */
    {9, 255, 2000, 10000, 40000, 0x0003},
};

static void upload(const struct st *p, int n)
{
    for (int i = 0; i < n; i++) {
        const struct rx_frame *f = fake_plan_step((uint16_t)i, p[i].led, p[i].level,
                                                  p[i].settle, p[i].exposure,
                                                  p[i].period, p[i].mask);
        assert_non_null(f);
        assert_int_equal(fake_error_code(f), 0);
    }
}

static void every_edge_on_its_tick(void **state)
{
    (void)state;
    upload(plan10, 10);
    uint64_t start = T0 + 100000;
    assert_int_equal(fake_error_code(fake_plan_start(start)), 0);
    fake_n_events = 0;
    fake_run_until(start + 850000);  /* the plan takes 834 ms */

    size_t e = 0;
    uint64_t t0 = start;
    for (int k = 0; k < 10; k++) {
        const struct st *s = &plan10[k];
        uint64_t rise = t0 + s->settle, fall = rise + s->exposure;
        if (s->led != 255) {
            assert_int_equal(fake_events[e].kind, 'L');
            assert_int_equal(fake_events[e].tick, t0);
            assert_int_equal(fake_events[e].a, s->led);
            assert_int_equal(fake_events[e].b, s->level);
            e++;
        }
        if (s->mask) {
            assert_int_equal(fake_events[e].kind, 'T');
            assert_int_equal(fake_events[e].tick, rise);
            assert_int_equal(fake_events[e].a, s->mask);
            assert_int_equal(fake_events[e].b, 1);
            e++;
            assert_int_equal(fake_events[e].kind, 'T');
            assert_int_equal(fake_events[e].tick, fall);
            assert_int_equal(fake_events[e].b, 0);
            e++;
        }
        if (s->led != 255) {
            assert_int_equal(fake_events[e].kind, 'L');
            assert_int_equal(fake_events[e].tick, fall);
            assert_int_equal(fake_events[e].b, 0);
            e++;
        }
        const struct rx_frame *r = fake_find_msg(MSG_FRAME_REPORT, (size_t)k);
        assert_non_null(r);
        assert_int_equal(fake_le(r->payload + 1, 2), k);
        assert_int_equal(fake_le(r->payload + 3, 2), s->mask);
        assert_int_equal(fake_le(r->payload + 5, 8), rise);
        assert_int_equal(fake_le(r->payload + 13, 8), fall);
        assert_int_equal(r->payload[21], s->led == 255 ? FRAME_FLAG_DARK : 0);
        t0 += s->period;
    }
    assert_int_equal(e, fake_n_events);  /* nothing else happened */
    assert_int_equal(fake_count_msgs(MSG_FRAME_REPORT), 10);
    assert_int_equal(fake_count_msgs(MSG_PLAN_DONE), 1);
    assert_int_equal(fake_count_msgs(MSG_SHUTDOWN), 0);
    assert_int_equal(fw_next_deadline() > t0, 1);
}

static void plan_done_at_the_end_of_the_last_period(void **state)
{
    (void)state;
    upload(plan10, 1);
    uint64_t start = T0 + 1000;
    fake_plan_start(start);
    fake_run_until(start + 40000 - 1);
    assert_int_equal(fake_count_msgs(MSG_PLAN_DONE), 0);
    fake_run_until(start + 40000);
    assert_int_equal(fake_count_msgs(MSG_PLAN_DONE), 1);
    /* And it can run again. */
    assert_int_equal(fake_error_code(fake_plan_start(fake_now + 40000)), 0);
}

static void late_poll_sets_late_flag_but_keeps_schedule(void **state)
{
    (void)state;
    upload(plan10, 2);
    uint64_t start = T0 + 1000;
    fake_plan_start(start);
    fake_now = start + 2000 + 500;  /* woke up 500 us after the rise tick */
    fw_poll();
    fake_run_until(start + 200000);
    const struct rx_frame *r0 = fake_find_msg(MSG_FRAME_REPORT, 0);
    const struct rx_frame *r1 = fake_find_msg(MSG_FRAME_REPORT, 1);
    assert_int_equal(r0->payload[21] & FRAME_FLAG_LATE, FRAME_FLAG_LATE);
    assert_int_equal(fake_le(r0->payload + 5, 8), start + 2500);
    /* Step 1 still starts at start + period: no drift. */
    assert_int_equal(fake_le(r1->payload + 5, 8), start + 40000);
    assert_int_equal(r1->payload[21], 0);
}

static void a_late_step_moves_the_next_one_rather_than_flash_too_fast(void **state)
{
    (void)state;
    upload(plan10, 2);
    uint64_t start = T0 + 1000;
    fake_plan_start(start);
    fake_now = start + 20000;       /* the host process woke 20 ms late: step 0 lights then */
    fw_poll();
    fake_run_until(start + 200000);
    /* step 1 was due 20 ms after that flash, inside the 25 ms cap: it lights at the cap */
    const struct rx_frame *r1 = fake_find_msg(MSG_FRAME_REPORT, 1);
    assert_non_null(r1);
    assert_int_equal(fake_le(r1->payload + 5, 8), start + 20000 + FW_MIN_FLASH_INTERVAL_US);
    assert_int_equal(fake_count_msgs(MSG_SHUTDOWN), 0);
    assert_int_equal(fake_count_msgs(MSG_PLAN_DONE), 1);
}

static void abort_turns_everything_off(void **state)
{
    (void)state;
    upload(plan10, 3);
    uint64_t start = T0 + 1000;
    fake_plan_start(start);
    fake_run_until(start + 3000);  /* LED 0 on, triggers high */
    assert_int_equal(fake_triggers, 0x0003);
    assert_int_equal(fake_leds[0], 255);
    fake_call_id(CMD_PLAN_ABORT);
    assert_int_equal(fake_triggers, 0);
    assert_int_equal(fake_leds[0], 0);
    fake_run_until(start + 1000000);
    assert_int_equal(fake_count_msgs(MSG_PLAN_DONE), 0);
    assert_int_equal(fake_count_msgs(MSG_FRAME_REPORT), 0);
}

static void start_checks(void **state)
{
    (void)state;
    assert_int_equal(fake_error_code(fake_plan_start(T0 + 1000)), ERR_PLAN_EMPTY);
    upload(plan10, 2);
    assert_int_equal(fake_error_code(fake_plan_start(T0)), ERR_START_IN_PAST);
    assert_int_equal(fake_error_code(fake_plan_start(T0 - 1)), ERR_START_IN_PAST);
    assert_int_equal(fake_error_code(fake_plan_start(T0 + FW_MAX_START_LEAD_US + 1)),
                     ERR_START_IN_PAST);
    assert_int_equal(fake_error_code(fake_plan_start(T0 + 1000)), 0);
    assert_int_equal(fake_error_code(fake_plan_start(T0 + 90000)), ERR_BUSY);
    assert_int_equal(fake_error_code(fake_call_id(CMD_PLAN_CLEAR)), ERR_BUSY);
    assert_int_equal(fake_error_code(fake_plan_step(2, 1, 1, 0, 1000, 40000, 1)), ERR_BUSY);
}

static void start_needs_heartbeat(void **state)
{
    (void)state;
    fake_reset(T0);
    upload(plan10, 1);
    assert_int_equal(fake_error_code(fake_plan_start(T0 + 1000)), ERR_NO_HEARTBEAT);
}

static void total_time_cap(void **state)
{
    (void)state;
    /* 241 steps of 250 ms = 60.25 s > 60 s. */
    for (uint16_t i = 0; i < 241; i++)
        assert_int_equal(fake_error_code(fake_plan_step(i, 1, 1, 0, 1000, 250000, 1)), 0);
    assert_int_equal(fake_error_code(fake_plan_start(T0 + 1000)), ERR_PLAN_TOO_LONG);
    assert_int_equal(fake_error_code(fake_call_id(CMD_PLAN_CLEAR)), 0);
    for (uint16_t i = 0; i < 240; i++)
        fake_plan_step(i, 1, 1, 0, 1000, 250000, 1);
    assert_int_equal(fake_error_code(fake_plan_start(T0 + 1000)), 0);
}

static void step_index_rules(void **state)
{
    (void)state;
    assert_int_equal(fake_error_code(fake_plan_step(1, 1, 1, 0, 1000, 40000, 1)), ERR_BAD_ARGUMENT);
    assert_int_equal(fake_error_code(fake_plan_step(0, 1, 1, 0, 1000, 40000, 1)), 0);
    assert_int_equal(fake_error_code(fake_plan_step(0, 2, 1, 0, 1000, 40000, 1)), 0);  /* overwrite */
    assert_int_equal(fake_error_code(fake_plan_step(FW_MAX_STEPS, 1, 1, 0, 1000, 40000, 1)),
                     ERR_BAD_ARGUMENT);
    for (uint16_t i = 1; i < FW_MAX_STEPS; i++)
        fake_plan_step(i, 1, 1, 0, 1000, 40000, 1);
    const struct rx_frame *f = fake_call_id(CMD_GET_STATUS);
    assert_int_equal(fake_le(f->payload + 4, 2), FW_MAX_STEPS);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test_setup(every_edge_on_its_tick, setup),
        cmocka_unit_test_setup(plan_done_at_the_end_of_the_last_period, setup),
        cmocka_unit_test_setup(late_poll_sets_late_flag_but_keeps_schedule, setup),
        cmocka_unit_test_setup(a_late_step_moves_the_next_one_rather_than_flash_too_fast, setup),
        cmocka_unit_test_setup(abort_turns_everything_off, setup),
        cmocka_unit_test_setup(start_checks, setup),
        cmocka_unit_test_setup(start_needs_heartbeat, setup),
        cmocka_unit_test_setup(total_time_cap, setup),
        cmocka_unit_test_setup(step_index_rules, setup),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
