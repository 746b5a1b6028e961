/* Command dispatch and the acknowledged link from the host.
 *
 * Every host frame carries a sequence number.  The MCU executes a frame
 * whose seq is the one it expects, and answers with one frame whose seq is
 * the next one expected (that is the acknowledgement) and whose payload is
 * the command's response, an error, or empty.  A byte-identical
 * retransmission of the last executed frame gets the same answer again and
 * is not executed twice; any other seq gets a `nak` naming the expected seq. */
#ifndef FACEDOME_COMMAND_H
#define FACEDOME_COMMAND_H

#include <stddef.h>
#include <stdint.h>

#include "send.h"   /* struct fw_reply: where a handler writes its answer */

void command_init(void);

/* frame_cb for frames from the host. */
void command_frame(void *ctx, uint8_t seq, const uint8_t *payload, size_t n,
                   uint16_t crc);

#endif
