/* facedome-fw: the controller firmware as a POSIX process.
 *
 *   facedome-fw [--link PATH] [--trace PATH] [--virtual-time]
 *               [--exposure-in PATH] [--slcan PATH] [--leak-at-ms N]
 *
 * Prints "link: /dev/pts/N" once the link is open, then, with --slcan,
 * "slcan: /dev/pts/M".  SIGTERM or SIGINT turns every output off and exits
 * 0.  In real time the main loop sleeps in ppoll() until a pty has bytes or
 * the next event is due, the way an MCU sleeps until its UART or timer
 * interrupt; in virtual time it jumps the clock instead (vclock.h).
 * --leak-at-ms opens a leak of LEAK_AT_PERMILLE in the simulated membrane
 * N ms after start (the sim_leak command does the same at any time). */
#include <errno.h>
#include <poll.h>
#include <signal.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/prctl.h>
#include <time.h>
#include <unistd.h>

#include "exposure_in.h"
#include "fw.h"
#include "hal.h"
#include "hal_native.h"
#include "pty_link.h"
#include "slcan.h"
#include "vclock.h"

#define LEAK_AT_PERMILLE 500u

/* The exposure FIFO is read first of the three (see run_loop). */
enum { FD_EXPOSURE, FD_LINK, FD_SLCAN, N_FDS };

static volatile sig_atomic_t stop_requested;
static uint64_t leak_tick = FW_NO_DEADLINE;

static void on_signal(int sig)
{
    (void)sig;
    stop_requested = 1;
}

static int usage(const char *argv0)
{
    fprintf(stderr, "usage: %s [--link PATH] [--trace PATH] [--virtual-time] "
                    "[--exposure-in PATH] [--slcan PATH] [--leak-at-ms N]\n", argv0);
    return 2;
}

static void due_leak(void)
{
    if (leak_tick != FW_NO_DEADLINE && hal_ticks() >= leak_tick) {
        hal_native_set_leak(LEAK_AT_PERMILLE);
        leak_tick = FW_NO_DEADLINE;
    }
}

/* Virtual time: input first; none pending, jump if busy; idle, block. */
static int wait_virtual(struct pollfd *pfd, const sigset_t *waitmask)
{
    struct timespec zero = {0, 0};
    int r = ppoll(pfd, N_FDS, &zero, waitmask);
    if (r != 0)
        return r;
    uint64_t now = hal_ticks(), next = vclock_next(now);
    if (fw_busy() && leak_tick > now && leak_tick < next)
        next = leak_tick;
    if (next != now) {
        hal_native_set_time(next);
        return 0;
    }
    return ppoll(pfd, N_FDS, NULL, waitmask);
}

static int wait_real(struct pollfd *pfd, const sigset_t *waitmask)
{
    uint64_t deadline = fw_next_deadline(), now = hal_ticks();
    if (leak_tick < deadline)
        deadline = leak_tick;
    struct timespec ts, *timeout = NULL;
    if (deadline != FW_NO_DEADLINE) {
        uint64_t wait_us = deadline > now ? deadline - now : 0;
        ts.tv_sec = (time_t)(wait_us / 1000000u);
        ts.tv_nsec = (long)(wait_us % 1000000u) * 1000;
        timeout = &ts;
    }
    /* Signals are blocked except inside ppoll, so none is missed. */
    return ppoll(pfd, N_FDS, timeout, waitmask);
}

static void run_loop(struct pollfd *pfd, const sigset_t *waitmask)
{
    uint8_t buf[256];
    while (!stop_requested) {
        fw_poll();
        hal_native_drain_echo();
        due_leak();
        int r = hal_native_is_virtual() ? wait_virtual(pfd, waitmask) : wait_real(pfd, waitmask);
        if (r < 0 && errno != EINTR) {
            perror("facedome-fw: ppoll");
            return;
        }
        for (int i = 0; r > 0 && i < N_FDS; i++) {
            if (pfd[i].fd < 0 || !(pfd[i].revents & POLLIN))
                continue;
            ssize_t n = read(pfd[i].fd, buf, sizeof(buf));
            if (n <= 0)
                continue;
            if (i != FD_EXPOSURE) {
                fw_poll();  /* due events first, then the input */
                hal_native_drain_echo();
            }
            /* Exposure edges say when they happened (exposure_in.h), so
             * they come before whatever fell due since, the link's input
             * included: a close polled first would miss a fall that came
             * in time. */
            if (i == FD_LINK) {
                hal_native_route(LINK_PTY);
                fw_rx(hal_native_real_us(), buf, (size_t)n);
            } else if (i == FD_SLCAN) {
                slcan_feed(buf, (size_t)n);
            } else {
                exposure_in_feed(buf, (size_t)n);
            }
        }
    }
}

int main(int argc, char **argv)
{
    const char *link_path = NULL, *trace_path = NULL, *exposure_path = NULL, *slcan_path = NULL;
    int virtual_time = 0;
    long leak_at_ms = -1;
    for (int i = 1; i < argc; i++) {
        if (!strcmp(argv[i], "--link") && i + 1 < argc)
            link_path = argv[++i];
        else if (!strcmp(argv[i], "--trace") && i + 1 < argc)
            trace_path = argv[++i];
        else if (!strcmp(argv[i], "--exposure-in") && i + 1 < argc)
            exposure_path = argv[++i];
        else if (!strcmp(argv[i], "--slcan") && i + 1 < argc)
            slcan_path = argv[++i];
        else if (!strcmp(argv[i], "--leak-at-ms") && i + 1 < argc)
            leak_at_ms = atol(argv[++i]);
        else if (!strcmp(argv[i], "--virtual-time"))
            virtual_time = 1;
        else
            return usage(argv[0]);
    }

    sigset_t block, waitmask;
    sigemptyset(&block);
    sigaddset(&block, SIGINT);
    sigaddset(&block, SIGTERM);
    sigprocmask(SIG_BLOCK, &block, &waitmask);
    sigdelset(&waitmask, SIGINT);
    sigdelset(&waitmask, SIGTERM);
    struct sigaction sa;
    memset(&sa, 0, sizeof(sa));
    sa.sa_handler = on_signal;
    sigaction(SIGINT, &sa, NULL);
    sigaction(SIGTERM, &sa, NULL);

    /* Wake on the microsecond, not within the default 50 us slack. */
    prctl(PR_SET_TIMERSLACK, 1UL, 0UL, 0UL, 0UL);

    FILE *trace = NULL;
    if (trace_path && !(trace = fopen(trace_path, "w"))) {
        perror("facedome-fw: trace file");
        return 1;
    }
    char slave_name[128], slcan_name[128];
    int link_fd = pty_link_open(link_path, slave_name, sizeof(slave_name));
    if (link_fd < 0)
        return 1;
    int slcan_fd = -1, exposure_fd = -1;
    if (slcan_path && (slcan_fd = pty_link_open(slcan_path, slcan_name, sizeof(slcan_name))) < 0)
        return 1;
    if (exposure_path && (exposure_fd = exposure_in_open(exposure_path)) < 0)
        return 1;

    hal_native_init(link_fd, trace);
    if (virtual_time)
        hal_native_virtual_time(VCLOCK_START_TICK);
    if (slcan_fd >= 0)
        slcan_init(slcan_fd);
    fw_init();
    if (leak_at_ms >= 0)
        leak_tick = hal_ticks() + (uint64_t)leak_at_ms * 1000u;
    printf("link: %s\n", slave_name);
    if (slcan_fd >= 0)
        printf("slcan: %s\n", slcan_name);
    fflush(stdout);

    struct pollfd pfd[N_FDS] = {
        [FD_LINK] = {.fd = link_fd, .events = POLLIN},
        [FD_SLCAN] = {.fd = slcan_fd, .events = POLLIN},
        [FD_EXPOSURE] = {.fd = exposure_fd, .events = POLLIN},
    };
    run_loop(pfd, &waitmask);

    fw_all_off();
    if (trace)
        fclose(trace);
    if (link_path)
        unlink(link_path);
    if (slcan_path)
        unlink(slcan_path);
    return 0;
}
