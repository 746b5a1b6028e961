#include "send.h"

#include "hal.h"

static uint8_t ack_seq;

void send_set_ack_seq(uint8_t seq)
{
    ack_seq = seq;
}

void send_message(const uint8_t *payload, size_t n)
{
    uint8_t out[FRAME_MAX];
    size_t len = frame_encode(out, ack_seq, payload, n);
    if (len)
        hal_write(out, len);
}
