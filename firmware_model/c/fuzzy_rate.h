/* The paper's fuzzy table at a predicted error plus a band-limited integral.
 *
 * C twin of FixedFuzzyRateController (firmware_model/fuzzy_rate.py, its module
 * docstring has the law, the reasons and the table of quantities). One step:
 *
 *     e = force_error_raw saturated to +-ECU_GEN_FUZZY_RATE_ERROR_LIMIT_RAW (65535 N)
 *     f = request_raw - e (the measured force)
 *     prev = prev_force_raw if have_prev else f
 *     stalled = have_prev and request_raw != 0 and |f - prev| <= stall_n
 *     prev_force_raw = f, have_prev = 1
 *     integ_acc = 0 while request_raw == 0
 *     map = fuzzy_step(table, e - (f - prev) * 2^rate_shift)
 *     if |e| <= band_n or stalled:
 *         u = map + round_shift(integ_acc, acc_frac)
 *         unless |u| >= SUPPLY_LIMIT_RAW with e of u's sign (clamping anti-windup):
 *             integ_acc = saturate(integ_acc + saturate(e, +-band_n) * 2^ki_shift,
 *                                  +-(SUPPLY_LIMIT_RAW << acc_frac))
 *     voltage_raw = saturate(map + round_shift(integ_acc, acc_frac), +-SUPPLY_LIMIT_RAW)
 *
 * Quantities (rounding half away from zero: fixed_round_shift; overflow saturates):
 *   force_error_raw  Q31.0, 1 N, saturated to +-65535
 *   force_raw        Q31.0, 1 N, request (0..65535) - e: -65535..131070
 *   prev_force_raw   Q31.0, 1 N, as force_raw (state)
 *   predicted_error  Q31.0, 1 N, |e| + 196605 * 2^rate_shift < 2^23 (rate_shift <= 4),
 *                    then saturated to the table's universe by fuzzy_step
 *   map_voltage_raw  Q15.0, 0.01 V, the table's output range (int16)
 *   integ_acc        Q(31-A).A with A = acc_frac, LSB 0.01 V / 2^A, saturated to
 *                    +-(SUPPLY_LIMIT_RAW << A) <= 2000 << 16 < 2^27; the increment
 *                    |sat(e, band_n)| * 2^ki_shift <= 4096 << 12 = 2^24: the sum is
 *                    exact in int32
 *   voltage_raw      Q15.0, 0.01 V, saturated to +-ECU_GEN_SUPPLY_LIMIT_RAW (+-20 V)
 */
#ifndef EMB_FUZZY_RATE_H
#define EMB_FUZZY_RATE_H

#include <stdint.h>

#include "fuzzy_fixed.h"

/* RateBandDesign */
typedef struct {
    uint8_t rate_shift;           /* prediction horizon 2^rate_shift cycles, 0..4 */
    uint16_t band_n;              /* the integral acts for |e| <= band_n (1 N), 0..4096 */
    uint8_t ki_shift;             /* integ_acc increment e * 2^ki_shift, 0..12 */
    uint8_t acc_frac;             /* integ_acc's fraction bits A, 0..16 */
    uint16_t stall_n;             /* and while a requested force moves <= stall_n (1 N), 0..4096 */
} fuzzy_rate_design_t;

typedef struct {
    int32_t integ_acc;            /* integral, 0.01 V / 2^acc_frac (see above) */
    int32_t prev_force_raw;       /* the previous cycle's measured force (request - e), 1 N */
    uint8_t have_prev;            /* 0 after reset: the first cycle has no change of force */
} fuzzy_rate_state_t;

/* 0 when the design passes RateBandDesign's checks (ranges above, no int32 overflow),
 * else -1. */
int fuzzy_rate_design_check(const fuzzy_rate_design_t *d);

/* FixedFuzzyRateController.reset: integral 0, no previous force. */
void fuzzy_rate_reset(fuzzy_rate_state_t *s);

/* One step: force error raw (1 N), request raw (1 N) -> voltage raw (0.01 V). d must pass
 * fuzzy_rate_design_check and t fuzzy_table_check. */
int32_t fuzzy_rate_step(const fuzzy_rate_design_t *d, const fuzzy_table_t *t, fuzzy_rate_state_t *s,
                        int32_t force_error_raw, int32_t request_raw);

#endif /* EMB_FUZZY_RATE_H */
