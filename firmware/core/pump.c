#include "pump.h"

#include "hal.h"
#include "proto_gen.h"
#include "safety.h"
#include "send.h"
#include "shutdown.h"

/* PI gains, fixed point so the loop costs the same on any core.  The
 * plant near 5 kPa (firmware/sim/plant.c, and a small diaphragm pump
 * into a ~10 ml chamber) is first order with tau ~0.8 s and a gain of
 * ~14 kPa per unit duty; cancelling that pole for a ~0.1 s closed loop
 * gives Kp ~0.6 duty/kPa and Ki ~0.7 duty/(kPa s).  In permille per
 * 0.01 kPa: Kp = 6, Ki = 7.2/s = 7.4/256 per 4 ms tick. */
#define KP 6
#define KI_Q8 7
#define Q8 256

static struct {
    uint8_t state;            /* PUMP_STATE_* */
    int running;
    uint64_t next_tick;
    uint16_t setpoint, tolerance, settle_ms;
    uint16_t adc, vacuum, pwm;
    int vent_open;
    uint8_t source;
    int32_t integ_q8;         /* integral term, permille x 256 */
    uint64_t set_tick;
    int in_tol, out_tol;
    uint64_t in_tol_since, out_tol_since;
    int vac_traced;
    uint64_t vac_trace_tick;
} p;

uint16_t pump_adc_to_kpa_x100(uint16_t adc)
{
    if (adc > 4095u)
        adc = 4095u;
    return (uint16_t)(((uint32_t)adc * FW_PRESSURE_FULL_SCALE_KPA_X100 + 2047u) / 4095u);
}

static void set_pwm(uint64_t now, uint16_t pwm)
{
    if (pwm == p.pwm)
        return;
    p.pwm = pwm;
    hal_set_pump(pwm);
    hal_trace_pump(now, pwm);
}

static void set_vent(uint64_t now, int open)
{
    if (open == p.vent_open)
        return;
    p.vent_open = open;
    hal_set_vent(open);
    hal_trace_vent(now, open);
}

static void set_source(uint64_t now, uint8_t level)
{
    if (level == p.source)
        return;
    p.source = level;
    hal_set_source(level);
    hal_trace_source(now, level);
}

void pump_init(void)
{
    uint64_t now = hal_ticks();
    p.state = PUMP_STATE_IDLE;
    p.running = 0;
    p.integ_q8 = 0;
    p.vac_traced = 0;
    p.adc = p.vacuum = 0;
    /* Drive every output to its safe state, whatever the pins held. */
    p.pwm = 1;
    p.vent_open = 0;
    p.source = 1;
    set_pwm(now, 0);
    set_vent(now, 1);
    set_source(now, 0);
    shutdown_register(SHUTDOWN_PUMP, pump_safe);
}

void pump_safe(uint64_t now)
{
    set_pwm(now, 0);
    set_vent(now, 1);
    set_source(now, 0);
    p.integ_q8 = 0;
    if (p.state != PUMP_STATE_LEAK)
        p.state = PUMP_STATE_IDLE;
}

static void event(uint64_t now, uint8_t kind)
{
    uint8_t buf[MSG_PUMP_EVENT_LEN];
    struct msg_pump_event m = {.event = kind, .vacuum_kpa_x100 = p.vacuum, .tick = now};
    send_message(buf, msg_encode_pump_event(buf, &m));
}

static void leak(uint64_t now, uint8_t kind, uint8_t reason)
{
    p.state = PUMP_STATE_LEAK;
    event(now, kind);
    safety_shutdown(now, reason);   /* calls pump_safe() */
}

static void trace_vacuum(uint64_t now, int force)
{
    if (force || !p.vac_traced || now - p.vac_trace_tick >= PUMP_VAC_TRACE_US) {
        hal_trace_vacuum(now, p.vacuum);
        p.vac_traced = 1;
        p.vac_trace_tick = now;
    }
}

static void regulate(uint64_t now)
{
    int32_t e = (int32_t)p.setpoint - (int32_t)p.vacuum;
    int32_t pterm = KP * e;
    int32_t u = pterm + p.integ_q8 / Q8;
    /* Anti-windup: no integration while saturated and the error pushes
     * further into the saturation (conditional integration). */
    if (!((u >= (int32_t)FW_PUMP_PWM_MAX && e > 0) || (u <= 0 && e < 0))) {
        p.integ_q8 += KI_Q8 * e;
        if (p.integ_q8 < 0)
            p.integ_q8 = 0;
        if (p.integ_q8 > (int32_t)FW_PUMP_PWM_MAX * Q8)
            p.integ_q8 = (int32_t)FW_PUMP_PWM_MAX * Q8;
        u = pterm + p.integ_q8 / Q8;
    }
    if (u < 0)
        u = 0;
    if (u > (int32_t)FW_PUMP_PWM_MAX)
        u = (int32_t)FW_PUMP_PWM_MAX;
    set_pwm(now, (uint16_t)u);

    int within = (e < 0 ? -e : e) <= (int32_t)p.tolerance;
    if (within && !p.in_tol)
        p.in_tol_since = now;
    p.in_tol = within;
    if (!within && !p.out_tol)
        p.out_tol_since = now;
    p.out_tol = !within;

    if (p.state == PUMP_STATE_PUMPING) {
        if (within && now - p.in_tol_since >= (uint64_t)p.settle_ms * 1000u) {
            p.state = PUMP_STATE_SETTLED;
            event(now, PUMP_EVENT_SETTLED);
        } else if (now - p.set_tick >=
                   ((uint64_t)FW_PUMP_REACH_TIMEOUT_MS + p.settle_ms) * 1000u) {
            leak(now, PUMP_EVENT_LEAK, REASON_PUMP_LEAK);
        }
    } else if (p.state == PUMP_STATE_SETTLED && p.out_tol &&
               now - p.out_tol_since >= (uint64_t)FW_PUMP_LOST_MS * 1000u) {
        leak(now, PUMP_EVENT_LOST, REASON_VACUUM_LOST);
    }
}

static void control_step(uint64_t now)
{
    p.adc = hal_vacuum_adc();
    p.vacuum = pump_adc_to_kpa_x100(p.adc);
    trace_vacuum(now, 0);
    /* The hard limit first, in every state; a sensor at full scale is
     * broken or beyond its range, and is treated as over the limit. */
    if (p.adc >= 4095u || p.vacuum >= FW_VACUUM_LIMIT_KPA_X100) {
        safety_shutdown(now, REASON_VACUUM_LIMIT);
        pump_safe(now);   /* also when a shutdown was already latched */
        return;
    }
    if (p.state == PUMP_STATE_PUMPING || p.state == PUMP_STATE_SETTLED) {
        regulate(now);
    } else if (p.vacuum < PUMP_VENTED_KPA_X100) {
        p.running = 0;    /* off and vented: nothing left to watch */
        trace_vacuum(now, 1);
    }
}

void pump_poll(uint64_t now)
{
    if (!p.running || now < p.next_tick)
        return;
    control_step(now);
    /* On the schedule, not on when this pass ran; a missed tick is
     * skipped, never run twice in a row. */
    p.next_tick += PUMP_PERIOD_US;
    if (p.next_tick <= now)
        p.next_tick = now + PUMP_PERIOD_US;
}

uint64_t pump_deadline(void)
{
    return p.running ? p.next_tick : UINT64_MAX;
}

int pump_running(void) { return p.running; }
uint8_t pump_state(void) { return p.state; }
uint16_t pump_vacuum(void) { return p.vacuum; }

/* ---- commands */

int handle_pump_set(const struct cmd_pump_set *a, struct fw_reply *r)
{
    (void)r;
    uint64_t now = hal_ticks();
    if (!safety_heartbeat_armed())
        return ERR_NO_HEARTBEAT;
    if (a->setpoint_kpa_x100 == 0 || a->setpoint_kpa_x100 > FW_MAX_SETPOINT_KPA_X100 ||
        a->tolerance_kpa_x100 == 0 || a->tolerance_kpa_x100 > FW_MAX_TOLERANCE_KPA_X100 ||
        a->tolerance_kpa_x100 >= a->setpoint_kpa_x100 || a->settle_ms > FW_MAX_SETTLE_MS)
        return ERR_BAD_ARGUMENT;
    p.setpoint = a->setpoint_kpa_x100;
    p.tolerance = a->tolerance_kpa_x100;
    p.settle_ms = a->settle_ms;
    p.state = PUMP_STATE_PUMPING;
    p.set_tick = now;
    p.in_tol = p.out_tol = 0;
    set_vent(now, 0);
    if (!p.running) {
        p.running = 1;
        p.next_tick = now;
    }
    return 0;
}

int handle_pump_off(struct fw_reply *r)
{
    (void)r;
    pump_safe(hal_ticks());
    p.state = PUMP_STATE_IDLE;
    return 0;
}

int handle_source_led(const struct cmd_source_led *a, struct fw_reply *r)
{
    (void)r;
    if (a->level != 0 && !safety_heartbeat_armed())
        return ERR_NO_HEARTBEAT;
    set_source(hal_ticks(), a->level);
    return 0;
}

int handle_pump_status(struct fw_reply *r)
{
    /* A fresh reading even while the loop sleeps; a vacuum where none
     * should be wakes the loop, which holds the limit. */
    p.adc = hal_vacuum_adc();
    p.vacuum = pump_adc_to_kpa_x100(p.adc);
    if (!p.running && p.vacuum >= PUMP_VENTED_KPA_X100) {
        p.running = 1;
        p.next_tick = hal_ticks();
    }
    struct msg_pump_report m = {
        .vacuum_kpa_x100 = p.vacuum,
        .setpoint_kpa_x100 = p.state == PUMP_STATE_IDLE ? 0 : p.setpoint,
        .tolerance_kpa_x100 = p.tolerance,
        .pwm = p.pwm,
        .state = p.state,
        .vent_open = (uint8_t)p.vent_open,
        .source_level = p.source,
        .adc = p.adc,
    };
    r->len = msg_encode_pump_report(r->buf, &m);
    return 0;
}
