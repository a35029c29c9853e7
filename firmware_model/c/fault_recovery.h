/* The way out of FAULT: the recovery run and the retry latch (C twin of
 * firmware_model/fault_recovery.py; one update per task cycle spent in FAULT). */
#ifndef EMB_FAULT_RECOVERY_H
#define EMB_FAULT_RECOVERY_H

#include <stdint.h>

#define FAULT_RETRY_LIMIT_MAX 10u   /* EcuConfig.fault_retry_limit upper bound */

typedef struct {
    uint32_t cycles;              /* healthy cycles in the run, saturating at 1 000 000 */
    uint32_t motor_frames;        /* valid, healthy MotorState frames in it, same cap */
    uint8_t latched;              /* FAULT entered fault_retry_limit times within the window */
    uint8_t n_entries;            /* FAULT entries held, 0..fault_retry_limit */
    uint64_t entry_cycles[FAULT_RETRY_LIMIT_MAX];  /* task cycles of the last entries, oldest first */
} fault_recovery_t;

void fault_recovery_init(fault_recovery_t *r);
/* FAULT entered from a running state in task cycle cycle: a fresh run; the entry counts
 * toward the latch (retry_limit 2..10 entries within retry_window_cycles). */
void fault_recovery_enter(fault_recovery_t *r, uint64_t cycle, uint32_t retry_limit,
                          uint32_t retry_window_cycles);
/* Evidence against the inputs: the run restarts from 0. */
void fault_recovery_restart(fault_recovery_t *r);
/* One cycle in FAULT: evidence +1 counts, -1 restarts, 0 neither; motor_ok_frame 0/1. */
void fault_recovery_update(fault_recovery_t *r, int8_t evidence, uint8_t motor_ok_frame);
/* 1 when the run is complete (recovery_frames cycles, recovery_motor_frames frames) and
 * the FAULT is not latched. */
uint8_t fault_recovery_complete(const fault_recovery_t *r, uint32_t recovery_frames,
                                uint32_t recovery_motor_frames);

#endif /* EMB_FAULT_RECOVERY_H */
