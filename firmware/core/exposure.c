#include "exposure.h"

#include "proto_gen.h"
#include "send.h"

enum { W_IDLE, W_ARMED, W_STARTED };

struct window {
    uint8_t state;
    uint8_t flags;
    uint16_t step;
    uint64_t arm_tick, close_tick, start_tick;
};

static struct window win[FW_N_EXPOSURE_LINES];
static uint16_t levels;   /* the lines as last seen */

void exposure_init(void)
{
    for (unsigned i = 0; i < FW_N_EXPOSURE_LINES; i++)
        win[i].state = W_IDLE;
    levels = 0;
}

static void report(uint8_t line, uint64_t end_tick)
{
    struct window *w = &win[line];
    uint8_t buf[MSG_EXPOSURE_REPORT_LEN];
    struct msg_exposure_report m = {
        .step = w->step,
        .line = line,
        .start_tick = w->start_tick,
        .end_tick = end_tick,
        .flags = w->flags,
    };
    w->state = W_IDLE;
    send_message(buf, msg_encode_exposure_report(buf, &m));
}

static void close_window(uint8_t line)
{
    struct window *w = &win[line];
    if (w->state == W_ARMED) {
        w->flags |= EXPOSURE_FLAG_NO_EXPOSURE;
    } else {
        w->flags |= EXPOSURE_FLAG_NO_END;
    }
    report(line, 0);
}

void exposure_arm(uint16_t step, uint16_t mask, uint64_t arm_tick, uint64_t close_tick)
{
    for (uint8_t i = 0; i < FW_N_EXPOSURE_LINES; i++) {
        if (!(mask >> i & 1u))
            continue;
        if (win[i].state != W_IDLE)
            close_window(i);   /* only if a camera outlives its period */
        win[i] = (struct window){
            .state = W_ARMED,
            .step = step,
            .arm_tick = arm_tick,
            .close_tick = close_tick,
            /* Still exposing the previous frame: this frame's exposure is
             * the next rising edge, after the line has fallen. */
            .flags = (levels >> i & 1u) ? EXPOSURE_FLAG_BUSY_AT_TRIGGER : 0,
        };
    }
}

void exposure_edge(uint64_t tick, uint16_t lines, int high)
{
    for (uint8_t i = 0; i < FW_N_EXPOSURE_LINES; i++) {
        if (!(lines >> i & 1u))
            continue;
        uint16_t bit = (uint16_t)(1u << i);
        int was_high = (levels & bit) != 0;
        levels = high ? (uint16_t)(levels | bit) : (uint16_t)(levels & ~bit);
        struct window *w = &win[i];
        /* An edge stamped at or after its window's close is past the
         * step, even if the main loop has not polled the close yet (an
         * ISR ring drained late): the window closes first, as it would
         * have on time, and the edge belongs to no window. */
        if (w->state != W_IDLE && tick >= w->close_tick)
            close_window(i);
        if (was_high == high || w->state == W_IDLE || tick < w->arm_tick)
            continue;
        if (w->state == W_ARMED && high) {
            w->state = W_STARTED;
            w->start_tick = tick;
        } else if (w->state == W_STARTED && !high) {
            report(i, tick);
        }
    }
}

void exposure_poll(uint64_t now)
{
    for (uint8_t i = 0; i < FW_N_EXPOSURE_LINES; i++)
        if (win[i].state != W_IDLE && now >= win[i].close_tick)
            close_window(i);
}

uint64_t exposure_deadline(void)
{
    uint64_t d = UINT64_MAX;
    for (unsigned i = 0; i < FW_N_EXPOSURE_LINES; i++)
        if (win[i].state != W_IDLE && win[i].close_tick < d)
            d = win[i].close_tick;
    return d;
}

void exposure_cancel(void)
{
    for (unsigned i = 0; i < FW_N_EXPOSURE_LINES; i++)
        win[i].state = W_IDLE;
}

int exposure_pending(void)
{
    for (unsigned i = 0; i < FW_N_EXPOSURE_LINES; i++)
        if (win[i].state != W_IDLE)
            return 1;
    return 0;
}

uint16_t exposure_levels(void)
{
    return levels;
}
