/* Call sites of the measured code: see target_step.h. */
#include "target_step.h"

volatile uint32_t target_step_calls;
volatile uint32_t target_step_sp_at_call;

void target_ecu_step(ecu_state_t *s, const can_frame_t *rx, size_t n_rx, can_frame_t *tx,
                     size_t *n_tx)
{
    uint32_t sp;
    __asm__ volatile("mov %0, sp" : "=r"(sp));
    target_step_sp_at_call = sp;
    ecu_step(s, rx, n_rx, tx, n_tx);
    target_step_calls++;
}
