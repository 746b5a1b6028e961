#include "ledbank.h"

#include "fw.h"
#include "hal.h"
#include "proto_gen.h"
#include "safety.h"
#include "shutdown.h"

static struct {
    int active;           /* lit channel or -1 */
    uint64_t on_tick;
    uint64_t last_on_tick;
    int flashed;
} bank;

void ledbank_init(void)
{
    bank.active = -1;
    bank.on_tick = 0;
    bank.last_on_tick = 0;
    bank.flashed = 0;
    for (uint8_t ch = 0; ch < FW_N_LEDS; ch++)
        hal_set_led(ch, 0);
    shutdown_register(SHUTDOWN_LEDS, ledbank_off);
}

void ledbank_off(uint64_t now)
{
    if (bank.active < 0)
        return;
    uint8_t ch = (uint8_t)bank.active;
    hal_set_led(ch, 0);
    bank.active = -1;
    hal_trace_led(now, ch, 0);
    /* Dark first, then the verdict: a pulse that reached the limit (a late
     * main loop, a late trigger rise) is a fault whoever turned it off. */
    if (now - bank.on_tick >= FW_MAX_LED_ON_US)
        safety_shutdown(now, REASON_LED_ON_TIME);
}

uint64_t ledbank_deadline(void)
{
    return bank.active < 0 ? FW_NO_DEADLINE : bank.on_tick + FW_MAX_LED_ON_US;
}

void ledbank_poll(uint64_t now)
{
    if (bank.active >= 0 && now >= ledbank_deadline())
        ledbank_off(now);
}

int ledbank_on(uint8_t channel, uint8_t level, uint64_t now)
{
    if (channel >= FW_N_LEDS || level == 0 || safety_latched())
        return -1;
    ledbank_off(now);
    if (bank.flashed && now - bank.last_on_tick < FW_MIN_FLASH_INTERVAL_US) {
        safety_shutdown(now, REASON_FLASH_RATE);
        return -1;
    }
    hal_set_led(channel, level);
    bank.active = channel;
    bank.on_tick = now;
    bank.last_on_tick = now;
    bank.flashed = 1;
    hal_trace_led(now, channel, level);
    return 0;
}

int ledbank_active(void)
{
    return bank.active;
}

uint64_t ledbank_on_tick(void)
{
    return bank.on_tick;
}

uint64_t ledbank_last_on_tick(void)
{
    return bank.last_on_tick;
}

int ledbank_has_flashed(void)
{
    return bank.flashed;
}
