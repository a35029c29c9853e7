/* The integer fuzzy table controller: table lookup and linear interpolation.
 *
 * C twin of FixedFuzzyController.step (firmware_model/fuzzy_fixed.py, the quantities
 * and their formats are declared there) and of fuzzy_step in
 * firmware_model/tables/fuzzy_table.h, generalised to a table given at run time.
 * Input: clamp-force error raw (int32, 1 N), saturated to [input_min_raw, input_max_raw].
 * Output: motor voltage raw (0.01 V) in [output_min_raw, output_max_raw] (int16 range).
 * Rounding half away from zero; overflow saturates.
 */
#ifndef EMB_FUZZY_FIXED_H
#define EMB_FUZZY_FIXED_H

#include <stdint.h>

/* FuzzyTable (firmware_model/fuzzy_tables.py); every field raw. */
typedef struct {
    int32_t input_min_raw;        /* force error, 1 N */
    int32_t input_max_raw;        /* force error, 1 N */
    int32_t origin_raw;           /* input of entry 0 (0 when fold_odd), 1 N */
    uint8_t fold_odd;             /* 1: odd-symmetric table over [0, input_max_raw] */
    int32_t split_raw;            /* end of the fine region (offset from origin), 1 N; 0 or 2^k */
    uint8_t fine_log2;            /* fine breakpoint spacing 2^fine_log2 N, 0..12 */
    uint8_t spacing_log2;         /* coarse breakpoint spacing 2^spacing_log2 N, 0..12 */
    uint8_t frac_bits;            /* entries are voltage raw * 2^frac_bits, 0..12 */
    int32_t output_min_raw;       /* voltage, 0.01 V */
    int32_t output_max_raw;       /* voltage, 0.01 V */
    const int32_t *values;        /* entries, voltage raw (0.01 V) * 2^frac_bits */
    uint16_t n_values;
} fuzzy_table_t;

/* 0 when the table is usable by fuzzy_step (the checks of fuzzy_tables._check_table:
 * widths, region layout, entry count, int16 output, int32 accumulator), else -1. */
int fuzzy_table_check(const fuzzy_table_t *t);

/* One controller step: force error raw (1 N) -> voltage raw (0.01 V). t must pass
 * fuzzy_table_check. */
int32_t fuzzy_step(const fuzzy_table_t *t, int32_t force_error_raw);

#endif /* EMB_FUZZY_FIXED_H */
