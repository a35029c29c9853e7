/* Clamp-force gradient check (C twin of firmware_model/plausibility.py).
 *
 * A sample elapsed_cycles task cycles (1 ms) after the last accepted one is plausible
 * iff |sample_raw - reference_raw| <= max_step_n_per_cycle * min(elapsed_cycles, cap),
 * cap = 50000 / max_step_n_per_cycle + 1 (beyond it every value in range passes).
 */
#ifndef EMB_PLAUSIBILITY_H
#define EMB_PLAUSIBILITY_H

#include <stdint.h>

/* reference_raw, sample_raw: clamp force raw 0..50000 (1 N); elapsed_cycles >= 1;
 * max_step_n_per_cycle 1..50000 (N per cycle). 1 when plausible, else 0. */
uint8_t force_gradient_plausible(int32_t reference_raw, int32_t sample_raw, uint32_t elapsed_cycles,
                                 uint32_t max_step_n_per_cycle);

#endif /* EMB_PLAUSIBILITY_H */
