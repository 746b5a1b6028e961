#include "plant.h"

#include <math.h>

void plant_init(struct plant *pl, uint64_t t)
{
    pl->t = t;
    pl->vacuum_kpa = 0.0;
    pl->pwm = 0;
    pl->vent_open = 1;
    pl->leak_per_s = 0.0;
    pl->stuck_pwm = -1;
    pl->vent_stuck_closed = 0;
}

void plant_advance(struct plant *pl, uint64_t t)
{
    if (t <= pl->t)
        return;
    double dt = (double)(t - pl->t) * 1e-6;
    double u = (pl->stuck_pwm >= 0 ? pl->stuck_pwm : pl->pwm) / 1000.0;
    int vent = pl->vent_open && !pl->vent_stuck_closed;
    /* dv/dt = a - b v, solved exactly: v -> a/b with rate b. */
    double a = PLANT_Q_PUMP_KPA_S * u;
    double b = PLANT_Q_PUMP_KPA_S * u / PLANT_V_STALL_KPA + PLANT_G_SEAL_PER_S +
               pl->leak_per_s + (vent ? PLANT_G_VENT_PER_S : 0.0);
    double v_inf = a / b;
    pl->vacuum_kpa = v_inf + (pl->vacuum_kpa - v_inf) * exp(-b * dt);
    pl->t = t;
}

void plant_set_pwm(struct plant *pl, uint64_t t, uint16_t pwm)
{
    plant_advance(pl, t);
    pl->pwm = pwm;
}

void plant_set_vent(struct plant *pl, uint64_t t, int open)
{
    plant_advance(pl, t);
    pl->vent_open = open;
}

void plant_set_leak(struct plant *pl, uint64_t t, uint16_t leak_permille)
{
    plant_advance(pl, t);
    pl->leak_per_s = PLANT_Q_PUMP_KPA_S * leak_permille / 1000.0;
}

uint16_t plant_adc(struct plant *pl, uint64_t t)
{
    plant_advance(pl, t);
    double code = pl->vacuum_kpa / PLANT_FULL_SCALE_KPA * 4095.0;
    if (code < 0.0)
        code = 0.0;
    if (code > 4095.0)
        code = 4095.0;
    return (uint16_t)lround(code);
}
