/* HAL for the native port.  Time is CLOCK_MONOTONIC in microseconds, the
 * same clock Python's time.monotonic() reads on Linux, so host tests can
 * compare ticks with host time directly.
 *
 * Trace format (v1), one line per pin change, flushed at once, written at
 * the moment the pin changes with the tick it changed at:
 *   # facedome pin trace v1 tick_hz=1000000
 *   <tick> LED <channel> <level>          level 0 = off
 *   <tick> TRIG <mask, 4 hex digits> <1|0> 1 = rising, 0 = falling
 *   <tick> SHUTDOWN <reason_name>
 * Readers ignore kinds they do not know (PUMP, VALVE, SRC come later). */
#include "hal_native.h"

#include <errno.h>
#include <inttypes.h>
#include <time.h>
#include <unistd.h>

#include "hal.h"
#include "proto_gen.h"

static int link_fd = -1;
static FILE *trace_file;

void hal_native_init(int fd, FILE *trace)
{
    link_fd = fd;
    trace_file = trace;
    if (trace_file) {
        fprintf(trace_file, "# facedome pin trace v1 tick_hz=%u\n", FW_TICK_HZ);
        fflush(trace_file);
    }
}

uint64_t hal_ticks(void)
{
    struct timespec ts;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return (uint64_t)ts.tv_sec * 1000000u + (uint64_t)ts.tv_nsec / 1000u;
}

void hal_set_led(uint8_t channel, uint8_t level)
{
    /* No hardware: the trace is the LED bank. */
    (void)channel;
    (void)level;
}

void hal_set_triggers(uint16_t mask)
{
    (void)mask;
}

void hal_write(const uint8_t *data, size_t n)
{
    while (n > 0 && link_fd >= 0) {
        ssize_t w = write(link_fd, data, n);
        if (w < 0 && errno == EINTR)
            continue;
        if (w <= 0)
            return;  /* link full or gone: drop, as a UART FIFO would */
        data += w;
        n -= (size_t)w;
    }
}

uint8_t hal_reset_cause(void)
{
    return RESET_POWER_ON;
}

int hal_estop_active(void)
{
    return 0;
}

void hal_trace_led(uint64_t tick, uint8_t channel, uint8_t level)
{
    if (!trace_file)
        return;
    fprintf(trace_file, "%" PRIu64 " LED %u %u\n", tick, channel, level);
    fflush(trace_file);
}

void hal_trace_triggers(uint64_t tick, uint16_t mask, int rising)
{
    if (!trace_file)
        return;
    fprintf(trace_file, "%" PRIu64 " TRIG %04x %d\n", tick, mask, rising ? 1 : 0);
    fflush(trace_file);
}

void hal_trace_shutdown(uint64_t tick, const char *reason_name)
{
    if (!trace_file)
        return;
    fprintf(trace_file, "%" PRIu64 " SHUTDOWN %s\n", tick, reason_name);
    fflush(trace_file);
}
