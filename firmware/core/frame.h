/* Frames on the wire, both directions:
 *
 *   [len u8][seq u8][payload 0..59][crc16 hi][crc16 lo][0x7e]
 *
 * len counts the whole frame (5..64), the CRC covers len..payload, and 0x7e
 * ends every frame.  There is no byte stuffing: after an error the parser
 * resynchronises at the next 0x7e, and the CRC rejects whatever it
 * misframed, so a damaged frame is dropped and never executed.
 *
 * Two more resynchronisations keep one noise byte from costing the next
 * command: a length byte above the longest frame this side can receive
 * (max_len, e.g. the longest command) is noise, not a frame start; and a
 * line idle for FRAME_IDLE_GAP_US in the middle of a frame drops the part
 * collected (a sender writes each frame whole, so a gap means the part was
 * noise or the rest was lost), and the next byte starts a frame. */
#ifndef FACEDOME_FRAME_H
#define FACEDOME_FRAME_H

#include <stddef.h>
#include <stdint.h>

#define FRAME_SYNC 0x7eu
#define FRAME_OVERHEAD 5u
#define FRAME_MIN 5u
#define FRAME_MAX 64u
#define FRAME_MAX_PAYLOAD (FRAME_MAX - FRAME_OVERHEAD)
/* Far above a frame's own transfer time on any link (64 bytes: 0.6 ms at
 * 1 Mbaud, one USB packet), well below the host's first retransmission
 * (25 ms), so the retransmitted frame is parsed on its own. */
#define FRAME_IDLE_GAP_US 10000u

/* Called for each good frame; crc identifies a retransmitted duplicate. */
typedef void (*frame_cb)(void *ctx, uint8_t seq, const uint8_t *payload,
                         size_t n, uint16_t crc);

struct frame_parser {
    uint8_t buf[FRAME_MAX];
    uint8_t n;          /* bytes collected of the current frame */
    uint8_t hunting;    /* discarding until the next sync byte */
    uint8_t max_len;    /* longest frame accepted, FRAME_MIN..FRAME_MAX */
    uint64_t last_us;   /* link clock of the last byte fed */
    uint32_t errors;    /* bad length, bad CRC, missing sync, idle gap */
    uint32_t frames;    /* good frames delivered */
};

/* max_len: the longest frame the receiving side can use (FRAME_MAX when
 * every length is possible); longer length bytes are noise. */
void frame_parser_init(struct frame_parser *p, uint8_t max_len);
/* Bytes that arrived at now_us, a monotonic microsecond link clock (real
 * time: it times the idle gap). */
void frame_parser_feed(struct frame_parser *p, uint64_t now_us, const uint8_t *data, size_t n,
                       frame_cb cb, void *ctx);

/* Writes one frame into out (>= n + FRAME_OVERHEAD bytes); returns its
 * length, or 0 when the payload is too long. */
size_t frame_encode(uint8_t *out, uint8_t seq, const uint8_t *payload, size_t n);

#endif
