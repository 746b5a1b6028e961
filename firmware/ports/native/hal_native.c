/* HAL for the native port.  Real time is CLOCK_MONOTONIC in microseconds,
 * the clock Python's time.monotonic() reads on Linux, so host tests can
 * compare ticks with host time directly; virtual time is a counter the
 * main loop advances (vclock.h).
 *
 * Trace format (v1), one line per pin change, flushed at once, written at
 * the moment the pin changes with the tick it changed at:
 *   # facedome pin trace v1 tick_hz=1000000
 *   <tick> LED <channel> <level>          level 0 = off
 *   <tick> TRIG <mask, 4 hex digits> <1|0> 1 = rising, 0 = falling
 *   <tick> SHUTDOWN <reason_name>
 *   <tick> PUMP <pwm permille>
 *   <tick> VALVE <1|0>                    1 = vent open
 *   <tick> SRC <level>                    fiber source LED
 *   <tick> VAC <kPa x 100>                at most 20 Hz, while the loop runs
 *   <tick> EXP <line> <1|0>               an exposure-active edge from outside
 * Readers ignore kinds they do not know. */
#include "hal_native.h"

#include <errno.h>
#include <inttypes.h>
#include <poll.h>
#include <time.h>
#include <unistd.h>

#include "cantp.h"
#include "fw.h"
#include "hal.h"
#include "plant.h"
#include "proto_gen.h"

static int link_fd = -1, slcan_fd = -1;
static enum native_link route = LINK_PTY;
static FILE *trace_file;
static int virtual_time;
static uint64_t vnow;
static struct plant plant;
static uint16_t triggers, driven;
static uint8_t can_tid;

/* Echoed trigger edges wait here until the core has finished the pass
 * that made them, as an ISR's captures wait for the main loop. */
#define ECHO_MAX 64
struct echo_edge { uint64_t tick; uint16_t lines; uint8_t high; };
static struct echo_edge echo[ECHO_MAX];
static unsigned echo_n;

static void trace(const char *fmt, uint64_t tick, unsigned a, unsigned b);

void hal_native_init(int fd, FILE *tracef)
{
    link_fd = fd;
    trace_file = tracef;
    if (trace_file) {
        fprintf(trace_file, "# facedome pin trace v1 tick_hz=%u\n", FW_TICK_HZ);
        fflush(trace_file);
    }
    plant_init(&plant, hal_ticks());
}

void hal_native_virtual_time(uint64_t start)
{
    virtual_time = 1;
    vnow = start;
    plant_init(&plant, start);
}

int hal_native_is_virtual(void) { return virtual_time; }
void hal_native_set_time(uint64_t tick) { vnow = tick; }
void hal_native_route(enum native_link link) { route = link; }
void hal_native_slcan_fd(int fd) { slcan_fd = fd; }
void hal_native_mark_driven(uint16_t lines) { driven |= lines; }
void hal_native_set_leak(uint16_t leak_permille) { plant_set_leak(&plant, hal_ticks(), leak_permille); }

uint64_t hal_ticks(void)
{
    if (virtual_time)
        return vnow;
    return hal_native_real_us();
}

uint64_t hal_native_real_us(void)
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
    uint16_t changed = (uint16_t)((mask ^ triggers) & ~driven);
    triggers = mask;
    uint16_t up = changed & mask, down = changed & (uint16_t)~mask;
    uint64_t now = hal_ticks();
    if (up && echo_n < ECHO_MAX)
        echo[echo_n++] = (struct echo_edge){now, up, 1};
    if (down && echo_n < ECHO_MAX)
        echo[echo_n++] = (struct echo_edge){now, down, 0};
}

void hal_native_drain_echo(void)
{
    for (unsigned i = 0; i < echo_n; i++)
        fw_exposure_edge(echo[i].tick, echo[i].lines, echo[i].high);
    echo_n = 0;
}

void hal_native_exposure_in(unsigned line, int high, uint64_t tick)
{
    if (line >= FW_N_EXPOSURE_LINES)
        return;
    hal_native_mark_driven((uint16_t)(1u << line));
    trace("%" PRIu64 " EXP %u %u\n", tick, line, high ? 1u : 0u);
    fw_exposure_edge(tick, (uint16_t)(1u << line), high);
}

static void write_fd(int fd, const uint8_t *data, size_t n)
{
    while (n > 0 && fd >= 0) {
        ssize_t w = write(fd, data, n);
        if (w < 0 && errno == EINTR)
            continue;
        if (w < 0 && errno == EAGAIN && virtual_time) {
            /* Virtual time does not pass while we wait, so wait rather
             * than drop: a run that outpaces the host stays lossless. */
            struct pollfd pfd = {.fd = fd, .events = POLLOUT};
            if (poll(&pfd, 1, 2000) > 0)
                continue;
        }
        if (w <= 0)
            return;  /* link full or gone: drop, as a UART FIFO would */
        data += w;
        n -= (size_t)w;
    }
}

static void slcan_send(void *ctx, const uint8_t *data, uint8_t dlc)
{
    (void)ctx;
    static const char hex[] = "0123456789ABCDEF";
    char line[32];
    size_t k = 0;
    line[k++] = 't';
    line[k++] = hex[(FW_CAN_ID_MCU >> 8) & 0xf];
    line[k++] = hex[(FW_CAN_ID_MCU >> 4) & 0xf];
    line[k++] = hex[FW_CAN_ID_MCU & 0xf];
    line[k++] = (char)('0' + dlc);
    for (uint8_t i = 0; i < dlc; i++) {
        line[k++] = hex[data[i] >> 4];
        line[k++] = hex[data[i] & 0xf];
    }
    line[k++] = '\r';
    write_fd(slcan_fd, (const uint8_t *)line, k);
}

void hal_write(const uint8_t *data, size_t n)
{
    if (route == LINK_SLCAN && slcan_fd >= 0)
        cantp_tx(&can_tid, data, n, slcan_send, NULL);
    else
        write_fd(link_fd, data, n);
}

uint8_t hal_reset_cause(void) { return RESET_POWER_ON; }
int hal_estop_active(void) { return 0; }

void hal_set_pump(uint16_t pwm) { plant_set_pwm(&plant, hal_ticks(), pwm); }
void hal_set_vent(int open) { plant_set_vent(&plant, hal_ticks(), open); }
void hal_set_source(uint8_t level) { (void)level; }
uint16_t hal_vacuum_adc(void) { return plant_adc(&plant, hal_ticks()); }
void hal_sim_set_leak(uint16_t leak_permille) { hal_native_set_leak(leak_permille); }

static void trace(const char *fmt, uint64_t tick, unsigned a, unsigned b)
{
    if (!trace_file)
        return;
    fprintf(trace_file, fmt, tick, a, b);
    fflush(trace_file);
}

void hal_trace_led(uint64_t tick, uint8_t channel, uint8_t level)
{
    trace("%" PRIu64 " LED %u %u\n", tick, channel, level);
}

void hal_trace_triggers(uint64_t tick, uint16_t mask, int rising)
{
    trace("%" PRIu64 " TRIG %04x %u\n", tick, mask, rising ? 1u : 0u);
}

void hal_trace_shutdown(uint64_t tick, const char *reason_name)
{
    if (!trace_file)
        return;
    fprintf(trace_file, "%" PRIu64 " SHUTDOWN %s\n", tick, reason_name);
    fflush(trace_file);
}

void hal_trace_pump(uint64_t tick, uint16_t pwm) { trace("%" PRIu64 " PUMP %u\n", tick, pwm, 0); }
void hal_trace_vent(uint64_t tick, int open) { trace("%" PRIu64 " VALVE %u\n", tick, open ? 1u : 0u, 0); }
void hal_trace_source(uint64_t tick, uint8_t level) { trace("%" PRIu64 " SRC %u\n", tick, level, 0); }
void hal_trace_vacuum(uint64_t tick, uint16_t kpa_x100) { trace("%" PRIu64 " VAC %u\n", tick, kpa_x100, 0); }
