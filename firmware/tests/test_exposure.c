/* Exposure-active feedback: one exposure_report per line and step with
 * the real edge ticks, or the flag that says what never came. */
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdint.h>
#include <cmocka.h>

#include "fake_hal.h"
#include "fw.h"

#define T0 5000000u
#define START (T0 + 10000u)
/* One step: trigger rises at START + 2000, falls at + 10000 more. */
#define RISE (START + 2000u)
#define FALL (RISE + 10000u)
#define PERIOD 40000u

static int setup(void **state)
{
    (void)state;
    fake_reset(T0);
    fake_heartbeat(0);
    return 0;
}

static void run_steps(int n, uint16_t mask)
{
    for (int i = 0; i < n; i++)
        assert_int_equal(fake_error_code(fake_plan_step((uint16_t)i, (uint8_t)i, 255, 2000, 10000,
                                                        PERIOD, mask)), 0);
    assert_int_equal(fake_error_code(fake_plan_start(START)), 0);
}

struct rep { uint16_t step; uint8_t line; uint64_t start, end; uint8_t flags; };

static struct rep nth(size_t k)
{
    const struct rx_frame *f = fake_find_msg(MSG_EXPOSURE_REPORT, k);
    assert_non_null(f);
    assert_int_equal(f->n, MSG_EXPOSURE_REPORT_LEN);
    return (struct rep){(uint16_t)fake_le(f->payload + 1, 2), f->payload[3],
                        fake_le(f->payload + 4, 8), fake_le(f->payload + 12, 8), f->payload[20]};
}

static void edges_are_reported_with_their_ticks(void **state)
{
    (void)state;
    run_steps(1, 0x0005);
    fake_run_until(RISE);
    /* Camera 0 starts 30 us after its trigger, camera 2 after 45 us; the
     * edges reach the core late (as from an ISR ring), with their ticks. */
    fake_run_until(RISE + 100);
    fw_exposure_edge(RISE + 30, 0x0001, 1);
    fw_exposure_edge(RISE + 45, 0x0004, 1);
    fake_run_until(FALL + 200);
    fw_exposure_edge(FALL + 25, 0x0001, 0);
    fw_exposure_edge(FALL + 60, 0x0004, 0);
    assert_int_equal(fake_count_msgs(MSG_EXPOSURE_REPORT), 2);
    struct rep a = nth(0), b = nth(1);
    assert_int_equal(a.line, 0);
    assert_int_equal(a.step, 0);
    assert_int_equal(a.start, RISE + 30);
    assert_int_equal(a.end, FALL + 25);
    assert_int_equal(a.flags, 0);
    assert_int_equal(b.line, 2);
    assert_int_equal(b.start, RISE + 45);
    assert_int_equal(b.end, FALL + 60);
    fake_run_until(START + PERIOD + 1000);
    assert_int_equal(fake_count_msgs(MSG_EXPOSURE_REPORT), 2);   /* nothing more */
    /* Every exposure report of the plan comes before plan_done. */
    assert_int_equal(fake_count_msgs(MSG_PLAN_DONE), 1);
}

static void missing_exposure_is_flagged_at_step_end(void **state)
{
    (void)state;
    run_steps(2, 0x0003);
    fake_run_until(RISE);
    fw_exposure_edge(RISE + 10, 0x0002, 1);   /* camera 1 starts, never ends */
    fake_run_until(START + PERIOD - 1);
    assert_int_equal(fake_count_msgs(MSG_EXPOSURE_REPORT), 0);
    fake_run_until(START + PERIOD);
    assert_int_equal(fake_count_msgs(MSG_EXPOSURE_REPORT), 2);
    struct rep a = nth(0), b = nth(1);
    assert_int_equal(a.line, 0);
    assert_int_equal(a.flags, EXPOSURE_FLAG_NO_EXPOSURE);
    assert_int_equal(a.start, 0);
    assert_int_equal(b.line, 1);
    assert_int_equal(b.flags, EXPOSURE_FLAG_NO_END);
    assert_int_equal(b.start, RISE + 10);
    assert_int_equal(b.end, 0);
    /* Step 1: line 1 is still high at its trigger (busy); its fall then a
     * new rise make step 1's exposure. */
    fake_run_until(START + PERIOD + 2000);
    fw_exposure_edge(START + PERIOD + 2100, 0x0002, 0);
    fw_exposure_edge(START + PERIOD + 2200, 0x0002, 1);
    fw_exposure_edge(START + PERIOD + 9000, 0x0002, 0);
    struct rep c = nth(2);
    assert_int_equal(c.step, 1);
    assert_int_equal(c.line, 1);
    assert_int_equal(c.flags, EXPOSURE_FLAG_BUSY_AT_TRIGGER);
    assert_int_equal(c.start, START + PERIOD + 2200);
    fake_run_until(START + 2 * PERIOD);
    /* line 0 of step 1 never came; plan_done after it. */
    assert_int_equal(nth(3).flags, EXPOSURE_FLAG_NO_EXPOSURE);
    const struct rx_frame *last = &fake_frames[fake_n_frames - 1];
    assert_int_equal(last->payload[0], MSG_PLAN_DONE);
}

static void edges_outside_a_window_are_ignored(void **state)
{
    (void)state;
    fw_exposure_edge(T0 + 5, 0xffff, 1);
    fw_exposure_edge(T0 + 6, 0xffff, 0);
    run_steps(1, 0x0001);
    fake_run_until(RISE);
    fw_exposure_edge(RISE - 1, 0x0001, 1);    /* before the window opened */
    fw_exposure_edge(RISE + 5, 0x0001, 0);
    assert_int_equal(fake_count_msgs(MSG_EXPOSURE_REPORT), 0);
    fake_call_id(CMD_PLAN_ABORT);             /* abort: windows dropped */
    fake_run_until(START + 2 * PERIOD);
    assert_int_equal(fake_count_msgs(MSG_EXPOSURE_REPORT), 0);
}

static void an_edge_past_the_close_closes_the_window_first(void **state)
{
    (void)state;
    run_steps(1, 0x0003);
    fake_run_until(RISE);
    fw_exposure_edge(RISE + 10, 0x0003, 1);
    /* The main loop is late: nothing has polled the step's close at
     * START + PERIOD when two falls come in, one stamped before the close
     * (a real end) and one after it (the exposure outlived the step). */
    fake_now = START + PERIOD + 500;
    fw_exposure_edge(START + PERIOD - 100, 0x0001, 0);
    fw_exposure_edge(START + PERIOD + 200, 0x0002, 0);
    assert_int_equal(fake_count_msgs(MSG_EXPOSURE_REPORT), 2);
    struct rep a = nth(0), b = nth(1);
    assert_int_equal(a.line, 0);
    assert_int_equal(a.flags, 0);
    assert_int_equal(a.end, START + PERIOD - 100);
    assert_int_equal(b.line, 1);
    assert_int_equal(b.flags, EXPOSURE_FLAG_NO_END);
    assert_int_equal(b.start, RISE + 10);
    assert_int_equal(b.end, 0);
    fake_run_until(START + 2 * PERIOD);
    assert_int_equal(fake_count_msgs(MSG_EXPOSURE_REPORT), 2);   /* one report each */
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test_setup(edges_are_reported_with_their_ticks, setup),
        cmocka_unit_test_setup(missing_exposure_is_flagged_at_step_end, setup),
        cmocka_unit_test_setup(edges_outside_a_window_are_ignored, setup),
        cmocka_unit_test_setup(an_edge_past_the_close_closes_the_window_first, setup),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
