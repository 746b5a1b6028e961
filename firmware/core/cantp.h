/* Host frames over CAN: each frame (<= 64 bytes) is cut into CAN frames
 * of one header byte and up to 7 frame bytes.
 *
 *   header = [first:1][tid:3][index:4]
 *
 * `first` marks a frame's first segment, `tid` counts frames (mod 8) so a
 * segment of another frame is never spliced in, `index` counts segments
 * (<= 9 of a 64-byte frame).  The frame's own len byte says when it is
 * complete; its CRC still guards the content.  A segment out of order
 * drops the partial frame (CAN does not reorder, so that means one was
 * lost), and the host's retransmission recovers it. */
#ifndef FACEDOME_CANTP_H
#define FACEDOME_CANTP_H

#include <stddef.h>
#include <stdint.h>

#include "frame.h"

#define CANTP_SEG_BYTES 7u
#define CANTP_FIRST 0x80u

struct cantp_rx {
    uint8_t buf[FRAME_MAX];
    uint8_t n;
    uint8_t tid;
    uint8_t next_index;
    uint8_t active;
    uint32_t errors;
};

void cantp_rx_init(struct cantp_rx *rx);
/* One CAN frame's data in; returns the length of a frame completed in
 * rx->buf (then consumed), or 0. */
size_t cantp_rx_segment(struct cantp_rx *rx, const uint8_t *data, uint8_t dlc);

typedef void (*cantp_send_fn)(void *ctx, const uint8_t *data, uint8_t dlc);
/* Sends one frame as segments with transfer id *tid, then advances it. */
void cantp_tx(uint8_t *tid, const uint8_t *frame, size_t n, cantp_send_fn send, void *ctx);

#endif
