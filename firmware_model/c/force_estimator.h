/* The clamp force estimated from the spindle position, re-learned on every application.
 *
 * C twin of ForceEstimator (firmware_model/force_estimator.py: the law, the reasons, the
 * accuracy and the table of quantities). Integers only; rounding half away from zero;
 * overflow saturates. The slope is Q15.16 N per 0.1 um (1..2^26); products and the
 * slope division are 64-bit (|slope * dx| < 2^43, (dF << 16) < 2^32).
 */
#ifndef EMB_FORCE_ESTIMATOR_H
#define EMB_FORCE_ESTIMATOR_H

#include <stdint.h>

#include "stiffness.h"

typedef struct {
    uint8_t have_anchor;          /* a healthy sample anchors the estimate */
    int32_t anchor_pos_raw;       /* its spindle position, 0.1 um */
    int32_t anchor_force_raw;     /* its force, 1 N */
    uint8_t slope_learned;        /* 0: slope_q is the table's at the anchor */
    int32_t slope_q;              /* N per 0.1 um, Q15.16 */
    int32_t learn_pos_raw;        /* the sample the next slope is measured from */
    int32_t learn_force_raw;
    uint32_t refused_run;         /* samples in a row not learned (disagreeing with the estimate) */
} force_estimator_t;

/* The calibration (EcuConfig's estimator_* fields). */
typedef struct {
    uint32_t contact_min_n;
    uint32_t learn_min_delta_n;
    uint32_t slope_filter_log2;
    uint32_t consistency_n;
    uint32_t resync_samples;
} force_estimator_config_t;

/* ForceEstimator.start_application: forget the anchor and the learned slope. */
void force_estimator_start(force_estimator_t *e);

/* ForceEstimator.learn: a healthy sample (the accepted force with its spindle position). */
void force_estimator_learn(force_estimator_t *e, const stiffness_table_t *t,
                           const force_estimator_config_t *c, int32_t spindle_raw, int32_t force_raw);

/* ForceEstimator.estimate_raw: the clamp force at spindle_raw, 0..50000 N. */
int32_t force_estimator_estimate(const force_estimator_t *e, const stiffness_table_t *t, int32_t spindle_raw);

/* table_slope_q: the table's slope in the segment of spindle_raw, Q16, 1..2^26. */
int32_t force_estimator_table_slope_q(const stiffness_table_t *t, int32_t spindle_raw);

#endif /* EMB_FORCE_ESTIMATOR_H */
