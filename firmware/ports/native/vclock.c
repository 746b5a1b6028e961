#include "vclock.h"

#include "fw.h"
#include "sim_host.h"

uint64_t vclock_next(uint64_t now)
{
    if (!fw_busy() || sim_host_clock_held())
        return now;
    uint64_t d = fw_next_deadline();
    return (d != FW_NO_DEADLINE && d > now) ? d : now;
}
