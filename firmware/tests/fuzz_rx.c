/* Fuzz target: arbitrary bytes into the firmware's receive path, with the
 * clock advancing between chunks.  Whatever arrives, the invariants hold:
 * at most one LED lit, no LED lit beyond the on-time cap, no crash or
 * undefined behaviour (ASan/UBSan), and the parser never overruns. */
#include <stddef.h>
#include <stdint.h>
#include <stdlib.h>

#include "fake_hal.h"
#include "fw.h"
#include "ledbank.h"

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
