/* The ECU task: see ecu.h and firmware_model/ecu.py (transition numbers as there). */
#include "ecu.h"

#include "ecu_generated.h"
#include "plausibility.h"

#define RX_CHANNEL_NONE 0xFFu
#define WATCHDOG_WINDOW_MAX 16u

#define E2E_CONFIG(NAME) \
    { ECU_GEN_##NAME##_DATA_IDS, ECU_GEN_##NAME##_DLC, ECU_GEN_E2E_MAX_DELTA_COUNTER_INIT, \
      ECU_GEN_E2E_MAX_NO_NEW_OR_REPEATED_DATA, ECU_GEN_E2E_SYNC_COUNTER_INIT }

static const com_rx_config_t RX_CONFIG[ECU_N_RX] = {
    { ECU_GEN_CORNER_CLAMP_FORCE_ID, ECU_GEN_CORNER_CLAMP_FORCE_PERIOD_CYCLES,
      E2E_CONFIG(CORNER_CLAMP_FORCE), ecu_io_clamp_force_in_range },
    { ECU_GEN_CORNER_MOTOR_STATE_ID, ECU_GEN_CORNER_MOTOR_STATE_PERIOD_CYCLES,
      E2E_CONFIG(CORNER_MOTOR_STATE), ecu_io_motor_state_in_range },
    { ECU_GEN_VCU_BRAKE_REQUEST_ID, ECU_GEN_VCU_BRAKE_REQUEST_PERIOD_CYCLES,
      E2E_CONFIG(VCU_BRAKE_REQUEST), ecu_io_brake_request_in_range },
};

static const e2e_p02_config_t TX_E2E[ECU_MAX_TX_FRAMES] = {
    E2E_CONFIG(ECU_VOLTAGE_CMD),
    E2E_CONFIG(ECU_STATUS),
};

/* count + 1, saturated at ECU_GEN_FRAME_CAP (ecu.py _count_up) */
static uint32_t count_up(uint32_t count)
{
    return (count < ECU_GEN_FRAME_CAP) ? count + 1u : ECU_GEN_FRAME_CAP;
}

static uint8_t rx_channel_of(uint32_t frame_id)
{
    uint8_t c;
    for (c = 0u; c < ECU_N_RX; ++c) {
        if (RX_CONFIG[c].frame_id == frame_id) {
            return c;
        }
    }
    return RX_CHANNEL_NONE;
}

int ecu_config_check(const ecu_config_t *c)
{
    /* every field is a positive integer (EcuConfig.__post_init__) */
    const uint32_t fields[] = {
        c->force_timeout_cycles, c->motor_state_timeout_cycles, c->request_timeout_cycles,
        c->fault_recovery_frames, c->fault_recovery_motor_frames, c->fault_retry_limit,
        c->fault_retry_window_cycles, c->request_recovery_frames, c->degraded_hold_cycles,
        c->degraded_release_n_per_cycle, c->status_period_cycles, c->rx_burst_frames,
        c->driver_watchdog_fault_frames, c->driver_watchdog_window_frames,
        c->force_gradient_max_n_per_cycle, c->stiffness_tolerance_n, c->stiffness_tolerance_rel_log2,
        c->stiffness_fault_checks, c->estimator_contact_min_n, c->estimator_learn_min_delta_n,
        c->estimator_slope_filter_log2, c->estimator_max_step_raw, c->estimator_motor_state_max_age_cycles,
        c->estimator_consistency_n, c->estimator_resync_samples,
    };
    size_t i;
    for (i = 0u; i < sizeof(fields) / sizeof(fields[0]); ++i) {
        if (fields[i] < 1u) {
            return ECU_ERR_CONFIG;
        }
    }
    /* the upper bounds of ecu_config.py _MAX */
    if (c->status_period_cycles > 1000u || c->rx_burst_frames > 8u
        || c->driver_watchdog_fault_frames > 10u || c->driver_watchdog_window_frames > WATCHDOG_WINDOW_MAX
        || c->fault_recovery_motor_frames > 10u || c->fault_retry_limit > FAULT_RETRY_LIMIT_MAX
        || c->fault_retry_window_cycles > 60000u || c->force_gradient_max_n_per_cycle > 50000u
        || c->stiffness_tolerance_n > 50000u || c->stiffness_tolerance_rel_log2 > 16u
        || c->stiffness_fault_checks > 10u || c->estimator_contact_min_n > 50000u
        || c->estimator_learn_min_delta_n > 20000u || c->estimator_slope_filter_log2 > 8u
        || c->estimator_max_step_raw > 60000u || c->estimator_motor_state_max_age_cycles > 1000u
        || c->estimator_consistency_n > 50000u || c->estimator_resync_samples > 100u) {
        return ECU_ERR_CONFIG;
    }
    if (c->fault_retry_limit < 2u || c->driver_watchdog_window_frames < c->driver_watchdog_fault_frames) {
        return ECU_ERR_CONFIG;
    }
    return ECU_OK;
}

int ecu_init(ecu_state_t *s, const ecu_params_t *p)
{
    const ecu_config_t *cfg;
    uint8_t c;
    if (s == NULL || p == NULL) {
        return ECU_ERR_NULL;
    }
    cfg = &p->config;
    if (ecu_config_check(cfg) != ECU_OK) {
        return ECU_ERR_CONFIG;
    }
    if (p->controller == ECU_CONTROLLER_PI) {
        if (pi_gains_check(&p->pi) != 0) {
            return ECU_ERR_CONTROLLER;
        }
    } else if (p->controller == ECU_CONTROLLER_FUZZY || p->controller == ECU_CONTROLLER_FUZZY_RATE) {
        if (p->controller == ECU_CONTROLLER_FUZZY_RATE && fuzzy_rate_design_check(&p->fuzzy_rate) != 0) {
            return ECU_ERR_CONTROLLER;
        }
        if (fuzzy_table_check(p->fuzzy) != 0) {
            return ECU_ERR_FUZZY;
        }
    } else {
        return ECU_ERR_CONTROLLER;
    }
    if (stiffness_table_check(p->stiffness) != 0) {
        return ECU_ERR_STIFFNESS;
    }
    s->params = p;
    com_rx_init(&s->rx[ECU_RX_CLAMP_FORCE], &RX_CONFIG[ECU_RX_CLAMP_FORCE], cfg->force_timeout_cycles,
                cfg->rx_burst_frames);
    com_rx_init(&s->rx[ECU_RX_MOTOR_STATE], &RX_CONFIG[ECU_RX_MOTOR_STATE], cfg->motor_state_timeout_cycles,
                cfg->rx_burst_frames);
    com_rx_init(&s->rx[ECU_RX_BRAKE_REQUEST], &RX_CONFIG[ECU_RX_BRAKE_REQUEST], cfg->request_timeout_cycles,
                cfg->rx_burst_frames);
    for (c = 0u; c < (uint8_t)ECU_MAX_TX_FRAMES; ++c) {
        com_tx_init(&s->tx[c]);
    }
    s->ignored_frames = 0u;
    s->cycle = 0u;
    s->status_phase_cycles = 0u;
    s->state = ECU_STATE_INIT;
    s->latched = 0u;
    s->force_raw = 0;
    s->force_valid_run = 0u;
    s->force_age_cycles = cfg->force_timeout_cycles;  /* starts timed out */
    s->force_reference = 0u;
    s->driver_status = ECU_DRIVER_INIT;
    s->watchdog_window = 0u;
    s->gradient_errors = 0u;
    s->fault_actuator_lost = 0u;
    s->recovery_evidence = 0;
    s->motor_ok_frame = 0u;
    s->force_sensor_failed = 0u;
    fault_recovery_init(&s->recovery);
    s->stiffness_fail_run = 0u;
    s->stiffness_errors = 0u;
    s->model_force_raw = 0;
    s->request_last_valid_raw = 0;
    s->request_in_use_raw = 0;
    s->request_qualified = 0u;
    s->request_valid_run = 0u;
    s->request_needed_run = 1u;
    s->degraded_cycles = 0u;
    s->voltage_raw = 0;
    s->drive_enable = 0u;
    s->saturation_count = 0u;
    pi_reset(&s->pi);
    fuzzy_rate_reset(&s->fuzzy_rate);
    force_estimator_start(&s->estimator);
    s->force_estimated = 0u;
    s->estimated_force_raw = 0;
    s->spindle_raw = 0;
    s->have_spindle = 0u;
    s->spindle_jump = 0u;
    return ECU_OK;
}

uint8_t ecu_force_timed_out(const ecu_state_t *s)
{
    return (uint8_t)(s->force_age_cycles >= s->params->config.force_timeout_cycles);
}

uint8_t ecu_driver_watchdog_reports(const ecu_state_t *s)
{
    uint8_t n = 0u;
    uint16_t w = s->watchdog_window;
    while (w != 0u) {
        n = (uint8_t)(n + (w & 1u));
        w = (uint16_t)(w >> 1u);
    }
    return n;
}

uint8_t ecu_actuator_lost(const ecu_state_t *s)
{
    return (uint8_t)(ecu_driver_watchdog_reports(s) >= s->params->config.driver_watchdog_fault_frames);
}

static uint8_t sensors_healthy(const ecu_state_t *s)
{
    return (uint8_t)(ecu_force_timed_out(s) == 0u && s->rx[ECU_RX_MOTOR_STATE].timed_out == 0u
                     && s->driver_status != ECU_DRIVER_FAULT);
}

static uint8_t invalid_frame(const com_rx_channel_t *ch)
{
    return (uint8_t)(ch->e2e_error != 0u || ch->range_error != 0u || ch->length_errors > 0u
                     || ch->rate_error != 0u);
}

/* Measured force (accepted this cycle) against the stiffness curve; 1 if it passed. */
static uint8_t check_stiffness(ecu_state_t *s, int32_t spindle_raw)
{
    const ecu_config_t *cfg = &s->params->config;
    int32_t model_raw = stiffness_force_raw(s->params->stiffness, spindle_raw);
    int32_t tolerance_raw = (int32_t)cfg->stiffness_tolerance_n + (model_raw >> cfg->stiffness_tolerance_rel_log2);
    int32_t diff_raw = s->force_raw - model_raw;
    s->model_force_raw = model_raw;
    if (diff_raw >= -tolerance_raw && diff_raw <= tolerance_raw) {
        s->stiffness_fail_run = 0u;
        return 1u;
    }
    s->stiffness_fail_run = count_up(s->stiffness_fail_run);
    s->stiffness_errors = count_up(s->stiffness_errors);
    s->latched |= ECU_LATCH_FORCE_PLAUSIBILITY;
    if (s->stiffness_fail_run >= cfg->stiffness_fault_checks) {
        s->force_sensor_failed = 1u;
    }
    return 0u;
}

static uint8_t update_force(ecu_state_t *s)
{
    const ecu_config_t *cfg = &s->params->config;
    const com_rx_channel_t *force = &s->rx[ECU_RX_CLAMP_FORCE];
    uint8_t accepted = 0u;
    if (force->has_values != 0u) {
        int32_t sample_raw = ecu_io_clamp_force_measured_raw(force->values_data);
        if (s->force_reference == 0u
            || force_gradient_plausible(s->force_raw, sample_raw, s->force_age_cycles + 1u,
                                        cfg->force_gradient_max_n_per_cycle) != 0u) {
            accepted = 1u;
            s->force_raw = sample_raw;
            s->force_reference = 1u;
        } else {
            s->gradient_errors = count_up(s->gradient_errors);
            s->latched |= ECU_LATCH_FORCE_PLAUSIBILITY;
        }
    }
    if (accepted != 0u) {
        s->force_age_cycles = 0u;
        s->force_valid_run = count_up(s->force_valid_run);
    } else {
        s->force_age_cycles = count_up(s->force_age_cycles);
        s->force_valid_run = 0u;
    }
    if (force->e2e_error != 0u || force->length_errors > 0u) {
        s->latched |= ECU_LATCH_FORCE_E2E;
    }
    if (force->rate_error != 0u) {
        s->latched |= ECU_LATCH_FORCE_RATE;
    }
    if (force->range_error != 0u) {
        s->latched |= ECU_LATCH_FORCE_RANGE;
    }
    return accepted;
}

static void update_motor(ecu_state_t *s, uint8_t accepted)
{
    const ecu_config_t *cfg = &s->params->config;
    const com_rx_channel_t *force = &s->rx[ECU_RX_CLAMP_FORCE];
    const com_rx_channel_t *motor = &s->rx[ECU_RX_MOTOR_STATE];
    uint8_t stiffness_ok = 1u;
    uint8_t rejected;
    if (motor->has_values != 0u) {
        uint8_t st = ecu_io_motor_state_driver_status(motor->values_data);
        /* drive commanded last cycle (drive_enable is still last cycle's) but not applied */
        uint8_t lost = (uint8_t)(s->drive_enable == 1u
                                 && (st == ECU_DRIVER_WATCHDOG || st == ECU_DRIVER_DISABLED
                                     || st == ECU_DRIVER_INIT));
        uint16_t mask = (uint16_t)((1u << cfg->driver_watchdog_window_frames) - 1u);
        s->driver_status = st;
        s->watchdog_window = (uint16_t)(((uint32_t)s->watchdog_window << 1u | lost) & mask);
    }
    if (invalid_frame(motor) != 0u) {
        s->latched |= ECU_LATCH_MOTOR_STATE_INVALID;
    }
    if (motor->has_values != 0u && accepted != 0u) {
        stiffness_ok = check_stiffness(s, ecu_io_motor_state_spindle_raw(motor->values_data));
    }
    s->spindle_jump = 0u;
    if (motor->has_values != 0u) {
        int32_t spindle_raw = ecu_io_motor_state_spindle_raw(motor->values_data);
        int32_t moved_raw = spindle_raw - s->spindle_raw;
        s->spindle_jump = (uint8_t)(s->have_spindle != 0u
                                    && (moved_raw > (int32_t)cfg->estimator_max_step_raw
                                        || -moved_raw > (int32_t)cfg->estimator_max_step_raw));
        s->spindle_raw = spindle_raw;
        s->have_spindle = 1u;
        if (s->force_estimated != 0u) {
            s->estimated_force_raw = force_estimator_estimate(&s->estimator, s->params->stiffness, spindle_raw);
        } else if (accepted != 0u && stiffness_ok != 0u && s->request_in_use_raw > 0
                   && s->force_sensor_failed == 0u) {
            const force_estimator_config_t ec = { cfg->estimator_contact_min_n, cfg->estimator_learn_min_delta_n,
                                                  cfg->estimator_slope_filter_log2, cfg->estimator_consistency_n,
                                                  cfg->estimator_resync_samples };
            force_estimator_learn(&s->estimator, s->params->stiffness, &ec, spindle_raw, s->force_raw);
        }
    }
    s->motor_ok_frame = (uint8_t)(motor->has_values != 0u && stiffness_ok != 0u
                                  && s->driver_status != ECU_DRIVER_FAULT
                                  && s->driver_status != ECU_DRIVER_WATCHDOG);
    rejected = (uint8_t)(invalid_frame(force) != 0u || (force->has_values != 0u && accepted == 0u));
    if (ecu_force_timed_out(s) != 0u || rejected != 0u || motor->timed_out != 0u || invalid_frame(motor) != 0u
        || (motor->has_values != 0u && s->motor_ok_frame == 0u)) {
        s->recovery_evidence = -1;
    } else {
        s->recovery_evidence = (accepted != 0u) ? 1 : 0;
    }
}

static void update_request(ecu_state_t *s)
{
    const com_rx_channel_t *req = &s->rx[ECU_RX_BRAKE_REQUEST];
    if (req->has_values != 0u) {
        s->request_last_valid_raw = ecu_io_brake_request_raw(req->values_data);
        s->request_valid_run = count_up(s->request_valid_run);
    } else if (invalid_frame(req) != 0u) {
        s->request_valid_run = 0u;
    }
    if (invalid_frame(req) != 0u) {
        s->latched |= ECU_LATCH_REQUEST_INVALID;
    }
    if (req->timed_out != 0u) {
        s->request_valid_run = 0u;
        if (s->request_qualified != 0u) {  /* lost after it was qualified: recovery run */
            s->request_qualified = 0u;
            s->request_needed_run = s->params->config.request_recovery_frames;
        }
    } else if (s->request_qualified == 0u && s->request_valid_run >= s->request_needed_run) {
        s->request_qualified = 1u;
    }
}

/* In FAULT: count this cycle into the recovery run; 1 once complete and healthy. */
static uint8_t recovered(ecu_state_t *s)
{
    const ecu_config_t *cfg = &s->params->config;
    fault_recovery_update(&s->recovery, s->recovery_evidence, s->motor_ok_frame);
    return (uint8_t)(fault_recovery_complete(&s->recovery, cfg->fault_recovery_frames,
                                             cfg->fault_recovery_motor_frames) != 0u
                     && s->force_sensor_failed == 0u && ecu_actuator_lost(s) == 0u
                     && sensors_healthy(s) != 0u);
}

/* what estimated braking needs besides the force (EcuTask.actuator_trusted) */
static uint8_t actuator_trusted(const ecu_state_t *s)
{
    return (uint8_t)(s->rx[ECU_RX_MOTOR_STATE].cycles_since_valid
                         <= s->params->config.estimator_motor_state_max_age_cycles
                     && s->driver_status != ECU_DRIVER_FAULT && ecu_actuator_lost(s) == 0u
                     && s->spindle_jump == 0u);
}

/* the force lost or failed while braking on a trusted actuator with an anchor
 * (EcuTask._can_estimate) */
static uint8_t can_estimate(const ecu_state_t *s, uint8_t state)
{
    return (uint8_t)((state == ECU_STATE_ACTIVE || state == ECU_STATE_DEGRADED) && s->request_qualified != 0u
                     && s->request_in_use_raw > 0 && s->request_last_valid_raw > 0
                     && s->estimator.have_anchor != 0u && actuator_trusted(s) != 0u
                     && ecu_force_timed_out(s) != 0u && s->force_sensor_failed == 0u);
}

/* the estimate over the request by more than the stiffness tolerance there
 * (EcuTask.estimate_over_request) */
static uint8_t estimate_over_request(const ecu_state_t *s)
{
    const ecu_config_t *cfg = &s->params->config;
    int32_t request_raw = s->request_last_valid_raw;
    return (uint8_t)(s->estimated_force_raw - request_raw
                     > (int32_t)cfg->stiffness_tolerance_n + (request_raw >> cfg->stiffness_tolerance_rel_log2));
}

static void transition(ecu_state_t *s)
{
    const ecu_config_t *cfg = &s->params->config;
    uint8_t healthy = sensors_healthy(s);
    uint8_t state = s->state;
    if (s->force_estimated != 0u
        && !(actuator_trusted(s) != 0u && s->request_qualified != 0u && s->request_last_valid_raw > 0
             && estimate_over_request(s) == 0u)) {
        state = ECU_STATE_FAULT;  /* the estimate no longer trusted, or the request withdrawn */
        s->force_estimated = 0u;
        s->fault_actuator_lost = ecu_actuator_lost(s);
        fault_recovery_enter(&s->recovery, s->cycle, cfg->fault_retry_limit, cfg->fault_retry_window_cycles);
    } else if (s->force_estimated != 0u) {
        /* DEGRADED on the estimate until FAULT */
    } else if (can_estimate(s, state) != 0u) {
        state = ECU_STATE_DEGRADED;
        s->force_estimated = 1u;
        s->estimated_force_raw = force_estimator_estimate(&s->estimator, s->params->stiffness, s->spindle_raw);
    } else if ((state == ECU_STATE_READY || state == ECU_STATE_ACTIVE || state == ECU_STATE_DEGRADED)
        && (healthy == 0u || ecu_actuator_lost(s) != 0u || s->force_sensor_failed != 0u)) {
        state = ECU_STATE_FAULT;  /* 1 */
        s->fault_actuator_lost = ecu_actuator_lost(s);
        fault_recovery_enter(&s->recovery, s->cycle, cfg->fault_retry_limit, cfg->fault_retry_window_cycles);
    } else if (state == ECU_STATE_FAULT && recovered(s) != 0u) {
        state = ECU_STATE_READY;  /* 2 */
        s->fault_actuator_lost = 0u;
    }
    if (state == ECU_STATE_INIT && s->force_sensor_failed != 0u) {
        state = ECU_STATE_FAULT;
        fault_recovery_restart(&s->recovery);
    } else if (state == ECU_STATE_INIT && healthy != 0u) {
        state = ECU_STATE_READY;  /* 3 */
    }
    if (state == ECU_STATE_READY && s->request_qualified != 0u) {
        state = ECU_STATE_ACTIVE;  /* 4; the controller's reset() */
        pi_reset(&s->pi);
        fuzzy_rate_reset(&s->fuzzy_rate);
    }
    if (state == ECU_STATE_ACTIVE && s->request_qualified == 0u) {
        state = ECU_STATE_DEGRADED;  /* 5 */
        s->degraded_cycles = 0u;
        s->request_in_use_raw = s->request_last_valid_raw;
    } else if (state == ECU_STATE_DEGRADED && s->request_qualified != 0u && s->force_estimated == 0u) {
        state = ECU_STATE_ACTIVE;  /* 6 */
    }
    s->state = state;
}

/* controller_step of ecu.py: the request-taking controllers get the request too */
static int32_t controller_step(ecu_state_t *s, int32_t force_error_raw, int32_t request_raw)
{
    const ecu_params_t *p = s->params;
    if (p->controller == ECU_CONTROLLER_PI) {
        return pi_step(&p->pi, &s->pi, force_error_raw, request_raw);
    }
    if (p->controller == ECU_CONTROLLER_FUZZY_RATE) {
        return fuzzy_rate_step(&p->fuzzy_rate, p->fuzzy, &s->fuzzy_rate, force_error_raw, request_raw);
    }
    return fuzzy_step(p->fuzzy, force_error_raw);
}

static void control(ecu_state_t *s)
{
    const ecu_config_t *cfg = &s->params->config;
    int32_t voltage_raw;
    int32_t believed_raw;
    if (s->state == ECU_STATE_ACTIVE || s->force_estimated != 0u) {
        if (s->request_in_use_raw == 0 && s->request_last_valid_raw > 0 && s->force_estimated == 0u) {
            force_estimator_start(&s->estimator);  /* the request leaves 0 N */
        }
        s->request_in_use_raw = s->request_last_valid_raw;
    } else if (s->state == ECU_STATE_DEGRADED) {
        if (s->degraded_cycles >= cfg->degraded_hold_cycles) {
            s->request_in_use_raw = ((uint32_t)s->request_in_use_raw > cfg->degraded_release_n_per_cycle)
                                        ? s->request_in_use_raw - (int32_t)cfg->degraded_release_n_per_cycle
                                        : 0;
        }
        s->degraded_cycles = com_count_up(s->degraded_cycles);
    }
    if (s->state != ECU_STATE_ACTIVE && s->state != ECU_STATE_DEGRADED) {
        s->request_in_use_raw = 0;
        s->voltage_raw = 0;
        s->drive_enable = 0u;
        return;
    }
    believed_raw = (s->force_estimated != 0u) ? s->estimated_force_raw : s->force_raw;
    voltage_raw = controller_step(s, s->request_in_use_raw - believed_raw, s->request_in_use_raw);
    if (voltage_raw > ECU_GEN_VOLTAGE_VALID_MAX_RAW || voltage_raw < ECU_GEN_VOLTAGE_VALID_MIN_RAW) {
        voltage_raw = (voltage_raw > 0) ? ECU_GEN_VOLTAGE_VALID_MAX_RAW : ECU_GEN_VOLTAGE_VALID_MIN_RAW;
        s->saturation_count = com_count_up(s->saturation_count);
        s->latched |= ECU_LATCH_VOLTAGE_SATURATED;
    }
    s->voltage_raw = (int16_t)voltage_raw;
    s->drive_enable = 1u;
}

void ecu_status_signals(const ecu_state_t *s, ecu_io_status_t *st)
{
    uint8_t latched = s->latched;
    int32_t believed_raw = (s->force_estimated != 0u) ? s->estimated_force_raw : s->force_raw;
    st->ecu_state = s->state;
    st->flt_force_timeout = ecu_force_timed_out(s);
    st->flt_force_e2e = (uint8_t)((latched & ECU_LATCH_FORCE_E2E) != 0u);
    st->flt_force_range = (uint8_t)((latched & ECU_LATCH_FORCE_RANGE) != 0u);
    st->flt_motor_state_timeout = s->rx[ECU_RX_MOTOR_STATE].timed_out;
    st->flt_motor_state_invalid = (uint8_t)((latched & ECU_LATCH_MOTOR_STATE_INVALID) != 0u);
    st->flt_driver_fault = (uint8_t)(s->driver_status == ECU_DRIVER_FAULT);
    st->flt_driver_watchdog = (uint8_t)(s->driver_status == ECU_DRIVER_WATCHDOG);
    st->flt_request_timeout = s->rx[ECU_RX_BRAKE_REQUEST].timed_out;
    st->flt_request_invalid = (uint8_t)((latched & ECU_LATCH_REQUEST_INVALID) != 0u);
    st->voltage_saturated = (uint8_t)((latched & ECU_LATCH_VOLTAGE_SATURATED) != 0u);
    st->flt_force_rate = (uint8_t)((latched & ECU_LATCH_FORCE_RATE) != 0u);
    st->flt_force_plausibility = (uint8_t)((latched & ECU_LATCH_FORCE_PLAUSIBILITY) != 0u);
    st->flt_actuator_lost = (uint8_t)(ecu_actuator_lost(s) != 0u || s->fault_actuator_lost != 0u);
    st->force_estimated = s->force_estimated;
    st->clamp_force_raw = (uint16_t)((believed_raw > ECU_GEN_CLAMP_FORCE_VALID_MAX_RAW)
                                         ? ECU_GEN_CLAMP_FORCE_VALID_MAX_RAW : believed_raw);
    st->force_request_raw = (uint16_t)((s->request_in_use_raw > ECU_GEN_CLAMP_FORCE_VALID_MAX_RAW)
                                           ? ECU_GEN_CLAMP_FORCE_VALID_MAX_RAW : s->request_in_use_raw);
}

static void receive(ecu_state_t *s, const can_frame_t *rx, size_t n_rx)
{
    uint32_t counts[ECU_N_RX] = { 0u, 0u, 0u };
    size_t i;
    uint8_t c;
    for (i = 0u; i < n_rx; ++i) {  /* the rate check needs each channel's count first */
        c = rx_channel_of(rx[i].id);
        if (c == RX_CHANNEL_NONE) {
            s->ignored_frames = com_count_up(s->ignored_frames);
        } else {
            counts[c] = com_count_up(counts[c]);
        }
    }
    for (c = 0u; c < ECU_N_RX; ++c) {
        com_rx_begin(&s->rx[c], &RX_CONFIG[c], counts[c]);
    }
    for (i = 0u; i < n_rx; ++i) {
        c = rx_channel_of(rx[i].id);
        if (c != RX_CHANNEL_NONE) {
            com_rx_frame(&s->rx[c], &RX_CONFIG[c], rx[i].dlc, rx[i].data);
        }
    }
    for (c = 0u; c < ECU_N_RX; ++c) {
        com_rx_end(&s->rx[c], &RX_CONFIG[c]);
    }
}

void ecu_step(ecu_state_t *s, const can_frame_t *rx, size_t n_rx, can_frame_t *tx, size_t *n_tx)
{
    ecu_io_status_t status;
    size_t n = 0u;
    receive(s, rx, n_rx);
    update_motor(s, update_force(s));
    update_request(s);
    transition(s);
    control(s);

    tx[n].id = ECU_GEN_ECU_VOLTAGE_CMD_ID;
    tx[n].dlc = ECU_GEN_ECU_VOLTAGE_CMD_DLC;
    ecu_io_pack_voltage_cmd(tx[n].data, s->drive_enable, s->voltage_raw);
    com_tx_protect(&s->tx[ECU_TX_VOLTAGE_CMD], &TX_E2E[ECU_TX_VOLTAGE_CMD], tx[n].data);
    n++;
    if (s->status_phase_cycles == 0u) {
        ecu_status_signals(s, &status);
        tx[n].id = ECU_GEN_ECU_STATUS_ID;
        tx[n].dlc = ECU_GEN_ECU_STATUS_DLC;
        ecu_io_pack_status(tx[n].data, &status);
        com_tx_protect(&s->tx[ECU_TX_STATUS], &TX_E2E[ECU_TX_STATUS], tx[n].data);
        n++;
        s->latched = 0u;
    }
    s->status_phase_cycles++;
    if (s->status_phase_cycles >= s->params->config.status_period_cycles) {
        s->status_phase_cycles = 0u;
    }
    s->cycle++;
    *n_tx = n;
}
