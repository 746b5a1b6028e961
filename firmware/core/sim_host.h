/* Simulation-only parts of the core (FACEDOME_SIM_COMMANDS): a modelled
 * host heartbeat on the MCU clock, so that virtual-time runs can keep the
 * heartbeat alive and drop it at an exact tick.  Without the define these
 * are empty and the sim_* commands do not exist. */
#ifndef FACEDOME_SIM_HOST_H
#define FACEDOME_SIM_HOST_H

#include <stdint.h>

#ifdef FACEDOME_SIM_COMMANDS
void sim_host_init(void);
void sim_host_poll(uint64_t now);
uint64_t sim_host_deadline(void);
/* Non-zero while sim_clock_hold(1) holds the virtual clock. */
int sim_host_clock_held(void);
#else
static inline void sim_host_init(void) {}
static inline void sim_host_poll(uint64_t now) { (void)now; }
static inline uint64_t sim_host_deadline(void) { return UINT64_MAX; }
static inline int sim_host_clock_held(void) { return 0; }
#endif

#endif
