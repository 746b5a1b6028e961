#include "fw.h"

#include "command.h"
#include "exposure.h"
#include "frame.h"
#include "hal.h"
#include "ledbank.h"
#include "proto_gen.h"
#include "pump.h"
#include "safety.h"
#include "sequencer.h"
#include "shutdown.h"
#include "sim_host.h"

static struct frame_parser parser;

void fw_init(void)
{
    frame_parser_init(&parser, PROTO_MAX_CMD_FRAME);
    command_init();
    ledbank_init();
    exposure_init();
    sequencer_init();
    pump_init();
    safety_init();
    sim_host_init();
}

void fw_rx(uint64_t rx_us, const uint8_t *data, size_t n)
{
    frame_parser_feed(&parser, rx_us, data, n, command_frame, NULL);
}

void fw_exposure_edge(uint64_t tick, uint16_t lines, int high)
{
    exposure_edge(tick, lines, high);
}

void fw_poll(void)
{
    uint64_t now = hal_ticks();
    /* Output deadlines first: the LED on-time cut wins over a scheduled
     * LED-off that falls due in the same (late) pass. */
    ledbank_poll(now);
    /* A modelled host heartbeat due now counts before the watchdog looks. */
    sim_host_poll(now);
    /* Windows of the step that ends now close before the next one opens. */
    exposure_poll(now);
    sequencer_poll();
    pump_poll(hal_ticks());
    safety_poll(hal_ticks());
}

static uint64_t min_u64(uint64_t a, uint64_t b)
{
    return a < b ? a : b;
}

uint64_t fw_next_deadline(void)
{
    uint64_t d = min_u64(sequencer_deadline(), safety_deadline());
    d = min_u64(d, ledbank_deadline());
    d = min_u64(d, exposure_deadline());
    d = min_u64(d, pump_deadline());
    return min_u64(d, sim_host_deadline());
}

int fw_busy(void)
{
    return sequencer_running() || pump_running() || exposure_pending();
}

void fw_all_off(void)
{
    shutdown_run(hal_ticks());
}

uint32_t fw_rx_errors(void)
{
    return parser.errors;
}
