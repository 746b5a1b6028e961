#include "sequencer.h"

#include "exposure.h"
#include "fw.h"
#include "hal.h"
#include "ledbank.h"
#include "proto_gen.h"
#include "safety.h"
#include "send.h"
#include "shutdown.h"

struct step {
    uint32_t settle_us, exposure_us, period_us;
    uint16_t trigger_mask;
    uint8_t led, level;
};

enum phase { PH_LED_ON, PH_RISE, PH_FALL, PH_NEXT };

static struct step plan[FW_MAX_STEPS];
static uint16_t n_steps;

static struct {
    int running;
    uint16_t k;              /* current step */
    enum phase phase;        /* the next event of step k */
    uint64_t t0;             /* scheduled start of step k */
    uint64_t rise_tick;      /* actual tick the triggers rose */
    uint8_t flags;
    uint16_t triggers;       /* lines now high */
} run;

void sequencer_init(void)
{
    n_steps = 0;
    run.running = 0;
    run.k = 0;
    run.triggers = 0;
    hal_set_triggers(0);
    shutdown_register(SHUTDOWN_SEQUENCER, sequencer_stop);
}

static void triggers_set(uint16_t mask, uint64_t now)
{
    uint16_t changed = mask ^ run.triggers;
    if (!changed)
        return;
    hal_set_triggers(mask);
    run.triggers = mask;
    hal_trace_triggers(now, changed, mask != 0);
}

void sequencer_stop(uint64_t now)
{
    triggers_set(0, now);
    if (run.running)
        ledbank_off(now);
    run.running = 0;
    exposure_cancel();
}

uint64_t sequencer_deadline(void)
{
    if (!run.running)
        return FW_NO_DEADLINE;
    const struct step *s = &plan[run.k];
    switch (run.phase) {
    case PH_LED_ON: return run.t0;   /* may be moved later by step_event: see there */
    case PH_RISE: return run.t0 + s->settle_us;
    case PH_FALL: return run.rise_tick + s->exposure_us;   /* the width is the plan's, even after a late rise */
    default: return run.t0 + s->period_us;
    }
}

static void report_frame(uint64_t end_tick)
{
    const struct step *s = &plan[run.k];
    uint8_t buf[MSG_FRAME_REPORT_LEN];
    struct msg_frame_report m = {
        .step = run.k,
        .trigger_mask = s->trigger_mask,
        .start_tick = run.rise_tick,
        .end_tick = end_tick,
        .flags = run.flags,
    };
    send_message(buf, msg_encode_frame_report(buf, &m));
}

static void report_rise(void)
{
    uint8_t buf[MSG_TRIGGER_RISE_LEN];
    struct msg_trigger_rise m = {
        .step = run.k,
        .trigger_mask = plan[run.k].trigger_mask,
        .tick = run.rise_tick,
    };
    send_message(buf, msg_encode_trigger_rise(buf, &m));
}

static void step_event(uint64_t now)
{
    const struct step *s = &plan[run.k];
    switch (run.phase) {
    case PH_LED_ON:
        run.flags = 0;
        /* The schedule is kept, except that a step never lights sooner after the last
         * flash than the flash-rate cap allows: when the previous step came late (a busy
         * host process on the native port; not the timer-driven STM32), this one and the
         * rest of the plan move later instead of tripping the cap.  The frame reports
         * carry the real ticks, so the host loses nothing. */
        if (ledbank_has_flashed() && now < ledbank_last_on_tick() + FW_MIN_FLASH_INTERVAL_US) {
            run.t0 = ledbank_last_on_tick() + FW_MIN_FLASH_INTERVAL_US;
            return;
        }
        if (s->led == FW_NO_LED)
            run.flags |= FRAME_FLAG_DARK;
        else if (ledbank_on(s->led, s->level, now) != 0)
            return;  /* refused: a shutdown has stopped the plan */
        run.phase = PH_RISE;
        break;
    case PH_RISE:
        /* Windows first: an echoed or captured edge may come at once. */
        exposure_arm(run.k, s->trigger_mask, now, run.t0 + s->period_us);
        triggers_set(s->trigger_mask, now);
        run.rise_tick = now;
        if (now - (run.t0 + s->settle_us) > SEQ_LATE_US)
            run.flags |= FRAME_FLAG_LATE;
        report_rise();
        run.phase = PH_FALL;
        break;
    case PH_FALL:
        triggers_set(0, now);
        ledbank_off(now);
        report_frame(now);
        run.phase = PH_NEXT;
        break;
    case PH_NEXT:
        run.t0 += s->period_us;
        if (++run.k == n_steps) {
            run.running = 0;
            uint8_t buf[MSG_PLAN_DONE_LEN];
            struct msg_plan_done m = {.n_steps = n_steps};
            send_message(buf, msg_encode_plan_done(buf, &m));
        } else {
            run.phase = PH_LED_ON;
        }
        break;
    }
}

void sequencer_poll(void)
{
    while (run.running) {
        uint64_t now = hal_ticks();
        if (now < sequencer_deadline())
            return;
        step_event(now);
    }
}

int sequencer_running(void) { return run.running; }
uint16_t sequencer_step(void) { return run.k; }
uint16_t sequencer_n_steps(void) { return n_steps; }
uint16_t sequencer_triggers(void) { return run.triggers; }

/* ---- commands */

int handle_plan_clear(struct fw_reply *r)
{
    (void)r;
    if (run.running)
        return ERR_BUSY;
    n_steps = 0;
    run.k = 0;
    return 0;
}

int handle_plan_step(const struct cmd_plan_step *a, struct fw_reply *r)
{
    (void)r;
    if (run.running)
        return ERR_BUSY;
    if (a->index >= FW_MAX_STEPS || a->index > n_steps)
        return ERR_BAD_ARGUMENT;  /* steps are uploaded in order, no holes */
    if (a->led == FW_NO_LED ? a->level != 0 : (a->led >= FW_N_LEDS || a->level == 0))
        return ERR_BAD_ARGUMENT;
    if (a->exposure_us == 0)
        return ERR_BAD_ARGUMENT;
    /* A planned on-time that reaches the limit would meet the LED bank's
     * on-time cut on schedule (or one tick late): refused, not run. */
    uint64_t lit_us = (uint64_t)a->settle_us + a->exposure_us;
    if (lit_us >= FW_MAX_LED_ON_US)
        return ERR_ON_TIME_TOO_LONG;
    if (a->period_us < lit_us + FW_MIN_GAP_US || a->period_us < FW_MIN_PERIOD_US)
        return ERR_PERIOD_TOO_SHORT;
    plan[a->index] = (struct step){
        .settle_us = a->settle_us, .exposure_us = a->exposure_us,
        .period_us = a->period_us, .trigger_mask = a->trigger_mask,
        .led = a->led, .level = a->level,
    };
    if (a->index == n_steps)
        n_steps++;
    return 0;
}

int handle_plan_start(const struct cmd_plan_start *a, struct fw_reply *r)
{
    (void)r;
    uint64_t now = hal_ticks();
    if (run.running)
        return ERR_BUSY;
    if (n_steps == 0)
        return ERR_PLAN_EMPTY;
    if (!safety_heartbeat_armed())
        return ERR_NO_HEARTBEAT;
    if (a->start_tick <= now || a->start_tick - now > FW_MAX_START_LEAD_US)
        return ERR_START_IN_PAST;
    uint64_t total_us = 0;
    for (uint16_t i = 0; i < n_steps; i++)
        total_us += plan[i].period_us;
    if (total_us > FW_MAX_PLAN_US)
        return ERR_PLAN_TOO_LONG;
    /* A restart right after an abort must respect the flash-rate cap too. */
    if (ledbank_has_flashed() && a->start_tick < ledbank_last_on_tick() + FW_MIN_PERIOD_US)
        return ERR_PERIOD_TOO_SHORT;
    run.running = 1;
    run.k = 0;
    run.phase = PH_LED_ON;
    run.t0 = a->start_tick;
    return 0;
}

int handle_plan_abort(struct fw_reply *r)
{
    (void)r;
    sequencer_stop(hal_ticks());
    return 0;
}
