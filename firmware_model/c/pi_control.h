/* The PI clamp-force controller with clamping anti-windup (the integer law).
 *
 * C twin of FixedPiController (firmware_model/pi_control.py, its module docstring has
 * the law and the table of quantities). One step per task cycle:
 *
 *     e = force_error_raw saturated to +-ECU_GEN_PI_ERROR_LIMIT_RAW (65535 N)
 *     integ_acc = 0 while request_raw == 0
 *     p = round_shift(e * kp_num, kp_shift)
 *     u = p + round_shift(integ_acc, acc_frac)
 *     unless |u| >= SUPPLY_LIMIT_RAW with e of u's sign (clamping):
 *         integ_acc = saturate(integ_acc + e * ki_num, +-(SUPPLY_LIMIT_RAW << acc_frac))
 *     voltage_raw = saturate(p + round_shift(integ_acc, acc_frac), +-SUPPLY_LIMIT_RAW)
 *
 * Quantities (rounding half away from zero: fixed_round_shift; overflow saturates):
 *   force_error_raw  Q31.0, 1 N, saturated to +-65535
 *   request_raw      UQ16.0, 1 N, 0..65535 (only compared with 0)
 *   p_term           Q31.0, 0.01 V, |e * kp_num| <= 65535 * 1023 < 2^26, then rounded >> kp_shift
 *   integ_acc        Q(31-A).A with A = acc_frac, LSB 0.01 V / 2^A, saturated to
 *                    +-(SUPPLY_LIMIT_RAW << A) <= 2000 << 16 < 2^27; the sum before the
 *                    saturation is < 2^27 + 2^26: exact in int32
 *   voltage_raw      Q15.0, 0.01 V, saturated to +-ECU_GEN_SUPPLY_LIMIT_RAW (+-20 V)
 */
#ifndef EMB_PI_CONTROL_H
#define EMB_PI_CONTROL_H

#include <stdint.h>

/* PiGains: Kp = kp_num / 2^kp_shift raw (0.01 V) per N, Ki T = ki_num / 2^acc_frac raw
 * per N and cycle. */
typedef struct {
    uint16_t kp_num;              /* 0..1023 */
    uint8_t kp_shift;             /* 0..16 */
    uint16_t ki_num;              /* 0..1023 */
    uint8_t acc_frac;             /* 0..16: integ_acc's fraction bits A */
} pi_gains_t;

typedef struct {
    int32_t integ_acc;            /* integral, 0.01 V / 2^acc_frac (see above) */
} pi_state_t;

/* 0 when the gains pass PiGains' checks (ranges above, no int32 overflow), else -1. */
int pi_gains_check(const pi_gains_t *g);

/* FixedPiController.reset: the integral to 0. */
void pi_reset(pi_state_t *s);

/* One step: force error raw (1 N), request raw (1 N) -> voltage raw (0.01 V). g must
 * pass pi_gains_check. */
int32_t pi_step(const pi_gains_t *g, pi_state_t *s, int32_t force_error_raw, int32_t request_raw);

#endif /* EMB_PI_CONTROL_H */
