/* Frame parser: whole, split and back-to-back frames; bad CRC, garbage,
 * oversize and truncated frames are dropped and the parser resyncs. */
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
    frame_parser_init(&p);
    for (size_t i = 0; i < n; i++)  /* one byte at a time */
        frame_parser_feed(&p, f + i, 1, collect, &g);
    frame_parser_feed(&p, f, 2, collect, &g);  /* then in two pieces */
    frame_parser_feed(&p, f + 2, n - 2, collect, &g);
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
    frame_parser_init(&p);
    frame_parser_feed(&p, buf, n, collect, &g);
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
    frame_parser_init(&p);
    frame_parser_feed(&p, buf, n, collect, &g);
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
    frame_parser_init(&p);
    frame_parser_feed(&p, junk, sizeof(junk), collect, &g);
    assert_int_equal(g.n, 0);
    /* The host flushes with a sync byte, then sends. */
    frame_parser_feed(&p, (const uint8_t *)"\x7e", 1, collect, &g);
    frame_parser_feed(&p, f, n, collect, &g);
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
    frame_parser_init(&p);
    frame_parser_feed(&p, bad, sizeof(bad), collect, &g);
    size_t n = make(f, 4, "y");
    frame_parser_feed(&p, f, n, collect, &g);
    assert_int_equal(g.n, 1);
    assert_int_equal(g.seq[0], 4);
    uint8_t small[] = {3, 0, FRAME_SYNC};
    frame_parser_feed(&p, small, sizeof(small), collect, &g);
    frame_parser_feed(&p, f, n, collect, &g);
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
    frame_parser_init(&p);
    frame_parser_feed(&p, buf, n, collect, &g);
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
    frame_parser_init(&p);
    frame_parser_feed(&p, f, n, collect, &g);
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
    frame_parser_init(&p);
    for (int i = 0; i < 200000; i++) {
        x = x * 1103515245u + 12345u;
        uint8_t b = (uint8_t)(x >> 16);
        frame_parser_feed(&p, &b, 1, collect, &g);
    }
    assert_int_equal(g.n, 0);
    uint8_t f[64];
    size_t n = make(f, 5, "after");
    frame_parser_feed(&p, (const uint8_t *)"\x7e", 1, collect, &g);
    frame_parser_feed(&p, f, n, collect, &g);
    assert_int_equal(g.n, 1);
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
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
