#include "command.h"

#include <string.h>

#include "fw.h"
#include "hal.h"
#include "ledbank.h"
#include "proto_gen.h"
#include "safety.h"
#include "send.h"
#include "sequencer.h"

static struct {
    uint8_t next_seq;        /* seq expected from the host */
    uint8_t have_last;
    uint16_t last_crc;       /* CRC of the last executed frame */
    struct fw_reply last;    /* its answer, resent on a retransmission */
} link;

void command_init(void)
{
    memset(&link, 0, sizeof(link));
    send_set_ack_seq(link.next_seq);
}

static void reply_error(struct fw_reply *r, uint8_t cmd_id, uint8_t code)
{
    struct msg_error m = {.cmd_id = cmd_id, .code = code};
    r->len = msg_encode_error(r->buf, &m);
}

static void execute(const uint8_t *payload, size_t n, struct fw_reply *r)
{
    const struct proto_cmd *cmd = proto_find_cmd(payload[0]);
    int rc;
    r->len = 0;
    if (!cmd)
        rc = ERR_UNKNOWN_COMMAND;
    else if (n - 1 != cmd->args_len)
        rc = ERR_BAD_LENGTH;
    else if (safety_latched() && !cmd->in_shutdown)
        rc = ERR_SHUTDOWN_LATCHED;
    else
        rc = cmd->run(payload + 1, r);
    if (rc)
        reply_error(r, payload[0], (uint8_t)rc);
}

void command_frame(void *ctx, uint8_t seq, const uint8_t *payload, size_t n,
                   uint16_t crc)
{
    (void)ctx;
    if (n == 0)
        return;  /* the host never sends bare acks; ignore rather than guess */
    if (seq == link.next_seq) {
        execute(payload, n, &link.last);
        link.next_seq++;
        send_set_ack_seq(link.next_seq);
        link.last_crc = crc;
        link.have_last = 1;
        send_message(link.last.buf, link.last.len);
    } else if (link.have_last && seq == (uint8_t)(link.next_seq - 1) &&
               crc == link.last_crc) {
        send_message(link.last.buf, link.last.len);
    } else {
        uint8_t nak[MSG_NAK_LEN];
        send_message(nak, msg_encode_nak(nak));
    }
}

/* ---- basic commands: who are you, what time is it, how are you */

int handle_identify(struct fw_reply *r)
{
    struct msg_identify_response m = {
        .protocol_version = PROTOCOL_VERSION,
        .schema_hash = SCHEMA_HASH,
        .reset_cause = hal_reset_cause(),
        .tick_hz = FW_TICK_HZ,
        .max_steps = FW_MAX_STEPS,
        .n_leds = FW_N_LEDS,
        .n_triggers = FW_N_TRIGGERS,
        .max_led_on_us = FW_MAX_LED_ON_US,
        .min_period_us = FW_MIN_PERIOD_US,
        .heartbeat_timeout_ms = safety_heartbeat_timeout_ms(),
    };
    r->len = msg_encode_identify_response(r->buf, &m);
    return 0;
}

int handle_get_clock(struct fw_reply *r)
{
    struct msg_clock m = {.tick = hal_ticks()};
    r->len = msg_encode_clock(r->buf, &m);
    return 0;
}

int handle_get_status(struct fw_reply *r)
{
    int led = ledbank_active();
    struct msg_status m = {
        .state = safety_latched() ? STATE_SHUTDOWN
                 : sequencer_running() ? STATE_RUNNING : STATE_IDLE,
        .step = sequencer_step(),
        .n_steps = sequencer_n_steps(),
        .shutdown_reason = safety_reason(),
        .heartbeat_armed = (uint8_t)safety_heartbeat_armed(),
        .heartbeat_timeout_ms = safety_heartbeat_timeout_ms(),
        .led = led < 0 ? FW_NO_LED : (uint8_t)led,
        .triggers = sequencer_triggers(),
        .rx_errors = fw_rx_errors(),
    };
    r->len = msg_encode_status(r->buf, &m);
    return 0;
}
