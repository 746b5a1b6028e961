/* --exposure-in PATH: a FIFO the simulated cameras write their exposure-
 * active edges to, one line each, "<line> <1|0> [tick]\n".  With a tick
 * (the MCU tick the edge happened at, as a timer capture stamps it) the
 * edge keeps it however late the line is read; without one it counts at
 * the tick the line is read.  A line named here stops echoing its
 * trigger. */
#ifndef FACEDOME_EXPOSURE_IN_H
#define FACEDOME_EXPOSURE_IN_H

#include <stddef.h>
#include <stdint.h>

/* Creates the FIFO if needed and opens it; returns the fd to poll, or -1. */
int exposure_in_open(const char *path);
void exposure_in_feed(const uint8_t *data, size_t n);

#endif
