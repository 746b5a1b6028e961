/* facedome-fw: the controller firmware as a POSIX process.
 *
 *   facedome-fw [--link PATH] [--trace PATH]
 *
 * Prints exactly one line, "link: /dev/pts/N", once the link is open.
 * SIGTERM or SIGINT turns every output off and exits 0.  The main loop
 * sleeps in ppoll() until the pty has bytes or the next event is due, the
 * way an MCU sleeps until its UART or timer interrupt. */
#include <errno.h>
#include <poll.h>
#include <signal.h>
#include <stdio.h>
#include <string.h>
#include <sys/prctl.h>
#include <time.h>
#include <unistd.h>

#include "fw.h"
#include "hal.h"
#include "hal_native.h"
#include "pty_link.h"

static volatile sig_atomic_t stop_requested;

static void on_signal(int sig)
{
    (void)sig;
    stop_requested = 1;
}

static int usage(const char *argv0)
{
    fprintf(stderr, "usage: %s [--link PATH] [--trace PATH]\n", argv0);
    return 2;
}

static void run_loop(int link_fd, const sigset_t *waitmask)
{
    uint8_t buf[256];
    while (!stop_requested) {
        fw_poll();
        uint64_t deadline = fw_next_deadline(), now = hal_ticks();
        struct timespec ts, *timeout = NULL;
        if (deadline != FW_NO_DEADLINE) {
            uint64_t wait_us = deadline > now ? deadline - now : 0;
            ts.tv_sec = (time_t)(wait_us / 1000000u);
            ts.tv_nsec = (long)(wait_us % 1000000u) * 1000;
            timeout = &ts;
        }
        struct pollfd pfd = {.fd = link_fd, .events = POLLIN};
        /* Signals are blocked except inside ppoll, so none is missed. */
        int r = ppoll(&pfd, 1, timeout, waitmask);
        if (r < 0 && errno != EINTR) {
            perror("facedome-fw: ppoll");
            return;
        }
        if (r > 0 && (pfd.revents & POLLIN)) {
            ssize_t n = read(link_fd, buf, sizeof(buf));
            if (n > 0) {
                fw_poll();  /* due events first, then the commands */
                fw_rx(buf, (size_t)n);
            }
        }
    }
}

int main(int argc, char **argv)
{
    const char *link_path = NULL, *trace_path = NULL;
    for (int i = 1; i < argc; i++) {
        if (!strcmp(argv[i], "--link") && i + 1 < argc)
            link_path = argv[++i];
        else if (!strcmp(argv[i], "--trace") && i + 1 < argc)
            trace_path = argv[++i];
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
    char slave_name[128];
    int link_fd = pty_link_open(link_path, slave_name, sizeof(slave_name));
    if (link_fd < 0)
        return 1;

    hal_native_init(link_fd, trace);
    fw_init();
    printf("link: %s\n", slave_name);
    fflush(stdout);

    run_loop(link_fd, &waitmask);

    fw_all_off();
    if (trace)
        fclose(trace);
    if (link_path)
        unlink(link_path);
    return 0;
}
