/* The integer fuzzy controller: see fuzzy_fixed.h and firmware_model/fuzzy_fixed.py. */
#include "fuzzy_fixed.h"

#include <stddef.h>

#define LOG2_MAX 12u
#define INT16_LIMIT_MIN (-32768)
#define INT16_LIMIT_MAX 32767

int fuzzy_table_check(const fuzzy_table_t *t)
{
    int64_t span;
    int64_t expected;
    uint32_t bound;
    uint8_t s_max;
    uint16_t i;
    if (t == NULL || t->values == NULL || t->n_values < 2u) {
        return -1;
    }
    if (t->spacing_log2 > LOG2_MAX || t->fine_log2 > LOG2_MAX || t->frac_bits > LOG2_MAX) {
        return -1;
    }
    if (t->input_min_raw <= INT32_MIN || t->input_max_raw >= INT32_MAX
        || t->input_min_raw >= t->input_max_raw) {
        return -1;
    }
    span = (int64_t)t->input_max_raw - (int64_t)t->origin_raw;
    if (span <= 0 || t->split_raw < 0 || (int64_t)t->split_raw >= span) {
        return -1;
    }
    if (t->split_raw != 0
        && (((uint32_t)t->split_raw & ((uint32_t)t->split_raw - 1u)) != 0u
            || ((uint32_t)t->split_raw & ((1u << t->fine_log2) - 1u)) != 0u)) {
        return -1;
    }
    if (t->fold_odd > 1u || t->origin_raw != (t->fold_odd != 0u ? 0 : t->input_min_raw)) {
        return -1;
    }
    if (t->fold_odd != 0u && t->input_min_raw != -t->input_max_raw) {
        return -1;
    }
    expected = (int64_t)(t->split_raw >> t->fine_log2)
               + ((span - (int64_t)t->split_raw) >> t->spacing_log2) + 2;
    if (expected != (int64_t)t->n_values) {
        return -1;
    }
    if (t->output_min_raw < INT16_LIMIT_MIN || t->output_max_raw > INT16_LIMIT_MAX
        || t->output_min_raw >= t->output_max_raw) {
        return -1;
    }
    /* (y0 << s) + (y1 - y0) * r stays inside int32 when max|y| << (s + 1) <= INT32_MAX */
    s_max = (t->spacing_log2 > t->fine_log2) ? t->spacing_log2 : t->fine_log2;
    bound = (uint32_t)INT32_MAX >> (s_max + 1u);
    for (i = 0u; i < t->n_values; ++i) {
        int32_t v = t->values[i];
        uint32_t magnitude = (v < 0) ? (uint32_t)(-(v + 1)) + 1u : (uint32_t)v;
        if (magnitude > bound) {
            return -1;
        }
    }
    return 0;
}

int32_t fuzzy_step(const fuzzy_table_t *t, int32_t force_error_raw)
{
    int32_t e = force_error_raw;
    uint8_t negative = 0u;
    int32_t offset;
    int32_t index;
    int32_t frac;
    uint8_t shift;
    uint8_t out_shift;
    int32_t half;
    int32_t y0;
    int32_t acc;
    int32_t v;
    if (e < t->input_min_raw) {
        e = t->input_min_raw;
    } else if (e > t->input_max_raw) {
        e = t->input_max_raw;
    }
    if (t->fold_odd != 0u && e < 0) {
        e = -e;
        negative = 1u;
    }
    offset = e - t->origin_raw;
    if (offset < t->split_raw) {
        shift = t->fine_log2;
        index = offset >> shift;
    } else {
        offset -= t->split_raw;
        shift = t->spacing_log2;
        index = (t->split_raw >> t->fine_log2) + (offset >> shift);
    }
    frac = offset & (int32_t)((1u << shift) - 1u);
    out_shift = (uint8_t)(shift + t->frac_bits);
    half = (int32_t)((1u << out_shift) >> 1u);
    y0 = t->values[index];
    acc = y0 * (int32_t)(1u << shift) + (t->values[index + 1] - y0) * frac;
    if (acc >= 0) {
        v = (acc + half) >> out_shift;
    } else {
        v = -((half - acc) >> out_shift);
    }
    if (v < t->output_min_raw) {
        v = t->output_min_raw;
    } else if (v > t->output_max_raw) {
        v = t->output_max_raw;
    }
    return (negative != 0u) ? -v : v;
}
