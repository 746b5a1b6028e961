/* Fuzz target: arbitrary bytes into the firmware's receive path, with the
 * clock advancing between chunks.  Whatever arrives, the invariants hold:
 * at most one LED lit, no LED lit beyond the on-time cap, the vacuum never
 * past its hard limit (plus what one loop period can add), every output
 * off and the vent open while a shutdown is latched, the heartbeat
 * timeout never above its maximum, no crash or undefined behaviour
 * (ASan/UBSan), and the parser never overruns. */
#include <stddef.h>
#include <stdint.h>
#include <stdlib.h>

#include "fake_hal.h"
#include "fw.h"
#include "ledbank.h"
#include "safety.h"

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size);

static void check_invariants(void)
{
    int lit = 0;
    for (int i = 0; i < 256; i++)
        lit += fake_leds[i] != 0;
    if (lit > 1)
        abort();
    if (ledbank_active() >= 0 && fake_now - ledbank_on_tick() > FW_MAX_LED_ON_US)
        abort();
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
    size_t i = 0;
    while (i < size) {
        /* The first byte of each chunk says how long it is and how much
         * time passes after it, so inputs explore timing too. */
        size_t n = 1 + data[i] % 32;
        uint64_t dt_us = (uint64_t)(data[i] >> 5) * 20000u;
        i++;
        if (n > size - i)
            n = size - i;
        fake_rx(data + i, n);
        i += n;
        check_invariants();
        fake_run_until(fake_now + dt_us);
        check_invariants();
    }
    fake_run_until(fake_now + 2000000);
    check_invariants();
    return 0;
}
