/* Fuzz target: arbitrary bytes into the firmware's receive path, with the
 * clock advancing between chunks, now and then in one late jump (a main
 * loop that wakes late).  Whatever arrives, the invariants hold: at most
 * one LED lit; the on-time rule, read from the pin trace: every LED pulse
 * is shorter than FW_MAX_LED_ON_US or ends at the tick a led_on_time
 * shutdown latches (exactly at the limit when the loop is on time), and a
 * lit LED is always younger than the limit; the vacuum never
 * past its hard limit (plus what one loop period can add), every output
 * off and the vent open while a shutdown is latched, the heartbeat
 * timeout never above its maximum, no crash or undefined behaviour
 * (ASan/UBSan), and the parser never overruns. */
#include <stddef.h>
#include <stdint.h>
#include <stdlib.h>
#include <string.h>

#include "fake_hal.h"
#include "fw.h"
#include "ledbank.h"
#include "safety.h"

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size);

static struct {
    size_t next;            /* first trace event not yet checked */
    uint64_t on_tick[256];  /* of each lit channel's pulse */
    int late;               /* a late jump has happened in this input */
} pulses;

static int led_on_time_latched_at(size_t from, uint64_t tick)
{
    for (size_t j = from; j < fake_n_events && fake_events[j].tick == tick; j++)
        if (fake_events[j].kind == 'S')
            return !strcmp(fake_events[j].name, "led_on_time");
    return 0;
}

static void check_on_time_rule(void)
{
    for (; pulses.next < fake_n_events; pulses.next++) {
        const struct fake_event *e = &fake_events[pulses.next];
        if (e->kind != 'L')
            continue;
        if (e->b) {
            pulses.on_tick[e->a] = e->tick;
            continue;
        }
        uint64_t width = e->tick - pulses.on_tick[e->a];
        if (width < FW_MAX_LED_ON_US)
            continue;
        if (!led_on_time_latched_at(pulses.next + 1, e->tick))
            abort();
        if (!pulses.late && width != FW_MAX_LED_ON_US)
            abort();
    }
    if (fake_n_events >= FAKE_MAX_EVENTS)
        abort();  /* the trace overflowed: the rule could not be read */
    if (ledbank_active() >= 0 && fake_now - ledbank_on_tick() >= FW_MAX_LED_ON_US)
        abort();
}

static void check_invariants(void)
{
    int lit = 0;
    for (int i = 0; i < 256; i++)
        lit += fake_leds[i] != 0;
    if (lit > 1)
        abort();
    check_on_time_rule();
    /* 10 kPa, and the < 0.1 kPa a full pump adds in one 4 ms period. */
    if (fake_plant.vacuum_kpa > FW_VACUUM_LIMIT_KPA_X100 / 100.0 + 0.1)
        abort();
    if (safety_latched() && (lit || fake_triggers || fake_pump_pwm || !fake_vent_open || fake_source))
        abort();
    if (safety_heartbeat_timeout_ms() > FW_HEARTBEAT_TIMEOUT_MS)
        abort();
}

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size)
{
    fake_reset(1000000);
    pulses.next = 0;
    pulses.late = 0;
    size_t i = 0;
    while (i < size) {
        /* The first byte of each chunk says how long it is and how much
         * time passes after it, so inputs explore timing too: 0..120 ms on
         * time, or (7) one pass 260 ms late, past any LED's deadline. */
        size_t n = 1 + data[i] % 32;
        unsigned dt = data[i] >> 5;
        i++;
        if (n > size - i)
            n = size - i;
        fake_rx(data + i, n);
        i += n;
        check_invariants();
        if (dt == 7) {
            pulses.late = 1;
            fake_wake_at(fake_now + 260000u);
        } else {
            fake_run_until(fake_now + (uint64_t)dt * 20000u);
        }
        check_invariants();
    }
    fake_run_until(fake_now + 2000000);
    check_invariants();
    return 0;
}
