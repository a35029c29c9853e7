/* The clamp-force estimator: see force_estimator.h and firmware_model/force_estimator.py. */
#include "force_estimator.h"

#define SLOPE_FRAC 16
#define SLOPE_Q_MAX ((int64_t)1 << 26)
#define FORCE_MAX_RAW 50000

static int64_t sat64(int64_t v, int64_t lo, int64_t hi)
{
    return (v < lo) ? lo : ((v > hi) ? hi : v);
}

/* value / 2^shift rounded half away from zero (_shift_round); shifts of non-negative
 * values only (no 64-bit division: none on the target's hardware) */
static int64_t shift_round(int64_t value, uint32_t shift)
{
    uint64_t magnitude;
    if (shift == 0u) {
        return value;
    }
    magnitude = (uint64_t)((value < 0) ? -value : value) + ((uint64_t)1 << (shift - 1u));
    magnitude >>= shift;
    return (value < 0) ? -(int64_t)magnitude : (int64_t)magnitude;
}

/* (num << SLOPE_FRAC) / den rounded half away from zero (_div_round of the slope):
 * |num| <= 50000, so |num| << 16 < 2^32 and the division is 32-bit unsigned; 0 for
 * den == 0 (the caller never divides by 0: it checks the positions differ) */
static int64_t slope_div_round(int32_t num, int32_t den)
{
    uint32_t a = (uint32_t)((num < 0) ? -num : num) << SLOPE_FRAC;
    uint32_t b = (uint32_t)((den < 0) ? -den : den);
    uint32_t q;
    uint32_t r;
    if (b == 0u) {
        return 0;
    }
    q = a / b;
    r = a - q * b;
    if (r >= b - r) {  /* 2 r >= b without overflow */
        q++;
    }
    return ((num >= 0) == (den > 0)) ? (int64_t)q : -(int64_t)q;
}

/* floor((x - origin) / 2^s) * 2^s + origin: the segment start of x */
static int32_t segment_start(const stiffness_table_t *t, int32_t spindle_raw)
{
    int64_t d = (int64_t)spindle_raw - t->origin_raw;
    int64_t step = (int64_t)1 << t->spacing_log2;
    int64_t k = (d >= 0) ? (int64_t)((uint64_t)d >> t->spacing_log2)
                         : -(int64_t)((uint64_t)(-d + step - 1) >> t->spacing_log2);
    return (int32_t)(t->origin_raw + k * step);
}

int32_t force_estimator_table_slope_q(const stiffness_table_t *t, int32_t spindle_raw)
{
    int32_t below = segment_start(t, spindle_raw);
    int64_t rise = (int64_t)stiffness_force_raw(t, below + (int32_t)(1u << t->spacing_log2))
                   - stiffness_force_raw(t, below);
    if (rise < 0) {  /* the table is monotone (stiffness_table_check): never */
        rise = 0;
    }
    return (int32_t)sat64((int64_t)(((uint64_t)rise << SLOPE_FRAC) >> t->spacing_log2), 1, SLOPE_Q_MAX);
}

void force_estimator_start(force_estimator_t *e)
{
    e->have_anchor = 0u;
    e->anchor_pos_raw = 0;
    e->anchor_force_raw = 0;
    e->slope_learned = 0u;
    e->slope_q = 0;
    e->learn_pos_raw = 0;
    e->learn_force_raw = 0;
    e->refused_run = 0u;
}

void force_estimator_learn(force_estimator_t *e, const stiffness_table_t *t,
                           const force_estimator_config_t *c, int32_t spindle_raw, int32_t force_raw)
{
    int32_t delta_n;
    if (force_raw < (int32_t)c->contact_min_n) {
        return;
    }
    if (e->slope_learned != 0u && e->refused_run < c->resync_samples) {
        int32_t off_n = force_raw - force_estimator_estimate(e, t, spindle_raw);
        if (off_n > (int32_t)c->consistency_n || -off_n > (int32_t)c->consistency_n) {
            e->refused_run++;  /* force and spindle disagree: not learned */
            return;
        }
    }
    e->refused_run = 0u;
    delta_n = force_raw - e->learn_force_raw;
    if (e->have_anchor == 0u) {
        e->learn_pos_raw = spindle_raw;
        e->learn_force_raw = force_raw;
    } else if ((delta_n >= (int32_t)c->learn_min_delta_n || -delta_n >= (int32_t)c->learn_min_delta_n)
               && spindle_raw != e->learn_pos_raw) {
        int64_t slope = slope_div_round(delta_n, spindle_raw - e->learn_pos_raw);
        if (slope > 0) {  /* a force that rose as the spindle went back: no slope */
            slope = (slope > SLOPE_Q_MAX) ? SLOPE_Q_MAX : slope;
            if (e->slope_learned != 0u) {
                slope = e->slope_q + shift_round(slope - e->slope_q, c->slope_filter_log2);
            }
            e->slope_q = (int32_t)sat64(slope, 1, SLOPE_Q_MAX);
            e->slope_learned = 1u;
        }
        e->learn_pos_raw = spindle_raw;
        e->learn_force_raw = force_raw;
    }
    e->have_anchor = 1u;
    e->anchor_pos_raw = spindle_raw;
    e->anchor_force_raw = force_raw;
    if (e->slope_learned == 0u) {
        e->slope_q = force_estimator_table_slope_q(t, spindle_raw);
    }
}

int32_t force_estimator_estimate(const force_estimator_t *e, const stiffness_table_t *t, int32_t spindle_raw)
{
    int64_t delta;
    if (e->have_anchor == 0u) {
        return (int32_t)sat64(stiffness_force_raw(t, spindle_raw), 0, FORCE_MAX_RAW);
    }
    delta = shift_round((int64_t)e->slope_q * ((int64_t)spindle_raw - e->anchor_pos_raw), SLOPE_FRAC);
    return (int32_t)sat64((int64_t)e->anchor_force_raw + delta, 0, FORCE_MAX_RAW);
}
