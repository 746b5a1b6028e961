/* Host frames over CAN segments: round trip of every frame length, and a
 * lost or foreign segment never splices a wrong frame together. */
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdint.h>
#include <string.h>
#include <cmocka.h>

#include "cantp.h"
#include "frame.h"

struct seg { uint8_t d[8]; uint8_t dlc; };
static struct seg segs[32];
static size_t n_segs;

static void capture(void *ctx, const uint8_t *data, uint8_t dlc)
{
    (void)ctx;
    memcpy(segs[n_segs].d, data, dlc);
    segs[n_segs++].dlc = dlc;
}

static size_t make_frame(uint8_t *out, size_t payload_len, uint8_t seed)
{
    uint8_t payload[FRAME_MAX_PAYLOAD];
    for (size_t i = 0; i < payload_len; i++)
        payload[i] = (uint8_t)(seed + i * 7);
    return frame_encode(out, seed, payload, payload_len);
}

static void every_length_round_trips(void **state)
{
    (void)state;
    uint8_t tid = 0;
    struct cantp_rx rx;
    cantp_rx_init(&rx);
    for (size_t len = 0; len <= FRAME_MAX_PAYLOAD; len++) {
        uint8_t f[FRAME_MAX];
        size_t n = make_frame(f, len, (uint8_t)len);
        n_segs = 0;
        cantp_tx(&tid, f, n, capture, NULL);
        assert_int_equal(n_segs, (n + 6) / 7);
        assert_true(n_segs <= 10);
        for (size_t i = 0; i < n_segs; i++) {
            assert_true(segs[i].dlc >= 2 && segs[i].dlc <= 8);
            size_t got = cantp_rx_segment(&rx, segs[i].d, segs[i].dlc);
            assert_int_equal(got, i + 1 == n_segs ? n : 0);
        }
        assert_memory_equal(rx.buf, f, n);
    }
    assert_int_equal(rx.errors, 0);
}

static void lost_segment_drops_the_frame(void **state)
{
    (void)state;
    uint8_t tid = 3, f[FRAME_MAX], g[FRAME_MAX];
    struct cantp_rx rx;
    cantp_rx_init(&rx);
    size_t n = make_frame(f, 40, 1), m = make_frame(g, 10, 2);
    n_segs = 0;
    cantp_tx(&tid, f, n, capture, NULL);
    size_t first = n_segs;
    cantp_tx(&tid, g, m, capture, NULL);
    for (size_t i = 0; i < n_segs; i++) {
        if (i == 2)
            continue;   /* lost on the bus */
        size_t got = cantp_rx_segment(&rx, segs[i].d, segs[i].dlc);
        if (got)
            assert_true(i == n_segs - 1 && got == m && !memcmp(rx.buf, g, m));
        else
            assert_true(i != n_segs - 1);
    }
    assert_true(first > 3);
    assert_true(rx.errors >= 1);
}

static void garbage_segments_never_complete_a_frame(void **state)
{
    (void)state;
    struct cantp_rx rx;
    cantp_rx_init(&rx);
    uint8_t d[8] = {0x05, 1, 2, 3, 4, 5, 6, 7};   /* continuation without a start */
    assert_int_equal(cantp_rx_segment(&rx, d, 8), 0);
    d[0] = CANTP_FIRST;
    d[1] = 200;                                   /* impossible length */
    assert_int_equal(cantp_rx_segment(&rx, d, 8), 0);
    assert_int_equal(cantp_rx_segment(&rx, d, 1), 0);
    assert_int_equal(rx.errors, 2);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(every_length_round_trips),
        cmocka_unit_test(lost_segment_drops_the_frame),
        cmocka_unit_test(garbage_segments_never_complete_a_frame),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
