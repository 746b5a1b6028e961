/* The native port's HAL state: a pty master for the link, a pin-event
 * trace file that the simulated cameras tail. */
#ifndef FACEDOME_HAL_NATIVE_H
#define FACEDOME_HAL_NATIVE_H

#include <stdio.h>

/* link_fd: non-blocking pty master; trace: open file or NULL. */
void hal_native_init(int link_fd, FILE *trace);

#endif
