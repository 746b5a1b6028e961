#include "fw.h"

#include "command.h"
#include "frame.h"
#include "hal.h"
#include "ledbank.h"
#include "safety.h"
#include "sequencer.h"

static struct frame_parser parser;

void fw_init(void)
{
    frame_parser_init(&parser);
    command_init();
    ledbank_init();
    sequencer_init();
    safety_init();
}

void fw_rx(const uint8_t *data, size_t n)
{
    frame_parser_feed(&parser, data, n, command_frame, NULL);
}

void fw_poll(void)
{
    /* Sequencer first: a step's scheduled LED-off must win over the
     * on-time cut that falls due in the same pass. */
    sequencer_poll();
    safety_poll(hal_ticks());
}

uint64_t fw_next_deadline(void)
{
    uint64_t a = sequencer_deadline(), b = safety_deadline();
    return a < b ? a : b;
}

void fw_all_off(void)
{
    uint64_t now = hal_ticks();
    sequencer_stop(now);
    ledbank_off(now);
}

uint32_t fw_rx_errors(void)
{
    return parser.errors;
}
