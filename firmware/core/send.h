/* The outbound message path: frames to the host, and nothing else.
 *
 * A leaf: it knows the frame format and the HAL's write, not the
 * dispatcher.  Modules that report (the sequencer, the pump, the exposure
 * windows, the safety latch) and command handlers that answer include this,
 * not command.h.  Every frame carries the seq the MCU expects next from the
 * host (the acknowledgement, command.h); the dispatcher sets it with
 * send_set_ack_seq whenever it advances. */
#ifndef FACEDOME_SEND_H
#define FACEDOME_SEND_H

#include <stddef.h>
#include <stdint.h>

#include "frame.h"

/* Where a handler writes its response payload (msg id + fields). */
struct fw_reply {
    uint8_t buf[FRAME_MAX_PAYLOAD];
    size_t len;
};

/* The seq every outbound frame carries from now on. */
void send_set_ack_seq(uint8_t seq);

/* Sends one frame with the current ack seq (payload = msg id + fields): an
 * answer to a command or an unprompted message, the same frame either way. */
void send_message(const uint8_t *payload, size_t n);

#endif
