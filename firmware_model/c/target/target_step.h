/* The harness's call sites of the code it measures.
 *
 * Each wrapper makes exactly one call (a bl) and does work after it, so the call is
 * never a tail call: the instruction after the bl is the return address, executed
 * once per call. hil.firmware.qemu counts the instructions QEMU executes between the
 * bl and that return address: the instructions of the call, callees included.
 */
#ifndef TARGET_STEP_H
#define TARGET_STEP_H

#include <stddef.h>
#include <stdint.h>

#include "ecu.h"

/* Calls of ecu_step so far (counted after the call). */
extern volatile uint32_t target_step_calls;
/* The stack pointer at the last bl of target_ecu_step. */
extern volatile uint32_t target_step_sp_at_call;

void target_ecu_step(ecu_state_t *s, const can_frame_t *rx, size_t n_rx, can_frame_t *tx,
                     size_t *n_tx);

#endif
