/* The stiffness curve lookup: see stiffness.h and firmware_model/stiffness_table.py. */
#include "stiffness.h"

#include <stddef.h>

#include "ecu_generated.h"

#define SPACING_LOG2_MIN 1u
#define SPACING_LOG2_MAX 10u
#define SPINDLE_RAW_MIN (-30000)
#define SPINDLE_RAW_MAX 30000

static int32_t end_raw(const stiffness_table_t *t)
{
    return t->origin_raw + (int32_t)((uint32_t)(t->n_values - 1u) << t->spacing_log2);
}

int stiffness_table_check(const stiffness_table_t *t)
{
    uint16_t i;
    if (t == NULL || t->values == NULL || t->n_values < 2u) {
        return -1;
    }
    if (t->spacing_log2 < SPACING_LOG2_MIN || t->spacing_log2 > SPACING_LOG2_MAX) {
        return -1;
    }
    if (t->origin_raw < SPINDLE_RAW_MIN || t->origin_raw > SPINDLE_RAW_MAX
        || end_raw(t) > SPINDLE_RAW_MAX) {
        return -1;
    }
    for (i = 0u; i < t->n_values; ++i) {
        if (t->values[i] < ECU_GEN_CLAMP_FORCE_VALID_MIN_RAW || t->values[i] > ECU_GEN_CLAMP_FORCE_VALID_MAX_RAW) {
            return -1;
        }
        if (i > 0u && t->values[i] < t->values[i - 1u]) {
            return -1;
        }
    }
    return 0;
}

int32_t stiffness_force_raw(const stiffness_table_t *t, int32_t spindle_raw)
{
    int32_t offset;
    int32_t index;
    int32_t frac;
    int32_t lo;
    uint8_t s = t->spacing_log2;
    if (spindle_raw <= t->origin_raw) {
        return t->values[0];
    }
    if (spindle_raw >= end_raw(t)) {
        return t->values[t->n_values - 1u];
    }
    offset = spindle_raw - t->origin_raw;
    index = offset >> s;
    frac = offset & (int32_t)((1u << s) - 1u);
    lo = t->values[index];
    /* entries do not decrease: the product is >= 0, < 50000 * 2^10 */
    return lo + (((t->values[index + 1] - lo) * frac + (int32_t)(1u << (s - 1u))) >> s);
}
