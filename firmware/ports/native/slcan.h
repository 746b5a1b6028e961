/* The host link as CAN frames over an SLCAN (Lawicel ASCII) pty, the
 * protocol of USB-CAN adapters, so python-can's `slcan` interface can
 * drive the native firmware as if it were a node on a CAN bus. */
#ifndef FACEDOME_SLCAN_H
#define FACEDOME_SLCAN_H

#include <stddef.h>
#include <stdint.h>

void slcan_init(int fd);
/* Bytes read from the SLCAN pty. */
void slcan_feed(const uint8_t *data, size_t n);

#endif
