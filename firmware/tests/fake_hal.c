#include "fake_hal.h"

#include <string.h>

#include "frame.h"
#include "fw.h"
#include "hal.h"

uint64_t fake_now;
int fake_estop;
struct fake_event fake_events[FAKE_MAX_EVENTS];
size_t fake_n_events;
uint8_t fake_leds[256];
uint16_t fake_triggers;
struct rx_frame fake_frames[FAKE_MAX_FRAMES];
size_t fake_n_frames;

struct head_event fake_head_events[FAKE_MAX_HEAD_EVENTS];
size_t fake_n_head_events;
uint16_t fake_pump_pwm;
int fake_vent_open;
uint8_t fake_source;
struct plant fake_plant;
int fake_adc_override = -1;

static struct frame_parser host_parser;
static uint8_t host_seq;

uint64_t hal_ticks(void) { return fake_now; }
void hal_set_led(uint8_t ch, uint8_t level) { fake_leds[ch] = level; }
void hal_set_triggers(uint16_t mask) { fake_triggers = mask; }
uint8_t hal_reset_cause(void) { return RESET_POWER_ON; }
int hal_estop_active(void) { return fake_estop; }

static void record(uint64_t tick, char kind, uint32_t a, uint32_t b, const char *name)
{
    if (fake_n_events < FAKE_MAX_EVENTS)
        fake_events[fake_n_events++] = (struct fake_event){tick, kind, a, b, name};
}

void hal_trace_led(uint64_t tick, uint8_t ch, uint8_t level) { record(tick, 'L', ch, level, NULL); }
void hal_trace_triggers(uint64_t tick, uint16_t mask, int rising) { record(tick, 'T', mask, (uint32_t)rising, NULL); }
void hal_trace_shutdown(uint64_t tick, const char *name) { record(tick, 'S', 0, 0, name); }

void hal_set_pump(uint16_t pwm)
{
    fake_pump_pwm = pwm;
    plant_set_pwm(&fake_plant, fake_now, pwm);
}

void hal_set_vent(int open)
{
    fake_vent_open = open;
    plant_set_vent(&fake_plant, fake_now, open);
}

void hal_set_source(uint8_t level) { fake_source = level; }

uint16_t hal_vacuum_adc(void)
{
    uint16_t code = plant_adc(&fake_plant, fake_now);
    return fake_adc_override >= 0 ? (uint16_t)fake_adc_override : code;
}

void hal_sim_set_leak(uint16_t leak_permille) { plant_set_leak(&fake_plant, fake_now, leak_permille); }

static void head(uint64_t tick, char kind, uint32_t value)
{
    if (fake_n_head_events < FAKE_MAX_HEAD_EVENTS)
        fake_head_events[fake_n_head_events++] = (struct head_event){tick, kind, value};
}

void hal_trace_pump(uint64_t tick, uint16_t pwm) { head(tick, 'P', pwm); }
void hal_trace_vent(uint64_t tick, int open) { head(tick, 'V', (uint32_t)open); }
void hal_trace_source(uint64_t tick, uint8_t level) { head(tick, 'C', level); }
void hal_trace_vacuum(uint64_t tick, uint16_t kpa_x100) { head(tick, 'A', kpa_x100); }

const struct head_event *fake_last_head(char kind)
{
    for (size_t i = fake_n_head_events; i-- > 0;)
        if (fake_head_events[i].kind == kind)
            return &fake_head_events[i];
    return NULL;
}

static void host_frame(void *ctx, uint8_t seq, const uint8_t *payload, size_t n, uint16_t crc)
{
    (void)ctx;
    (void)crc;
    if (fake_n_frames >= FAKE_MAX_FRAMES)
        return;
    struct rx_frame *f = &fake_frames[fake_n_frames++];
    f->seq = seq;
    f->n = n;
    memcpy(f->payload, payload, n);
}

void hal_write(const uint8_t *data, size_t n)
{
    frame_parser_feed(&host_parser, fake_now, data, n, host_frame, NULL);
}

void fake_reset(uint64_t now)
{
    fake_now = now;
    fake_estop = 0;
    fake_n_events = 0;
    fake_n_frames = 0;
    fake_triggers = 0;
    host_seq = 0;
    memset(fake_leds, 0, sizeof(fake_leds));
    fake_n_head_events = 0;
    fake_adc_override = -1;
    plant_init(&fake_plant, now);
    frame_parser_init(&host_parser, FRAME_MAX);
    fw_init();
}

void fake_rx(const uint8_t *data, size_t n) { fw_rx(fake_now, data, n); }

const struct rx_frame *fake_call(const uint8_t *payload, size_t n)
{
    uint8_t out[FRAME_MAX];
    size_t len = frame_encode(out, host_seq++, payload, n);
    size_t before = fake_n_frames;
    fw_rx(fake_now, out, len);
    return fake_n_frames > before ? &fake_frames[fake_n_frames - 1] : NULL;
}

const struct rx_frame *fake_call_id(uint8_t cmd_id) { return fake_call(&cmd_id, 1); }

static uint8_t *put(uint8_t *p, uint64_t v, int n)
{
    for (int i = 0; i < n; i++, v >>= 8)
        *p++ = (uint8_t)v;
    return p;
}

uint64_t fake_le(const uint8_t *p, int n)
{
    uint64_t v = 0;
    for (int i = n - 1; i >= 0; i--)
        v = (v << 8) | p[i];
    return v;
}

const struct rx_frame *fake_heartbeat(uint16_t timeout_ms)
{
    uint8_t b[3] = {CMD_HEARTBEAT};
    put(b + 1, timeout_ms, 2);
    return fake_call(b, sizeof(b));
}

const struct rx_frame *fake_plan_step(uint16_t index, uint8_t led, uint8_t level,
                                      uint32_t settle_us, uint32_t exposure_us,
                                      uint32_t period_us, uint16_t mask)
{
    uint8_t b[20] = {CMD_PLAN_STEP}, *p = b + 1;
    p = put(p, index, 2);
    p = put(p, led, 1);
    p = put(p, level, 1);
    p = put(p, settle_us, 4);
    p = put(p, exposure_us, 4);
    p = put(p, period_us, 4);
    p = put(p, mask, 2);
    return fake_call(b, (size_t)(p - b));
}

const struct rx_frame *fake_plan_start(uint64_t start_tick)
{
    uint8_t b[9] = {CMD_PLAN_START};
    put(b + 1, start_tick, 8);
    return fake_call(b, sizeof(b));
}

const struct rx_frame *fake_pump_set(uint16_t setpoint, uint16_t tolerance, uint16_t settle_ms)
{
    uint8_t b[7] = {CMD_PUMP_SET}, *q = b + 1;
    q = put(q, setpoint, 2);
    q = put(q, tolerance, 2);
    put(q, settle_ms, 2);
    return fake_call(b, sizeof(b));
}

const struct rx_frame *fake_source_led(uint8_t level)
{
    uint8_t b[2] = {CMD_SOURCE_LED, level};
    return fake_call(b, sizeof(b));
}

int fake_error_code(const struct rx_frame *f)
{
    if (!f || f->n != MSG_ERROR_LEN || f->payload[0] != MSG_ERROR)
        return 0;
    return f->payload[2];
}

void fake_run_until(uint64_t tick)
{
    for (int guard = 0; guard < 1000000; guard++) {
        uint64_t d = fw_next_deadline();
        if (d > tick)
            break;
        if (d > fake_now)
            fake_now = d;
        fw_poll();
    }
    fake_now = tick;
    fw_poll();
}

void fake_wake_at(uint64_t tick)
{
    fake_now = tick;
    fw_poll();
}

size_t fake_count(char kind)
{
    size_t n = 0;
    for (size_t i = 0; i < fake_n_events; i++)
        n += fake_events[i].kind == kind;
    return n;
}

size_t fake_count_msgs(uint8_t msg_id)
{
    size_t n = 0;
    for (size_t i = 0; i < fake_n_frames; i++)
        n += fake_frames[i].n > 0 && fake_frames[i].payload[0] == msg_id;
    return n;
}

const struct rx_frame *fake_find_msg(uint8_t msg_id, size_t nth)
{
    for (size_t i = 0; i < fake_n_frames; i++)
        if (fake_frames[i].n > 0 && fake_frames[i].payload[0] == msg_id && nth-- == 0)
            return &fake_frames[i];
    return NULL;
}
