/* The brake's stiffness curve: spindle position raw (0.1 um) -> clamp force raw (1 N).
 *
 * C twin of StiffnessTable.force_raw (firmware_model/stiffness_table.py): entry 0 below
 * the origin, the last entry beyond the last breakpoint, linear interpolation with
 * round-half-up in between: v[i] + (((v[i+1] - v[i]) * f + 2^(s-1)) >> s).
 */
#ifndef EMB_STIFFNESS_H
#define EMB_STIFFNESS_H

#include <stdint.h>

typedef struct {
    int32_t origin_raw;           /* position of entry 0, 0.1 um */
    uint8_t spacing_log2;         /* breakpoints every 2^spacing_log2 raw, 1..10 */
    const int32_t *values;        /* clamp force raw (1 N) at the breakpoints, 0..50000 */
    uint16_t n_values;            /* >= 2 */
} stiffness_table_t;

/* 0 when the table passes the checks of stiffness_table.check_table (spacing 1..10,
 * >= 2 entries, breakpoints inside +-30000 raw, entries in 0..50000 N, not decreasing),
 * else -1. */
int stiffness_table_check(const stiffness_table_t *t);

/* Force (1 N) the curve gives at spindle_raw (0.1 um); t must pass stiffness_table_check. */
int32_t stiffness_force_raw(const stiffness_table_t *t, int32_t spindle_raw);

#endif /* EMB_STIFFNESS_H */
