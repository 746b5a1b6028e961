/* Frames on the wire, both directions:
 *
 *   [len u8][seq u8][payload 0..59][crc16 hi][crc16 lo][0x7e]
 *
 * len counts the whole frame (5..64), the CRC covers len..payload, and 0x7e
 * ends every frame.  There is no byte stuffing: after an error the parser
 * resynchronises at the next 0x7e, and the CRC rejects whatever it
 * misframed, so a damaged frame is dropped and never executed. */
#ifndef FACEDOME_FRAME_H
#define FACEDOME_FRAME_H

#include <stddef.h>
#include <stdint.h>

#define FRAME_SYNC 0x7eu
#define FRAME_OVERHEAD 5u
#define FRAME_MIN 5u
#define FRAME_MAX 64u
#define FRAME_MAX_PAYLOAD (FRAME_MAX - FRAME_OVERHEAD)

/* Called for each good frame; crc identifies a retransmitted duplicate. */
typedef void (*frame_cb)(void *ctx, uint8_t seq, const uint8_t *payload,
                         size_t n, uint16_t crc);

struct frame_parser {
    uint8_t buf[FRAME_MAX];
    uint8_t n;          /* bytes collected of the current frame */
    uint8_t hunting;    /* discarding until the next sync byte */
    uint32_t errors;    /* bad length, bad CRC, missing sync */
    uint32_t frames;    /* good frames delivered */
};

void frame_parser_init(struct frame_parser *p);
void frame_parser_feed(struct frame_parser *p, const uint8_t *data, size_t n,
                       frame_cb cb, void *ctx);

/* Writes one frame into out (>= n + FRAME_OVERHEAD bytes); returns its
 * length, or 0 when the payload is too long. */
size_t frame_encode(uint8_t *out, uint8_t seq, const uint8_t *payload, size_t n);

#endif
