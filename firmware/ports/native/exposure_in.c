#include "exposure_in.h"

#include <errno.h>
#include <fcntl.h>
#include <stdio.h>
#include <stdlib.h>
#include <sys/stat.h>
#include <unistd.h>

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
    char extra;
    line[n_line] = '\0';
    if (sscanf(line, "%u %u %c", &ln, &level, &extra) == 2 && level <= 1)
        hal_native_exposure_in(ln, (int)level);
    else if (n_line)
        fprintf(stderr, "facedome-fw: exposure input ignored: '%s' (want '<line> <1|0>')\n", line);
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
