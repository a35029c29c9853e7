/* Integer helpers of the controllers, with the semantics of firmware_model/fixedpoint.py.
 *
 * Python's >> on a negative int is floor division; C99 leaves >> of a negative signed
 * value implementation-defined. fixed_round_shift therefore shifts magnitudes only
 * (non-negative operands), as round_shift splits the sign off.
 */
#ifndef EMB_FIXED_MATH_H
#define EMB_FIXED_MATH_H

#include <stdint.h>

/* value / 2^shift rounded half away from zero (fixedpoint.round_shift), shift 0..30.
 * Odd-symmetric: fixed_round_shift(-x, s) == -fixed_round_shift(x, s). The caller keeps
 * |value| + 2^(shift-1) <= INT32_MAX (value > INT32_MIN). */
int32_t fixed_round_shift(int32_t value, uint8_t shift);

/* value clamped to [lo, hi] (fixedpoint.saturate), lo <= hi. */
int32_t fixed_saturate(int32_t value, int32_t lo, int32_t hi);

#endif /* EMB_FIXED_MATH_H */
