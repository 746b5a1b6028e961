#include "safety.h"

#include "fw.h"
#include "hal.h"
#include "proto_gen.h"
#include "pump.h"     /* the vacuum limit reads the pump's sensor */
#include "send.h"
#include "shutdown.h"

static struct {
    uint8_t reason;           /* REASON_NONE while not latched */
    int hb_armed;             /* since the first heartbeat */
    int hb_lapsed;            /* expired, and no heartbeat since */
    uint64_t hb_last;         /* tick of the last heartbeat */
    uint16_t hb_timeout_ms;
} s;

void safety_init(void)
{
    s.reason = REASON_NONE;
    s.hb_armed = 0;
    s.hb_lapsed = 0;
    s.hb_last = 0;
    s.hb_timeout_ms = FW_HEARTBEAT_TIMEOUT_MS;
}

int safety_latched(void)
{
    return s.reason != REASON_NONE;
}

uint8_t safety_reason(void)
{
    return s.reason;
}

int safety_heartbeat_armed(void)
{
    return s.hb_armed;
}

uint16_t safety_heartbeat_timeout_ms(void)
{
    return s.hb_timeout_ms;
}

void safety_shutdown(uint64_t now, uint8_t reason)
{
    if (safety_latched() || reason == REASON_NONE)
        return;
    s.reason = reason;
    /* Outputs first, report second: a full link must not delay the dark. */
    shutdown_run(now);
    hal_trace_shutdown(now, proto_reason_name(reason));
    uint8_t buf[MSG_SHUTDOWN_LEN];
    struct msg_shutdown m = {.reason = reason};
    send_message(buf, msg_encode_shutdown(buf, &m));
}

static uint64_t heartbeat_expiry(void)
{
    return s.hb_last + (uint64_t)s.hb_timeout_ms * 1000u;
}

void safety_poll(uint64_t now)
{
    if (hal_estop_active())
        safety_shutdown(now, REASON_ESTOP);
    if (s.hb_armed && !s.hb_lapsed && now > heartbeat_expiry()) {
        /* An expiry disarms the watchdog until the next heartbeat, which
         * re-arms it and may choose its timeout afresh (handle_heartbeat). */
        s.hb_lapsed = 1;
        safety_shutdown(now, REASON_HEARTBEAT_LOST);
    }
}

uint64_t safety_deadline(void)
{
    if (s.hb_armed && !s.hb_lapsed && !safety_latched())
        return heartbeat_expiry() + 1;
    return FW_NO_DEADLINE;
}

/* ---- commands */

int handle_heartbeat(const struct cmd_heartbeat *a, struct fw_reply *r)
{
    (void)r;
    if (a->timeout_ms != 0) {
        if (a->timeout_ms < FW_MIN_HEARTBEAT_TIMEOUT_MS ||
            a->timeout_ms > FW_HEARTBEAT_TIMEOUT_MS)
            return ERR_BAD_ARGUMENT;
        /* Armed, the timeout only shortens: a host (or a stray command)
         * cannot stretch the watchdog it is being watched by. */
        if (s.hb_armed && !s.hb_lapsed && a->timeout_ms > s.hb_timeout_ms)
            return ERR_HEARTBEAT_LONGER;
        s.hb_timeout_ms = a->timeout_ms;
    }
    safety_heartbeat_beat(hal_ticks());
    return 0;
}

void safety_heartbeat_beat(uint64_t tick)
{
    s.hb_armed = 1;
    s.hb_lapsed = 0;
    s.hb_last = tick;
}

int handle_emergency_stop(struct fw_reply *r)
{
    (void)r;
    safety_shutdown(hal_ticks(), REASON_HOST_REQUEST);
    return 0;
}

static int cause_present(uint64_t now)
{
    switch (s.reason) {
    case REASON_HEARTBEAT_LOST:
        /* Until a heartbeat re-arms the watchdog. */
        return !s.hb_armed || s.hb_lapsed || now > heartbeat_expiry();
    case REASON_ESTOP:
        return hal_estop_active();
    case REASON_VACUUM_LIMIT: {
        uint16_t adc = hal_vacuum_adc();
        return adc >= 4095u || pump_adc_to_kpa_x100(adc) >= FW_VACUUM_LIMIT_KPA_X100;
    }
    default:
        /* The others are events, not states: outputs are already off. */
        return 0;
    }
}

int handle_clear_shutdown(struct fw_reply *r)
{
    (void)r;
    if (!safety_latched())
        return ERR_NOT_SHUTDOWN;
    if (cause_present(hal_ticks()))
        return ERR_CAUSE_PRESENT;
    s.reason = REASON_NONE;
    return 0;
}
