/* Call sites of the instruction-count probes: see probe.h. */
#include "probe.h"

volatile uint32_t target_probe_calls;

uint32_t target_probe_loop(uint32_t n)
{
    const uint32_t result = target_known_loop(n);
    target_probe_calls++;
    return result;
}

uint32_t target_probe_nested(uint32_t n)
{
    const uint32_t result = target_known_nested(n);
    target_probe_calls++;
    return result;
}
