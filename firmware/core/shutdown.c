#include "shutdown.h"

#include <stddef.h>

static shutdown_handler handlers[SHUTDOWN_N_SLOTS];

void shutdown_register(enum shutdown_slot slot, shutdown_handler handler)
{
    if ((unsigned)slot < SHUTDOWN_N_SLOTS)
        handlers[slot] = handler;
}

void shutdown_run(uint64_t now)
{
    for (size_t i = 0; i < SHUTDOWN_N_SLOTS; i++)
        if (handlers[i] != NULL)
            handlers[i](now);
}
