/* The recovery run and the retry latch: see fault_recovery.h. */
#include "fault_recovery.h"

#include "ecu_generated.h"

void fault_recovery_init(fault_recovery_t *r)
{
    uint8_t i;
    r->cycles = 0u;
    r->motor_frames = 0u;
    r->latched = 0u;
    r->n_entries = 0u;
    for (i = 0u; i < FAULT_RETRY_LIMIT_MAX; ++i) {
        r->entry_cycles[i] = 0u;
    }
}

void fault_recovery_restart(fault_recovery_t *r)
{
    r->cycles = 0u;
    r->motor_frames = 0u;
}

void fault_recovery_enter(fault_recovery_t *r, uint64_t cycle, uint32_t retry_limit,
                          uint32_t retry_window_cycles)
{
    fault_recovery_restart(r);
    if (r->n_entries >= retry_limit) {  /* keep the newest retry_limit entries */
        uint8_t i;
        for (i = 1u; i < r->n_entries; ++i) {
            r->entry_cycles[i - 1u] = r->entry_cycles[i];
        }
        r->n_entries--;
    }
    r->entry_cycles[r->n_entries] = cycle;
    r->n_entries++;
    if (r->n_entries == retry_limit && cycle - r->entry_cycles[0] < (uint64_t)retry_window_cycles) {
        r->latched = 1u;
    }
}

void fault_recovery_update(fault_recovery_t *r, int8_t evidence, uint8_t motor_ok_frame)
{
    if (evidence > 0) {
        if (r->cycles < ECU_GEN_FRAME_CAP) {
            r->cycles++;
        }
        if (motor_ok_frame != 0u && r->motor_frames < ECU_GEN_FRAME_CAP) {
            r->motor_frames++;
        }
    } else if (evidence < 0) {
        fault_recovery_restart(r);
    }
}

uint8_t fault_recovery_complete(const fault_recovery_t *r, uint32_t recovery_frames,
                                uint32_t recovery_motor_frames)
{
    return (uint8_t)(r->latched == 0u && r->cycles >= recovery_frames
                     && r->motor_frames >= recovery_motor_frames);
}
