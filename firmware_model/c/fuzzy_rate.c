/* The fuzzy-rate controller: see fuzzy_rate.h and firmware_model/fuzzy_rate.py. */
#include "fuzzy_rate.h"

#include <stddef.h>

#include "ecu_generated.h"
#include "fixed_math.h"

#define RATE_SHIFT_MAX 4u
#define BAND_MAX_N 4096u
#define KI_SHIFT_MAX 12u
#define ACC_FRAC_MAX 16u
#define STALL_MAX_N 4096u

int fuzzy_rate_design_check(const fuzzy_rate_design_t *d)
{
    if (d == NULL || d->rate_shift > RATE_SHIFT_MAX || d->band_n > BAND_MAX_N
        || d->ki_shift > KI_SHIFT_MAX || d->acc_frac > ACC_FRAC_MAX || d->stall_n > STALL_MAX_N) {
        return -1;
    }
    if (((int64_t)ECU_GEN_SUPPLY_LIMIT_RAW << d->acc_frac) >= ((int64_t)1 << 31)
        || ((int64_t)d->band_n << d->ki_shift) >= ((int64_t)1 << 31)) {
        return -1;
    }
    return 0;
}

void fuzzy_rate_reset(fuzzy_rate_state_t *s)
{
    s->integ_acc = 0;
    s->prev_force_raw = 0;
    s->have_prev = 0u;
}

int32_t fuzzy_rate_step(const fuzzy_rate_design_t *d, const fuzzy_table_t *t, fuzzy_rate_state_t *s,
                        int32_t force_error_raw, int32_t request_raw)
{
    const int32_t u_max = ECU_GEN_SUPPLY_LIMIT_RAW;
    const int32_t acc_max = (int32_t)((uint32_t)ECU_GEN_SUPPLY_LIMIT_RAW << d->acc_frac);
    const int32_t band = (int32_t)d->band_n;
    int32_t e = fixed_saturate(force_error_raw, -ECU_GEN_FUZZY_RATE_ERROR_LIMIT_RAW,
                               ECU_GEN_FUZZY_RATE_ERROR_LIMIT_RAW);
    const int32_t force_raw = request_raw - e;  /* the measured force the error implies, 1 N */
    int32_t prev = (s->have_prev != 0u) ? s->prev_force_raw : force_raw;
    int32_t map_raw;
    int32_t u;
    const int32_t moved = force_raw - prev;
    const int stalled = s->have_prev != 0u && request_raw != 0
                        && moved >= -(int32_t)d->stall_n && moved <= (int32_t)d->stall_n;
    s->prev_force_raw = force_raw;
    s->have_prev = 1u;
    if (request_raw == 0) {
        s->integ_acc = 0;
    }
    map_raw = fuzzy_step(t, e - (force_raw - prev) * (int32_t)(1u << d->rate_shift));
    if ((e >= -band && e <= band) || stalled) {
        u = map_raw + fixed_round_shift(s->integ_acc, d->acc_frac);
        if ((u > -u_max && u < u_max) || (u < 0 && e > 0) || (e < 0 && u > 0)) {  /* clamping */
            s->integ_acc = fixed_saturate(s->integ_acc + fixed_saturate(e, -band, band)
                                          * (int32_t)(1u << d->ki_shift), -acc_max, acc_max);
        }
    }
    u = map_raw + fixed_round_shift(s->integ_acc, d->acc_frac);
    return fixed_saturate(u, -u_max, u_max);
}
