#include "exposure_in.h"

#include <errno.h>
#include <fcntl.h>
#include <stdio.h>
#include <stdlib.h>
#include <sys/stat.h>
#include <unistd.h>

#include "fw.h"
#include "hal.h"
#include "hal_native.h"

static char line[32];
static size_t n_line;

int exposure_in_open(const char *path)
{
    if (mkfifo(path, 0600) != 0 && errno != EEXIST) {
        perror("facedome-fw: exposure FIFO");
        return -1;
    }
    int fd = open(path, O_RDONLY | O_NONBLOCK);
    /* Our own writer end keeps the FIFO from reporting EOF each time a
     * camera process closes it. */
    if (fd < 0 || open(path, O_WRONLY | O_NONBLOCK) < 0) {
        perror("facedome-fw: opening the exposure FIFO");
        return -1;
    }
    return fd;
}

static void parse(void)
{
    unsigned ln, level;
    unsigned long long tick;
    char extra;
    line[n_line] = '\0';
    int n = sscanf(line, "%u %u %llu %c", &ln, &level, &tick, &extra);
    if (n == 2 && level <= 1) {
        /* Stamped on reading: the events due by now happened before it. */
        fw_poll();
        hal_native_exposure_in(ln, (int)level, hal_ticks());
    } else if (n == 3 && level <= 1) {
        /* Stamped by the writer, as a timer capture would: an edge fed
         * late keeps its tick, one claimed in the future counts now. */
        uint64_t now = hal_ticks();
        hal_native_exposure_in(ln, (int)level, tick < now ? (uint64_t)tick : now);
    } else if (n_line) {
        fprintf(stderr, "facedome-fw: exposure input ignored: '%s' (want '<line> <1|0> [tick]')\n", line);
    }
}

void exposure_in_feed(const uint8_t *data, size_t n)
{
    for (size_t i = 0; i < n; i++) {
        if (data[i] == '\n') {
            parse();
            n_line = 0;
        } else if (n_line < sizeof(line) - 1) {
            line[n_line++] = (char)data[i];
        }
    }
}
