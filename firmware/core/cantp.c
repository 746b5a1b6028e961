#include "cantp.h"

#include <string.h>

void cantp_rx_init(struct cantp_rx *rx)
{
    memset(rx, 0, sizeof(*rx));
}

size_t cantp_rx_segment(struct cantp_rx *rx, const uint8_t *data, uint8_t dlc)
{
    if (dlc < 2 || dlc > 8) {
        rx->errors++;
        return 0;
    }
    uint8_t h = data[0], tid = (uint8_t)((h >> 4) & 7u), index = h & 0x0fu;
    if (h & CANTP_FIRST) {
        if (rx->active)
            rx->errors++;   /* the previous frame never completed */
        if (index != 0 || data[1] < FRAME_MIN || data[1] > FRAME_MAX) {
            rx->active = 0;
            rx->errors++;
            return 0;
        }
        rx->active = 1;
        rx->tid = tid;
        rx->n = 0;
        rx->next_index = 0;
    } else if (!rx->active || tid != rx->tid || index != rx->next_index) {
        if (rx->active)
            rx->errors++;
        rx->active = 0;
        return 0;
    }
    size_t take = (size_t)dlc - 1;
    if (rx->n + take > rx->buf[0] && rx->n > 0)
        take = rx->buf[0] - rx->n;
    if (rx->n == 0 && take > data[1])
        take = data[1];
    memcpy(rx->buf + rx->n, data + 1, take);
    rx->n = (uint8_t)(rx->n + take);
    rx->next_index++;
    if (rx->n < rx->buf[0])
        return 0;
    rx->active = 0;
    return rx->n;
}

void cantp_tx(uint8_t *tid, const uint8_t *frame, size_t n, cantp_send_fn send, void *ctx)
{
    uint8_t seg[8];
    uint8_t index = 0;
    for (size_t off = 0; off < n; off += CANTP_SEG_BYTES, index++) {
        size_t take = n - off < CANTP_SEG_BYTES ? n - off : CANTP_SEG_BYTES;
        seg[0] = (uint8_t)(((off == 0) ? CANTP_FIRST : 0u) | ((*tid & 7u) << 4) | (index & 0x0fu));
        memcpy(seg + 1, frame + off, take);
        send(ctx, seg, (uint8_t)(take + 1));
    }
    *tid = (uint8_t)((*tid + 1u) & 7u);
}
