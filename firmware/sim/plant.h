/* The sensor head's pneumatics, simulated for the native port and the
 * unit tests (never built for a real controller).
 *
 * One chamber (membrane cup + tubing) at vacuum v kPa below ambient:
 *
 *   dv/dt = Q_pump u (1 - v / V_stall) - (G_seal + G_leak + G_vent open) v
 *
 * a diaphragm pump whose flow falls to zero at its stall vacuum, a small
 * seal leak of the membrane on skin, an injectable leak orifice and the
 * vent valve, all linear in v (laminar through small orifices).  For
 * constant inputs that is first order, so each interval between input
 * changes is integrated exactly.  A stall above the firmware limit means a
 * pump stuck on can really exceed it, which the limit tests need. */
#ifndef FACEDOME_SIM_PLANT_H
#define FACEDOME_SIM_PLANT_H

#include <stdint.h>

#define PLANT_Q_PUMP_KPA_S 20.0     /* pump flow into 0 kPa at full duty */
#define PLANT_V_STALL_KPA 30.0
#define PLANT_G_SEAL_PER_S 1.0
#define PLANT_G_VENT_PER_S 200.0
#define PLANT_FULL_SCALE_KPA 20.0   /* the sensor: 4095 = 20 kPa */

struct plant {
    uint64_t t;              /* tick the state is valid at */
    double vacuum_kpa;
    uint16_t pwm;            /* permille, as commanded */
    int vent_open;
    double leak_per_s;       /* injected leak conductance */
    int stuck_pwm;           /* >= 0: the pump runs at this, whatever is commanded */
    int vent_stuck_closed;
};

void plant_init(struct plant *pl, uint64_t t);
void plant_advance(struct plant *pl, uint64_t t);
void plant_set_pwm(struct plant *pl, uint64_t t, uint16_t pwm);
void plant_set_vent(struct plant *pl, uint64_t t, int open);
/* leak_permille: the leak's flow at 1 kPa in 1/1000 of the pump's flow. */
void plant_set_leak(struct plant *pl, uint64_t t, uint16_t leak_permille);
uint16_t plant_adc(struct plant *pl, uint64_t t);

#endif
