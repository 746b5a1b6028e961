#include "frame.h"

#include <string.h>

#include "crc16.h"

void frame_parser_init(struct frame_parser *p, uint8_t max_len)
{
    memset(p, 0, sizeof(*p));
    p->max_len = max_len < FRAME_MIN ? FRAME_MIN : max_len > FRAME_MAX ? FRAME_MAX : max_len;
}

size_t frame_encode(uint8_t *out, uint8_t seq, const uint8_t *payload, size_t n)
{
    if (n > FRAME_MAX_PAYLOAD)
        return 0;
    size_t len = n + FRAME_OVERHEAD;
    out[0] = (uint8_t)len;
    out[1] = seq;
    if (n)
        memcpy(out + 2, payload, n);
    uint16_t crc = crc16_ccitt(out, n + 2);
    out[n + 2] = (uint8_t)(crc >> 8);
    out[n + 3] = (uint8_t)crc;
    out[n + 4] = FRAME_SYNC;
    return len;
}

static int frame_ok(const uint8_t *buf, size_t len, uint16_t *crc_out)
{
    if (buf[len - 1] != FRAME_SYNC)
        return 0;
    uint16_t crc = crc16_ccitt(buf, len - 3);
    *crc_out = crc;
    return buf[len - 3] == (uint8_t)(crc >> 8) && buf[len - 2] == (uint8_t)crc;
}

/* Bytes still to parse: the input, plus after an error the tail of the bad
 * frame that follows its first sync byte, which may hold a good frame. */
struct pending {
    uint8_t b[2 * FRAME_MAX];
    size_t head, n;
};

static void reject(struct frame_parser *p, struct pending *q, size_t len)
{
    p->errors++;
    for (size_t i = 1; i < len; i++) {
        if (p->buf[i] != FRAME_SYNC)
            continue;
        size_t tail = len - i - 1, rest = q->n - q->head;
        memmove(q->b + tail, q->b + q->head, rest);
        memcpy(q->b, p->buf + i + 1, tail);
        q->head = 0;
        q->n = tail + rest;
        return;
    }
    p->hunting = 1;
}

static void feed_byte(struct frame_parser *p, uint8_t byte, frame_cb cb, void *ctx)
{
    struct pending q = {.head = 0, .n = 1};
    q.b[0] = byte;
    while (q.head < q.n) {
        uint8_t c = q.b[q.head++];
        if (p->hunting) {
            p->hunting = (c != FRAME_SYNC);
            continue;
        }
        if (p->n == 0 && (c < FRAME_MIN || c > p->max_len)) {
            /* A lone sync between frames is harmless (the host sends one
             * to flush a half-received frame); anything else is noise. */
            if (c != FRAME_SYNC) {
                p->errors++;
                p->hunting = 1;
            }
            continue;
        }
        p->buf[p->n++] = c;
        if (p->n < p->buf[0])
            continue;
        size_t len = p->n;
        uint16_t crc;
        p->n = 0;
        if (frame_ok(p->buf, len, &crc)) {
            p->frames++;
            cb(ctx, p->buf[1], p->buf + 2, len - FRAME_OVERHEAD, crc);
        } else {
            reject(p, &q, len);
        }
    }
}

void frame_parser_feed(struct frame_parser *p, uint64_t now_us, const uint8_t *data, size_t n,
                       frame_cb cb, void *ctx)
{
    if (n == 0)
        return;
    /* A gap inside a frame (or while hunting): what came before was noise
     * or a frame whose rest was lost; the new bytes start afresh. */
    if ((p->n || p->hunting) && now_us - p->last_us > FRAME_IDLE_GAP_US) {
        p->errors += p->n != 0;  /* a hunt was counted when it began */
        p->n = 0;
        p->hunting = 0;
    }
    p->last_us = now_us;
    for (size_t i = 0; i < n; i++)
        feed_byte(p, data[i], cb, ctx);
}
