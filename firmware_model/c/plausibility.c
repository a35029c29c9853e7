/* Clamp-force gradient check: see plausibility.h. */
#include "plausibility.h"

#include "ecu_generated.h"

uint8_t force_gradient_plausible(int32_t reference_raw, int32_t sample_raw, uint32_t elapsed_cycles,
                                 uint32_t max_step_n_per_cycle)
{
    const uint32_t span_raw =
        (uint32_t)(ECU_GEN_CLAMP_FORCE_VALID_MAX_RAW - ECU_GEN_CLAMP_FORCE_VALID_MIN_RAW);
    uint32_t cap_cycles = span_raw / max_step_n_per_cycle + 1u;
    uint32_t cycles = (elapsed_cycles < cap_cycles) ? elapsed_cycles : cap_cycles;
    /* <= 50000 + max_step_n_per_cycle <= 100000 */
    int32_t bound_raw = (int32_t)(max_step_n_per_cycle * cycles);
    int32_t step_raw = sample_raw - reference_raw;
    return (uint8_t)(step_raw >= -bound_raw && step_raw <= bound_raw);
}
