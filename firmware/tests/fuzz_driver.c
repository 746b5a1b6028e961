/* A bounded stand-in for libFuzzer where clang is not available: inputs are
 * valid command frames (the ones that could light LEDs), spliced, bit-
 * flipped, truncated and mixed with noise, from a fixed seed so a failure
 * reproduces.  Usage: fuzz_rx ITERATIONS */
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "fake_hal.h"
#include "frame.h"
#include "proto_gen.h"

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size);

static uint32_t rng = 0x12345678u;

static uint32_t next(void)
{
    rng ^= rng << 13;
    rng ^= rng >> 17;
    rng ^= rng << 5;
    return rng;
}

static size_t put_le(uint8_t *p, uint32_t v, int n)
{
    for (int b = 0; b < n; b++)
        p[b] = (uint8_t)(v >> (8 * b));
    return (size_t)n;
}

/* heartbeat, a step, plan_start soon, the pump and the source LED: the
 * sequence that lights an LED and pulls a vacuum, as one byte stream. */
static size_t seed_stream(uint8_t *out)
{
    uint8_t hb[3] = {CMD_HEARTBEAT, 0, 0};
    uint8_t step[19] = {CMD_PLAN_STEP, 0, 0, (uint8_t)(next() % 150), 200};
    uint32_t settle = next() % 50000u, exposure = 1u + next() % 200000u;
    uint32_t period = settle + exposure + 1000u;
    period = (period < 33334u ? 33334u : period) + next() % 10000u;
    uint32_t v[3] = {settle, exposure, period};
    for (int i = 0; i < 3; i++)
        for (int b = 0; b < 4; b++)
            step[5 + 4 * i + b] = (uint8_t)(v[i] >> (8 * b));
    step[17] = (uint8_t)next();
    uint8_t start[9] = {CMD_PLAN_START};
    uint64_t t = 1000000u + 1000u + next() % 50000u;
    for (int b = 0; b < 8; b++)
        start[1 + b] = (uint8_t)(t >> (8 * b));
    uint8_t pump[7] = {CMD_PUMP_SET};
    size_t k = 1;
    k += put_le(pump + k, 1u + next() % 1200u, 2);   /* past the cap at times */
    k += put_le(pump + k, next() % 250u, 2);
    put_le(pump + k, next() % 6000u, 2);
    uint8_t src[2] = {CMD_SOURCE_LED, (uint8_t)next()};
    uint8_t leak[3] = {CMD_SIM_LEAK};
    put_le(leak + 1, next() % 1500u, 2);
    size_t n = 0;
    n += frame_encode(out + n, 0, hb, sizeof(hb));
    n += frame_encode(out + n, 1, step, sizeof(step));
    n += frame_encode(out + n, 2, start, sizeof(start));
    n += frame_encode(out + n, 3, pump, sizeof(pump));
    n += frame_encode(out + n, 4, src, sizeof(src));
    if (next() % 4 == 0)
        n += frame_encode(out + n, 5, leak, sizeof(leak));
    return n;
}

/* Cuts a stream into fuzz_rx.c chunks: [len-1 | time << 5][len bytes];
 * time 0 or 1 (20 ms) mostly, and one chunk in eight a late wake (7). */
static size_t chunked(uint8_t *out, const uint8_t *in, size_t n)
{
    size_t o = 0;
    for (size_t i = 0; i < n;) {
        size_t len = 1 + next() % 32;
        if (len > n - i)
            len = n - i;
        unsigned t = next() % 8 == 0 ? 7u : next() % 2;
        out[o++] = (uint8_t)((len - 1) | (t << 5));
        memcpy(out + o, in + i, len);
        o += len;
        i += len;
    }
    return o;
}

int main(int argc, char **argv)
{
    long iters = argc > 1 ? atol(argv[1]) : 10000;
    static uint8_t buf[4096];
    long lit = 0, pumped = 0, cut = 0;
    for (long it = 0; it < iters; it++) {
        uint8_t stream[256];
        size_t n = chunked(buf, stream, seed_stream(stream));
        int mutations = (int)(next() % 8);
        for (int m = 0; m < mutations; m++) {
            switch (next() % 4) {
            case 0: buf[next() % n] ^= (uint8_t)(1u << (next() % 8)); break;
            case 1: buf[next() % n] = (uint8_t)next(); break;
            case 2: n -= next() % (n / 2 + 1); break;
            default:
                for (int k = (int)(next() % 64); k > 0 && n < sizeof(buf); k--)
                    buf[n++] = (uint8_t)next();
            }
        }
        LLVMFuzzerTestOneInput(buf, n);
        lit += fake_count('L') > 0;
        for (size_t e = 0; e < fake_n_events; e++)
            if (fake_events[e].kind == 'S' && !strcmp(fake_events[e].name, "led_on_time")) {
                cut++;
                break;
            }
        for (size_t e = 0; e < fake_n_head_events; e++)
            if (fake_head_events[e].kind == 'P' && fake_head_events[e].value > 0) {
                pumped++;
                break;
            }
    }
    /* Report how many inputs got as far as lighting an LED, and as far as
     * the on-time cut: a driver that never gets there tests only the parser. */
    printf("fuzz_rx: %ld inputs (%ld lit an LED, %ld met the on-time cut, %ld ran the pump), "
           "invariants held\n", iters, lit, cut, pumped);
    return 0;
}
