/* The modelled host of sim_host_heartbeat, and sim_leak. */
#include "sim_host.h"

#ifdef FACEDOME_SIM_COMMANDS

#include "hal.h"
#include "proto_gen.h"
#include "safety.h"

static struct {
    uint32_t left;        /* heartbeats still to come */
    uint32_t period_us;
    uint64_t next;
} hb;
static int clock_held;

void sim_host_init(void)
{
    hb.left = 0;
    clock_held = 0;
}

int sim_host_clock_held(void)
{
    return clock_held;
}

int handle_sim_clock_hold(const struct cmd_sim_clock_hold *a, struct fw_reply *r)
{
    (void)r;
    if (a->hold > 1)
        return ERR_BAD_ARGUMENT;
    clock_held = a->hold;
    return 0;
}

void sim_host_poll(uint64_t now)
{
    /* Each beat at its own tick, as a host that was on time would. */
    while (hb.left && now >= hb.next) {
        safety_heartbeat_beat(hb.next);
        hb.left--;
        hb.next += hb.period_us;
    }
}

uint64_t sim_host_deadline(void)
{
    return hb.left ? hb.next : UINT64_MAX;
}

int handle_sim_host_heartbeat(const struct cmd_sim_host_heartbeat *a, struct fw_reply *r)
{
    (void)r;
    if (a->count && (a->period_ms == 0 || a->period_ms >= safety_heartbeat_timeout_ms()))
        return ERR_BAD_ARGUMENT;
    hb.left = a->count;
    hb.period_us = (uint32_t)a->period_ms * 1000u;
    hb.next = hal_ticks() + hb.period_us;
    return 0;
}

int handle_sim_leak(const struct cmd_sim_leak *a, struct fw_reply *r)
{
    (void)r;
    hal_sim_set_leak(a->leak_permille);
    return 0;
}

#endif
