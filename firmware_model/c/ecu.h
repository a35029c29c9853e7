/* The ECU's 1 ms task: COM receive, state machine, monitors, controller, COM transmit.
 *
 * C99 twin of EcuTask (firmware_model/ecu.py, the executable specification; its module
 * docstring describes the state machine and the monitors). Integers only, no heap, no
 * recursion. ecu_step is one task cycle; the caller decides when a cycle happens.
 *
 * Counters saturate where the Python model saturates (frame and cycle runs at
 * 1 000 000, the cycles since a valid frame at 1 000 000); counters that the model
 * lets grow without bound saturate at UINT32_MAX here (saturation_count,
 * degraded_cycles, the COM totals); the task cycle is 64 bit.
 */
#ifndef EMB_ECU_H
#define EMB_ECU_H

#include <stddef.h>
#include <stdint.h>

#include "com.h"
#include "ecu_io.h"
#include "fault_recovery.h"
#include "force_estimator.h"
#include "fuzzy_fixed.h"
#include "fuzzy_rate.h"
#include "pi_control.h"
#include "stiffness.h"

/* One classic CAN data frame: identifier, length (bytes, 0..8), payload. */
typedef struct {
    uint32_t id;
    uint8_t dlc;
    uint8_t data[8];
} can_frame_t;

/* EcuConfig (firmware_model/ecu_config.py: units, ranges and reasons), in its field order. */
typedef struct {
    uint32_t force_timeout_cycles;
    uint32_t motor_state_timeout_cycles;
    uint32_t request_timeout_cycles;
    uint32_t fault_recovery_frames;
    uint32_t fault_recovery_motor_frames;
    uint32_t fault_retry_limit;
    uint32_t fault_retry_window_cycles;
    uint32_t request_recovery_frames;
    uint32_t degraded_hold_cycles;
    uint32_t degraded_release_n_per_cycle;
    uint32_t status_period_cycles;
    uint32_t rx_burst_frames;
    uint32_t driver_watchdog_fault_frames;
    uint32_t driver_watchdog_window_frames;
    uint32_t force_gradient_max_n_per_cycle;
    uint32_t stiffness_tolerance_n;
    uint32_t stiffness_tolerance_rel_log2;
    uint32_t stiffness_fault_checks;
    uint32_t estimator_contact_min_n;
    uint32_t estimator_learn_min_delta_n;
    uint32_t estimator_slope_filter_log2;
    uint32_t estimator_max_step_raw;
    uint32_t estimator_motor_state_max_age_cycles;
    uint32_t estimator_consistency_n;
    uint32_t estimator_resync_samples;
} ecu_config_t;

/* The controller the task runs (ecu_params_t.controller; firmware_model/controllers.py) */
#define ECU_CONTROLLER_FUZZY 0u       /* the paper's table law, FixedFuzzyController */
#define ECU_CONTROLLER_PI 1u          /* FixedPiController: pi_control.h */
#define ECU_CONTROLLER_FUZZY_RATE 2u  /* FixedFuzzyRateController: fuzzy_rate.h */

typedef struct {
    ecu_config_t config;
    const fuzzy_table_t *fuzzy;          /* the table of FUZZY and FUZZY_RATE (unused by PI) */
    const stiffness_table_t *stiffness;  /* the stiffness check's and the estimator's curve */
    uint8_t controller;                  /* ECU_CONTROLLER_* */
    pi_gains_t pi;                       /* the constants of ECU_CONTROLLER_PI */
    fuzzy_rate_design_t fuzzy_rate;      /* the constants of ECU_CONTROLLER_FUZZY_RATE */
} ecu_params_t;

/* EcuState (Status_EcuState) */
#define ECU_STATE_INIT 0u
#define ECU_STATE_READY 1u
#define ECU_STATE_ACTIVE 2u
#define ECU_STATE_DEGRADED 3u
#define ECU_STATE_FAULT 4u

/* DriverStatus (MotorState_DriverStatus) */
#define ECU_DRIVER_INIT 0u
#define ECU_DRIVER_ACTIVE 1u
#define ECU_DRIVER_WATCHDOG 2u
#define ECU_DRIVER_DISABLED 3u
#define ECU_DRIVER_FAULT 4u

/* receive channels, in the order of EcuTask.rx */
#define ECU_RX_CLAMP_FORCE 0u
#define ECU_RX_MOTOR_STATE 1u
#define ECU_RX_BRAKE_REQUEST 2u
#define ECU_N_RX 3u

/* transmit channels */
#define ECU_TX_VOLTAGE_CMD 0u
#define ECU_TX_STATUS 1u
#define ECU_MAX_TX_FRAMES 2

/* latched ECU_Status flags (ecu_status.LATCHED_SIGNALS), bits of ecu_state_t.latched */
#define ECU_LATCH_FORCE_E2E 0x01u
#define ECU_LATCH_FORCE_RANGE 0x02u
#define ECU_LATCH_MOTOR_STATE_INVALID 0x04u
#define ECU_LATCH_REQUEST_INVALID 0x08u
#define ECU_LATCH_VOLTAGE_SATURATED 0x10u
#define ECU_LATCH_FORCE_RATE 0x20u
#define ECU_LATCH_FORCE_PLAUSIBILITY 0x40u

/* ecu_init results */
#define ECU_OK 0
#define ECU_ERR_NULL (-1)
#define ECU_ERR_CONFIG (-2)
#define ECU_ERR_FUZZY (-3)
#define ECU_ERR_STIFFNESS (-4)
#define ECU_ERR_CONTROLLER (-5)  /* unknown controller kind, or its constants fail the check */

/* Everything the task holds (plain data: a copy by memcpy is a clone). */
typedef struct {
    const ecu_params_t *params;
    com_rx_channel_t rx[ECU_N_RX];
    com_tx_channel_t tx[ECU_MAX_TX_FRAMES];
    uint32_t ignored_frames;          /* frames of other identifiers (saturating) */
    uint64_t cycle;                   /* task cycles since reset */
    uint16_t status_phase_cycles;     /* cycle % status_period_cycles */
    uint8_t state;                    /* ECU_STATE_* */
    uint8_t latched;                  /* ECU_LATCH_* since the last ECU_Status */
    int32_t force_raw;                /* believed clamp force (last accepted), 1 N */
    uint32_t force_valid_run;         /* consecutive cycles with an accepted force */
    uint32_t force_age_cycles;        /* cycles since the last accepted force */
    uint8_t force_reference;          /* a force was accepted since reset */
    uint8_t driver_status;            /* ECU_DRIVER_* of the last valid MotorState */
    uint16_t watchdog_window;         /* last valid MotorState reports, newest in bit 0 */
    uint32_t gradient_errors;         /* force samples rejected by the gradient check */
    uint8_t fault_actuator_lost;      /* the present FAULT was entered for a lost actuator */
    int8_t recovery_evidence;         /* this cycle's evidence: +1, 0, -1 */
    uint8_t motor_ok_frame;           /* this cycle brought a valid, healthy MotorState */
    uint8_t force_sensor_failed;      /* latched until reset */
    fault_recovery_t recovery;
    uint32_t stiffness_fail_run;      /* consecutive failed stiffness checks */
    uint32_t stiffness_errors;        /* failed stiffness checks since reset */
    int32_t model_force_raw;          /* force implied by the last checked spindle position, 1 N */
    int32_t request_last_valid_raw;   /* last valid VCU request, 1 N */
    int32_t request_in_use_raw;       /* the request the controller works on, 1 N */
    uint8_t request_qualified;
    uint32_t request_valid_run;       /* consecutive valid request frames */
    uint32_t request_needed_run;      /* 1 at start-up, request_recovery_frames after a timeout */
    uint32_t degraded_cycles;
    int16_t voltage_raw;              /* last commanded voltage, 0.01 V */
    uint8_t drive_enable;
    uint32_t saturation_count;
    pi_state_t pi;                    /* ECU_CONTROLLER_PI's state (reset on READY -> ACTIVE) */
    fuzzy_rate_state_t fuzzy_rate;    /* ECU_CONTROLLER_FUZZY_RATE's state (same) */
    force_estimator_t estimator;      /* learns while the force sensor is healthy */
    uint8_t force_estimated;          /* DEGRADED on the estimated force (until FAULT) */
    int32_t estimated_force_raw;      /* the estimate at the last valid spindle position, 1 N */
    int32_t spindle_raw;              /* spindle position of the last valid MotorState, 0.1 um */
    uint8_t have_spindle;
    uint8_t spindle_jump;             /* this cycle's MotorState moved beyond estimator_max_step_raw */
} ecu_state_t;

/* The packaged tables, EcuConfig() and the table controller; the PI and fuzzy-rate
 * constants are PiGains() and RateBandDesign() (ecu_generated.c). */
extern const ecu_params_t ECU_DEFAULT_PARAMS;

/* 0 when the calibration is valid (EcuConfig's checks), else ECU_ERR_CONFIG. */
int ecu_config_check(const ecu_config_t *config);

/* Power-on reset (EcuTask.reset); ECU_OK, or ECU_ERR_* for invalid params (s unchanged).
 * The controller state is zeroed too: EcuTask.reset leaves its controller's, but the
 * controller steps only in ACTIVE and DEGRADED, reached through READY -> ACTIVE, which
 * resets it first (so no run can tell the difference). */
int ecu_init(ecu_state_t *s, const ecu_params_t *p);

/* One 1 ms task cycle: rx[0..n_rx) are the frames that arrived since the previous cycle,
 * in arrival order (any number). Writes the frames to send, in order, to tx (room for
 * ECU_MAX_TX_FRAMES) and their number to *n_tx. */
void ecu_step(ecu_state_t *s, const can_frame_t *rx, size_t n_rx, can_frame_t *tx, size_t *n_tx);

/* Views of the state (EcuTask's properties). */
uint8_t ecu_force_timed_out(const ecu_state_t *s);
uint8_t ecu_actuator_lost(const ecu_state_t *s);
uint8_t ecu_driver_watchdog_reports(const ecu_state_t *s);
void ecu_status_signals(const ecu_state_t *s, ecu_io_status_t *status);

#endif /* EMB_ECU_H */
