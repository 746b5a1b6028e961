/* Dispatch and the acknowledged link: ack seq, duplicate retransmission
 * answered but not re-executed, nak on a wrong seq, error replies. */
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdint.h>
#include <string.h>
#include <cmocka.h>

#include "fake_hal.h"
#include "frame.h"

#define T0 1000000u

static int setup(void **state)
{
    (void)state;
    fake_reset(T0);
    return 0;
}

static uint16_t status_n_steps(void)
{
    const struct rx_frame *f = fake_call_id(CMD_GET_STATUS);
    assert_non_null(f);
    assert_int_equal(f->payload[0], MSG_STATUS);
    return (uint16_t)fake_le(f->payload + 4, 2);
}

static void identify_answers_with_hash(void **state)
{
    (void)state;
    const struct rx_frame *f = fake_call_id(CMD_IDENTIFY);
    assert_non_null(f);
    assert_int_equal(f->seq, 1);  /* ack: the next seq expected */
    assert_int_equal(f->n, MSG_IDENTIFY_RESPONSE_LEN);
    assert_int_equal(f->payload[0], MSG_IDENTIFY_RESPONSE);
    assert_int_equal(fake_le(f->payload + 1, 2), PROTOCOL_VERSION);
    assert_int_equal(fake_le(f->payload + 3, 4), SCHEMA_HASH);
    assert_int_equal(fake_le(f->payload + 8, 4), FW_TICK_HZ);
}

static void get_clock_reads_the_hal(void **state)
{
    (void)state;
    fake_now = 0x123456789aull;
    const struct rx_frame *f = fake_call_id(CMD_GET_CLOCK);
    assert_int_equal(f->payload[0], MSG_CLOCK);
    assert_int_equal(fake_le(f->payload + 1, 8), 0x123456789aull);
}

static void no_response_commands_get_an_empty_ack(void **state)
{
    (void)state;
    const struct rx_frame *f = fake_call_id(CMD_PLAN_CLEAR);
    assert_non_null(f);
    assert_int_equal(f->n, 0);
    assert_int_equal(f->seq, 1);
}

static void duplicate_is_reacked_not_reexecuted(void **state)
{
    (void)state;
    uint8_t p[20] = {CMD_PLAN_STEP, 0, 0, 3, 9};  /* index 0, led 3, level 9 */
    uint8_t *q = p + 5;
    const uint32_t v[3] = {1000, 10000, 40000};
    for (int i = 0; i < 3; i++, q += 4)
        for (int b = 0; b < 4; b++)
            q[b] = (uint8_t)(v[i] >> (8 * b));
    q[0] = 1;
    q[1] = 0;
    uint8_t fr[64];
    size_t n = frame_encode(fr, 0, p, 19);
    fake_rx(fr, n);
    fake_rx(fr, n);  /* the host did not see the ack and retransmits */
    assert_int_equal(fake_n_frames, 2);
    assert_int_equal(fake_frames[0].seq, 1);
    assert_int_equal(fake_frames[1].seq, 1);
    assert_int_equal(fake_frames[1].n, 0);
    /* Now index 1 would be accepted only if the duplicate had not run. */
    uint8_t st[1] = {CMD_GET_STATUS};
    n = frame_encode(fr, 1, st, 1);
    fake_rx(fr, n);
    const struct rx_frame *f = &fake_frames[fake_n_frames - 1];
    assert_int_equal(fake_le(f->payload + 4, 2), 1);
}

static void wrong_seq_gets_nak_and_is_not_run(void **state)
{
    (void)state;
    uint8_t p[1] = {CMD_PLAN_CLEAR};
    uint8_t fr[64];
    size_t n = frame_encode(fr, 42, p, 1);
    fake_rx(fr, n);
    assert_int_equal(fake_n_frames, 1);
    assert_int_equal(fake_frames[0].seq, 0);  /* the seq it expects */
    assert_int_equal(fake_frames[0].payload[0], MSG_NAK);
    /* A different frame with the previous seq is not a duplicate either. */
    fake_call_id(CMD_GET_CLOCK);      /* seq 0 executed */
    n = frame_encode(fr, 0, p, 1);    /* seq 0 again, different bytes */
    fake_rx(fr, n);
    const struct rx_frame *f = &fake_frames[fake_n_frames - 1];
    assert_int_equal(f->payload[0], MSG_NAK);
    assert_int_equal(f->seq, 1);
}

static void unknown_command_and_bad_length(void **state)
{
    (void)state;
    const struct rx_frame *f = fake_call_id(0x7f);
    assert_int_equal(fake_error_code(f), ERR_UNKNOWN_COMMAND);
    assert_int_equal(f->payload[1], 0x7f);
    uint8_t p[3] = {CMD_IDENTIFY, 1, 2};
    f = fake_call(p, 3);
    assert_int_equal(fake_error_code(f), ERR_BAD_LENGTH);
    uint8_t hb[2] = {CMD_HEARTBEAT, 0};  /* one byte short */
    f = fake_call(hb, 2);
    assert_int_equal(fake_error_code(f), ERR_BAD_LENGTH);
}

static void shutdown_blocks_all_but_the_allowed(void **state)
{
    (void)state;
    fake_call_id(CMD_EMERGENCY_STOP);
    const struct rx_frame *f = fake_call_id(CMD_PLAN_CLEAR);
    assert_int_equal(fake_error_code(f), ERR_SHUTDOWN_LATCHED);
    f = fake_plan_step(0, 1, 1, 0, 1000, 40000, 1);
    assert_int_equal(fake_error_code(f), ERR_SHUTDOWN_LATCHED);
    assert_int_equal(status_n_steps(), 0);
    f = fake_call_id(CMD_IDENTIFY);
    assert_int_equal(f->payload[0], MSG_IDENTIFY_RESPONSE);
}

static void empty_host_frame_is_ignored(void **state)
{
    (void)state;
    uint8_t fr[8];
    size_t n = frame_encode(fr, 0, NULL, 0);
    fake_rx(fr, n);
    assert_int_equal(fake_n_frames, 0);
    assert_int_equal(fake_call_id(CMD_IDENTIFY)->seq, 1);
}

static void garbage_never_lights_anything(void **state)
{
    (void)state;
    uint32_t x = 99;
    for (int i = 0; i < 100000; i++) {
        x = x * 1664525u + 1013904223u;
        uint8_t b = (uint8_t)(x >> 24);
        fake_rx(&b, 1);
    }
    fake_run_until(T0 + 5000000u);
    assert_int_equal(fake_count('L'), 0);
    assert_int_equal(fake_count('T'), 0);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test_setup(identify_answers_with_hash, setup),
        cmocka_unit_test_setup(get_clock_reads_the_hal, setup),
        cmocka_unit_test_setup(no_response_commands_get_an_empty_ack, setup),
        cmocka_unit_test_setup(duplicate_is_reacked_not_reexecuted, setup),
        cmocka_unit_test_setup(wrong_seq_gets_nak_and_is_not_run, setup),
        cmocka_unit_test_setup(unknown_command_and_bad_length, setup),
        cmocka_unit_test_setup(shutdown_blocks_all_but_the_allowed, setup),
        cmocka_unit_test_setup(empty_host_frame_is_ignored, setup),
        cmocka_unit_test_setup(garbage_never_lights_anything, setup),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
