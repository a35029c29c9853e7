/* Integer helpers: see fixed_math.h and firmware_model/fixedpoint.py. */
#include "fixed_math.h"

int32_t fixed_round_shift(int32_t value, uint8_t shift)
{
    int32_t half;
    if (shift == 0u) {
        return value;
    }
    half = (int32_t)(1u << (shift - 1u));
    if (value >= 0) {
        return (value + half) >> shift;
    }
    return -((-value + half) >> shift);  /* -value > 0: a shift of a magnitude */
}

int32_t fixed_saturate(int32_t value, int32_t lo, int32_t hi)
{
    if (value < lo) {
        return lo;
    }
    if (value > hi) {
        return hi;
    }
    return value;
}
