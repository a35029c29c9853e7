/* The PI controller: see pi_control.h and firmware_model/pi_control.py. */
#include "pi_control.h"

#include <stddef.h>

#include "ecu_generated.h"
#include "fixed_math.h"

#define PI_NUM_MAX 1023u
#define PI_SHIFT_MAX 16u

int pi_gains_check(const pi_gains_t *g)
{
    uint32_t num_max;
    if (g == NULL || g->kp_num > PI_NUM_MAX || g->ki_num > PI_NUM_MAX || g->kp_shift > PI_SHIFT_MAX
        || g->acc_frac > PI_SHIFT_MAX) {
        return -1;
    }
    num_max = (g->kp_num > g->ki_num) ? g->kp_num : g->ki_num;
    if ((int64_t)ECU_GEN_PI_ERROR_LIMIT_RAW * (int64_t)num_max >= ((int64_t)1 << 31)
        || ((int64_t)ECU_GEN_SUPPLY_LIMIT_RAW << g->acc_frac) >= ((int64_t)1 << 31)) {
        return -1;
    }
    return 0;
}

void pi_reset(pi_state_t *s)
{
    s->integ_acc = 0;
}

int32_t pi_step(const pi_gains_t *g, pi_state_t *s, int32_t force_error_raw, int32_t request_raw)
{
    const int32_t u_max = ECU_GEN_SUPPLY_LIMIT_RAW;
    const int32_t acc_max = (int32_t)((uint32_t)ECU_GEN_SUPPLY_LIMIT_RAW << g->acc_frac);
    int32_t e = fixed_saturate(force_error_raw, -ECU_GEN_PI_ERROR_LIMIT_RAW, ECU_GEN_PI_ERROR_LIMIT_RAW);
    int32_t p;
    int32_t u;
    if (request_raw == 0) {
        s->integ_acc = 0;
    }
    p = fixed_round_shift(e * (int32_t)g->kp_num, g->kp_shift);
    u = p + fixed_round_shift(s->integ_acc, g->acc_frac);
    if ((u > -u_max && u < u_max) || (u < 0 && e > 0) || (e < 0 && u > 0)) {  /* clamping anti-windup */
        s->integ_acc = fixed_saturate(s->integ_acc + e * (int32_t)g->ki_num, -acc_max, acc_max);
    }
    u = p + fixed_round_shift(s->integ_acc, g->acc_frac);
    return fixed_saturate(u, -u_max, u_max);
}
