/* Frame parser: whole, split and back-to-back frames; bad CRC, garbage,
 * oversize and truncated frames are dropped and the parser resyncs, also
 * on an idle gap and on a length no frame of this side can have. */
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdint.h>
#include <string.h>
#include <cmocka.h>

#include "frame.h"

struct got {
    int n;
    uint8_t seq[16];
    uint8_t payload[16][64];
    size_t len[16];
};

static void collect(void *ctx, uint8_t seq, const uint8_t *payload, size_t n, uint16_t crc)
{
    (void)crc;
    struct got *g = ctx;
    if (g->n >= 16)
        return;
    g->seq[g->n] = seq;
    memcpy(g->payload[g->n], payload, n);
    g->len[g->n] = n;
    g->n++;
}

static size_t make(uint8_t *out, uint8_t seq, const char *text)
{
    return frame_encode(out, seq, (const uint8_t *)text, strlen(text));
}

static void encode_layout(void **state)
{
    (void)state;
    uint8_t f[64];
    size_t n = frame_encode(f, 7, (const uint8_t *)"\x01", 1);
    assert_int_equal(n, 6);
    assert_int_equal(f[0], 6);
    assert_int_equal(f[1], 7);
    assert_int_equal(f[2], 1);
    assert_int_equal(f[5], FRAME_SYNC);
    uint8_t big[FRAME_MAX_PAYLOAD + 1] = {0};
    assert_int_equal(frame_encode(f, 0, big, sizeof(big)), 0);
    assert_int_equal(frame_encode(f, 0, big, FRAME_MAX_PAYLOAD), FRAME_MAX);
}

static void whole_and_split(void **state)
{
    (void)state;
    struct frame_parser p;
    struct got g = {0};
    uint8_t f[64];
    size_t n = make(f, 3, "hello");
    frame_parser_init(&p, FRAME_MAX);
    for (size_t i = 0; i < n; i++)  /* one byte at a time */
        frame_parser_feed(&p, 0, f + i, 1, collect, &g);
    frame_parser_feed(&p, 0, f, 2, collect, &g);  /* then in two pieces */
    frame_parser_feed(&p, 0, f + 2, n - 2, collect, &g);
    assert_int_equal(g.n, 2);
    assert_int_equal(g.seq[1], 3);
    assert_memory_equal(g.payload[1], "hello", 5);
    assert_int_equal(p.errors, 0);
}

static void back_to_back(void **state)
{
    (void)state;
    struct frame_parser p;
    struct got g = {0};
    uint8_t buf[128];
    size_t n = make(buf, 1, "a");
    n += make(buf + n, 2, "bb");
    n += make(buf + n, 3, "");
    frame_parser_init(&p, FRAME_MAX);
    frame_parser_feed(&p, 0, buf, n, collect, &g);
    assert_int_equal(g.n, 3);
    assert_int_equal(g.len[2], 0);
}

static void bad_crc_dropped_then_resync(void **state)
{
    (void)state;
    struct frame_parser p;
    struct got g = {0};
    uint8_t buf[128];
    size_t n1 = make(buf, 1, "LIGHT");
    buf[3] ^= 0x40;  /* one flipped bit */
    size_t n = n1 + make(buf + n1, 2, "ok");
    frame_parser_init(&p, FRAME_MAX);
    frame_parser_feed(&p, 0, buf, n, collect, &g);
    assert_int_equal(g.n, 1);
    assert_int_equal(g.seq[0], 2);
    assert_int_equal(p.errors, 1);
}

static void garbage_then_frame(void **state)
{
    (void)state;
    struct frame_parser p;
    struct got g = {0};
    const uint8_t junk[] = {0x00, 0xff, 0x13, 0x37, 0x42, 0x99};
    uint8_t f[64];
    size_t n = make(f, 9, "x");
    frame_parser_init(&p, FRAME_MAX);
    frame_parser_feed(&p, 0, junk, sizeof(junk), collect, &g);
    assert_int_equal(g.n, 0);
    /* The host flushes with a sync byte, then sends. */
    frame_parser_feed(&p, 0, (const uint8_t *)"\x7e", 1, collect, &g);
    frame_parser_feed(&p, 0, f, n, collect, &g);
    assert_int_equal(g.n, 1);
    assert_true(p.errors >= 1);
}

static void oversize_length_rejected(void **state)
{
    (void)state;
    struct frame_parser p;
    struct got g = {0};
    uint8_t f[64];
    uint8_t bad[] = {65, 0, 1, 2, 3, FRAME_SYNC};
    frame_parser_init(&p, FRAME_MAX);
    frame_parser_feed(&p, 0, bad, sizeof(bad), collect, &g);
    size_t n = make(f, 4, "y");
    frame_parser_feed(&p, 0, f, n, collect, &g);
    assert_int_equal(g.n, 1);
    assert_int_equal(g.seq[0], 4);
    uint8_t small[] = {3, 0, FRAME_SYNC};
    frame_parser_feed(&p, 0, small, sizeof(small), collect, &g);
    frame_parser_feed(&p, 0, f, n, collect, &g);
    assert_int_equal(g.n, 2);
}

static void truncated_frame_does_not_eat_the_next(void **state)
{
    (void)state;
    /* A frame that lost its tail swallows the start of the next one; the
     * re-scan after the first sync byte recovers frames that follow. */
    struct frame_parser p;
    struct got g = {0};
    uint8_t buf[192];
    size_t n1 = make(buf, 1, "0123456789");
    size_t cut = n1 - 4;
    size_t n = cut + make(buf + cut, 2, "A");
    n += make(buf + n, 3, "B");
    n += make(buf + n, 4, "C");
    frame_parser_init(&p, FRAME_MAX);
    frame_parser_feed(&p, 0, buf, n, collect, &g);
    assert_true(g.n >= 2);
    assert_int_equal(g.seq[g.n - 1], 4);
    for (int i = 0; i < g.n; i++)
        assert_true(g.seq[i] != 1);
}

static void sync_inside_payload(void **state)
{
    (void)state;
    struct frame_parser p;
    struct got g = {0};
    uint8_t f[64];
    size_t n = make(f, 0x7e, "\x7e\x7e~");
    frame_parser_init(&p, FRAME_MAX);
    frame_parser_feed(&p, 0, f, n, collect, &g);
    assert_int_equal(g.n, 1);
    assert_int_equal(g.seq[0], 0x7e);
    assert_int_equal(p.errors, 0);
}

static void random_noise_never_delivers(void **state)
{
    (void)state;
    /* 200 kB of pseudo-random bytes: a 16-bit CRC plus length and sync
     * checks make a false frame improbable (~1e-7 per try); this fixed
     * seed is known to deliver none. */
    struct frame_parser p;
    struct got g = {0};
    uint32_t x = 12345;
    frame_parser_init(&p, FRAME_MAX);
    for (int i = 0; i < 200000; i++) {
        x = x * 1103515245u + 12345u;
        uint8_t b = (uint8_t)(x >> 16);
        frame_parser_feed(&p, 0, &b, 1, collect, &g);
    }
    assert_int_equal(g.n, 0);
    uint8_t f[64];
    size_t n = make(f, 5, "after");
    frame_parser_feed(&p, 0, (const uint8_t *)"\x7e", 1, collect, &g);
    frame_parser_feed(&p, 0, f, n, collect, &g);
    assert_int_equal(g.n, 1);
}

/* The noise byte of issue 17: 0x40 (64) is a legal frame length on the
 * wire, so before the idle gap it swallowed the next 63 bytes: the host's
 * identify (6 bytes) and its retransmissions 25, 50, 100 ... ms later. */
static void noise_byte_then_retransmissions(void **state)
{
    (void)state;
    struct frame_parser p;
    struct got g = {0};
    uint8_t f[64];
    size_t n = make(f, 0, "\x01");
    frame_parser_init(&p, FRAME_MAX);
    frame_parser_feed(&p, 1000, (const uint8_t *)"\x40", 1, collect, &g);
    /* The first try, 100 us after the noise: inside the gap, so swallowed. */
    frame_parser_feed(&p, 1100, f, n, collect, &g);
    assert_int_equal(g.n, 0);
    /* The retransmission 25 ms later comes after an idle gap: parsed. */
    frame_parser_feed(&p, 1100 + 25000, f, n, collect, &g);
    assert_int_equal(g.n, 1);
    assert_int_equal(g.seq[0], 0);
    assert_int_equal(p.errors, 1);
}

static void idle_gap_drops_a_partial_frame(void **state)
{
    (void)state;
    struct frame_parser p;
    struct got g = {0};
    uint8_t f[64];
    size_t n = make(f, 6, "gap");
    frame_parser_init(&p, FRAME_MAX);
    /* A gap of exactly FRAME_IDLE_GAP_US inside a frame is still one frame. */
    frame_parser_feed(&p, 0, f, 3, collect, &g);
    frame_parser_feed(&p, FRAME_IDLE_GAP_US, f + 3, n - 3, collect, &g);
    assert_int_equal(g.n, 1);
    assert_int_equal(p.errors, 0);
    /* One microsecond more: the head is dropped, and the tail, which is
     * not a frame, neither delivers nor eats the frame after it. */
    uint64_t t = 100000;
    frame_parser_feed(&p, t, f, 3, collect, &g);
    t += FRAME_IDLE_GAP_US + 1;
    frame_parser_feed(&p, t, f + 3, n - 3, collect, &g);
    frame_parser_feed(&p, t, f, n, collect, &g);
    assert_int_equal(g.n, 2);
    assert_int_equal(g.seq[1], 6);
    assert_true(p.errors >= 1);
    /* A gap also ends a hunt for the sync byte: no sync needed after it. */
    frame_parser_feed(&p, t, (const uint8_t *)"\x02", 1, collect, &g);  /* too short: hunt */
    frame_parser_feed(&p, t + 100, f, 3, collect, &g);                  /* no sync: still hunting */
    assert_true(p.hunting);
    frame_parser_feed(&p, t + 100 + FRAME_IDLE_GAP_US + 1, f, n, collect, &g);
    assert_int_equal(g.n, 3);
}

static void impossible_length_is_noise(void **state)
{
    (void)state;
    /* A receiver whose longest frame is 24 bytes (the firmware: plan_step)
     * takes a length byte of 25..255 for noise at once, and the frame that
     * follows without any gap or sync is delivered. */
    struct frame_parser p;
    struct got g = {0};
    uint8_t f[64];
    size_t n = make(f, 8, "ok");
    frame_parser_init(&p, 24);
    frame_parser_feed(&p, 0, (const uint8_t *)"\x40", 1, collect, &g);
    assert_int_equal(p.errors, 1);
    frame_parser_feed(&p, 0, (const uint8_t *)"\x7e", 1, collect, &g);
    frame_parser_feed(&p, 0, f, n, collect, &g);
    assert_int_equal(g.n, 1);
    /* A frame of exactly max_len is accepted, one byte more is not. */
    uint8_t big[64];
    char text[20] = "0123456789abcdefghi";
    size_t nb = make(big, 9, text);
    assert_int_equal(nb, 24);
    frame_parser_feed(&p, 0, big, nb, collect, &g);
    assert_int_equal(g.n, 2);
    char longer[21] = "0123456789abcdefghij";
    nb = make(big, 10, longer);
    frame_parser_feed(&p, 0, big, nb, collect, &g);
    frame_parser_feed(&p, 0, f, n, collect, &g);
    assert_int_equal(g.n, 3);
    assert_int_equal(g.seq[2], 8);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(encode_layout),
        cmocka_unit_test(whole_and_split),
        cmocka_unit_test(back_to_back),
        cmocka_unit_test(bad_crc_dropped_then_resync),
        cmocka_unit_test(garbage_then_frame),
        cmocka_unit_test(oversize_length_rejected),
        cmocka_unit_test(truncated_frame_does_not_eat_the_next),
        cmocka_unit_test(sync_inside_payload),
        cmocka_unit_test(random_noise_never_delivers),
        cmocka_unit_test(noise_byte_then_retransmissions),
        cmocka_unit_test(idle_gap_drops_a_partial_frame),
        cmocka_unit_test(impossible_length_is_noise),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
