"""The cffi builder of ``firmware_model._ecu_c``: the C ECU (firmware_model/c/) for Python.

API mode: the firmware's sources are compiled into one extension module with
``-std=c99``; the declarations below expose the task (``ecu_init``, ``ecu_step``), the
state fields the wrapper (:mod:`firmware_model.ecu_c`) reads, the controller and
stiffness lookups with loop helpers for exhaustive tests, and the codec's raw range
checks (``emb_*_is_in_range``, read from the generated emb.h).

Built at install time by setup.py (an optional extension: without a C compiler the
install succeeds and :func:`firmware_model.ecu_c.c_ecu_unavailable` says why the C
ECU is absent). ``python -m firmware_model.c_build`` builds it in place.

Imports only the standard library and cffi (setup.py loads it by path at build time).
"""

from __future__ import annotations

import hashlib
import re
from pathlib import Path

from cffi import FFI

MODULE_NAME = "firmware_model._ecu_c"
PACKAGE_DIR = Path(__file__).resolve().parent
C_DIR = PACKAGE_DIR / "c"
EXTRA_COMPILE_ARGS = ["-std=c99"]

CDEF = """
typedef struct { uint32_t id; uint8_t dlc; uint8_t data[8]; } can_frame_t;

typedef struct {
    int32_t input_min_raw; int32_t input_max_raw; int32_t origin_raw; uint8_t fold_odd;
    int32_t split_raw; uint8_t fine_log2; uint8_t spacing_log2; uint8_t frac_bits;
    int32_t output_min_raw; int32_t output_max_raw; const int32_t *values; uint16_t n_values;
} fuzzy_table_t;

typedef struct {
    int32_t origin_raw; uint8_t spacing_log2; const int32_t *values; uint16_t n_values;
} stiffness_table_t;

typedef struct {
    uint32_t force_timeout_cycles; uint32_t motor_state_timeout_cycles;
    uint32_t request_timeout_cycles; uint32_t fault_recovery_frames;
    uint32_t fault_recovery_motor_frames; uint32_t fault_retry_limit;
    uint32_t fault_retry_window_cycles; uint32_t request_recovery_frames;
    uint32_t degraded_hold_cycles; uint32_t degraded_release_n_per_cycle;
    uint32_t status_period_cycles; uint32_t rx_burst_frames;
    uint32_t driver_watchdog_fault_frames; uint32_t driver_watchdog_window_frames;
    uint32_t force_gradient_max_n_per_cycle; uint32_t stiffness_tolerance_n;
    uint32_t stiffness_tolerance_rel_log2; uint32_t stiffness_fault_checks;
    uint32_t estimator_contact_min_n; uint32_t estimator_learn_min_delta_n;
    uint32_t estimator_slope_filter_log2; uint32_t estimator_max_step_raw;
    uint32_t estimator_motor_state_max_age_cycles; uint32_t estimator_consistency_n;
    uint32_t estimator_resync_samples;
} ecu_config_t;

typedef struct { uint16_t kp_num; uint8_t kp_shift; uint16_t ki_num; uint8_t acc_frac; } pi_gains_t;
typedef struct { int32_t integ_acc; } pi_state_t;
typedef struct { uint8_t rate_shift; uint16_t band_n; uint8_t ki_shift; uint8_t acc_frac; uint16_t stall_n; } fuzzy_rate_design_t;
typedef struct { int32_t integ_acc; int32_t prev_force_raw; uint8_t have_prev; } fuzzy_rate_state_t;

typedef struct {
    uint8_t have_anchor; int32_t anchor_pos_raw; int32_t anchor_force_raw; uint8_t slope_learned;
    int32_t slope_q; int32_t learn_pos_raw; int32_t learn_force_raw; uint32_t refused_run;
} force_estimator_t;

typedef struct {
    ecu_config_t config; const fuzzy_table_t *fuzzy; const stiffness_table_t *stiffness;
    uint8_t controller; pi_gains_t pi; fuzzy_rate_design_t fuzzy_rate;
} ecu_params_t;

typedef struct {
    uint32_t timeout_cycles;
    uint32_t cycles_since_valid;
    uint32_t frames; uint32_t length_errors;
    uint8_t status; uint8_t e2e_error; uint8_t range_error; uint8_t rate_error;
    uint8_t timed_out; uint8_t has_values;
    uint8_t values_data[8];
    uint32_t total_frames; uint32_t total_valid; uint32_t total_e2e_errors;
    uint32_t total_range_errors; uint32_t total_length_errors; uint32_t total_rate_errors;
    ...;
} com_rx_channel_t;

typedef struct {
    uint32_t cycles; uint32_t motor_frames; uint8_t latched; uint8_t n_entries; ...;
} fault_recovery_t;

typedef struct {
    com_rx_channel_t rx[3];
    uint32_t ignored_frames;
    uint64_t cycle;
    uint8_t state; uint8_t latched;
    int32_t force_raw; uint32_t force_valid_run; uint32_t force_age_cycles;
    uint8_t force_reference; uint8_t driver_status; uint16_t watchdog_window;
    uint32_t gradient_errors; uint8_t fault_actuator_lost; int8_t recovery_evidence;
    uint8_t motor_ok_frame; uint8_t force_sensor_failed;
    fault_recovery_t recovery;
    uint32_t stiffness_fail_run; uint32_t stiffness_errors; int32_t model_force_raw;
    int32_t request_last_valid_raw; int32_t request_in_use_raw; uint8_t request_qualified;
    uint32_t request_valid_run; uint32_t request_needed_run; uint32_t degraded_cycles;
    int16_t voltage_raw; uint8_t drive_enable; uint32_t saturation_count;
    pi_state_t pi; fuzzy_rate_state_t fuzzy_rate;
    force_estimator_t estimator; uint8_t force_estimated; int32_t estimated_force_raw;
    int32_t spindle_raw; uint8_t have_spindle; uint8_t spindle_jump;
    ...;
} ecu_state_t;

typedef struct {
    uint8_t ecu_state; uint8_t flt_force_timeout; uint8_t flt_force_e2e; uint8_t flt_force_range;
    uint8_t flt_motor_state_timeout; uint8_t flt_motor_state_invalid; uint8_t flt_driver_fault;
    uint8_t flt_driver_watchdog; uint8_t flt_request_timeout; uint8_t flt_request_invalid;
    uint8_t voltage_saturated; uint8_t flt_force_rate; uint8_t flt_force_plausibility;
    uint8_t flt_actuator_lost; uint8_t force_estimated; uint16_t clamp_force_raw;
    uint16_t force_request_raw;
} ecu_io_status_t;

#define ECU_MAX_TX_FRAMES 2
#define ECU_OK 0
#define ECU_ERR_NULL -1
#define ECU_ERR_CONFIG -2
#define ECU_ERR_FUZZY -3
#define ECU_ERR_STIFFNESS -4
#define ECU_ERR_CONTROLLER -5
#define ECU_CONTROLLER_FUZZY 0
#define ECU_CONTROLLER_PI 1
#define ECU_CONTROLLER_FUZZY_RATE 2

extern const ecu_params_t ECU_DEFAULT_PARAMS;
int ecu_config_check(const ecu_config_t *config);
int ecu_init(ecu_state_t *s, const ecu_params_t *p);
void ecu_step(ecu_state_t *s, const can_frame_t *rx, size_t n_rx, can_frame_t *tx, size_t *n_tx);
uint8_t ecu_force_timed_out(const ecu_state_t *s);
uint8_t ecu_actuator_lost(const ecu_state_t *s);
uint8_t ecu_driver_watchdog_reports(const ecu_state_t *s);
void ecu_status_signals(const ecu_state_t *s, ecu_io_status_t *status);

int fuzzy_table_check(const fuzzy_table_t *t);
int32_t fuzzy_step(const fuzzy_table_t *t, int32_t force_error_raw);
int stiffness_table_check(const stiffness_table_t *t);
int32_t stiffness_force_raw(const stiffness_table_t *t, int32_t spindle_raw);
uint8_t e2e_p02_crc(const uint8_t *data, uint8_t length_bytes, const uint8_t *data_id_list);
int pi_gains_check(const pi_gains_t *g);
void pi_reset(pi_state_t *s);
int32_t pi_step(const pi_gains_t *g, pi_state_t *s, int32_t force_error_raw, int32_t request_raw);
int fuzzy_rate_design_check(const fuzzy_rate_design_t *d);
void fuzzy_rate_reset(fuzzy_rate_state_t *s);
int32_t fuzzy_rate_step(const fuzzy_rate_design_t *d, const fuzzy_table_t *t, fuzzy_rate_state_t *s,
                        int32_t force_error_raw, int32_t request_raw);

/* binding-only loops (defined in the module's preamble, not in the firmware) */
const ecu_params_t *ecu_c_default_params(void);
const char *ecu_c_sources_sha256(void);
void ecu_c_fuzzy_steps(const fuzzy_table_t *t, const int32_t *in, int32_t *out, size_t n);
void ecu_c_stiffness_lookups(const stiffness_table_t *t, const int32_t *in, int32_t *out, size_t n);
void ecu_c_controller_steps(const ecu_params_t *p, ecu_state_t *s, const int32_t *error,
                            const int32_t *request, const uint8_t *reset, int32_t *out,
                            int32_t *integ_acc, size_t n);
void ecu_c_run_cycles(ecu_state_t *s, const can_frame_t *rx, const uint32_t *n_rx, size_t cycles,
                      can_frame_t *tx, uint32_t *n_tx);
"""

PREAMBLE = """
#include "ecu.h"
#include "emb.h"

const ecu_params_t *ecu_c_default_params(void)
{
    return &ECU_DEFAULT_PARAMS;
}

void ecu_c_fuzzy_steps(const fuzzy_table_t *t, const int32_t *in, int32_t *out, size_t n)
{
    size_t i;
    for (i = 0; i < n; ++i) {
        out[i] = fuzzy_step(t, in[i]);
    }
}

void ecu_c_stiffness_lookups(const stiffness_table_t *t, const int32_t *in, int32_t *out, size_t n)
{
    size_t i;
    for (i = 0; i < n; ++i) {
        out[i] = stiffness_force_raw(t, in[i]);
    }
}

/* n steps of the controller p->controller selects, on the controller state held in s
   (its pi / fuzzy_rate member): step i resets the controller first when reset[i] != 0, then
   maps (error[i], request[i]) to out[i]; integ_acc[i] is the integral after it (0 for the
   table law, which has none) */
void ecu_c_controller_steps(const ecu_params_t *p, ecu_state_t *s, const int32_t *error,
                            const int32_t *request, const uint8_t *reset, int32_t *out,
                            int32_t *integ_acc, size_t n)
{
    size_t i;
    for (i = 0; i < n; ++i) {
        if (p->controller == ECU_CONTROLLER_PI) {
            if (reset[i] != 0u) {
                pi_reset(&s->pi);
            }
            out[i] = pi_step(&p->pi, &s->pi, error[i], request[i]);
            integ_acc[i] = s->pi.integ_acc;
        } else if (p->controller == ECU_CONTROLLER_FUZZY_RATE) {
            if (reset[i] != 0u) {
                fuzzy_rate_reset(&s->fuzzy_rate);
            }
            out[i] = fuzzy_rate_step(&p->fuzzy_rate, p->fuzzy, &s->fuzzy_rate, error[i], request[i]);
            integ_acc[i] = s->fuzzy_rate.integ_acc;
        } else {
            out[i] = fuzzy_step(p->fuzzy, error[i]);
            integ_acc[i] = 0;
        }
    }
}

/* ``cycles`` task cycles: cycle k gets the next n_rx[k] frames of the packed array rx
   and leaves its frames at tx[k * ECU_MAX_TX_FRAMES ...] and their number in n_tx[k] */
void ecu_c_run_cycles(ecu_state_t *s, const can_frame_t *rx, const uint32_t *n_rx, size_t cycles,
                      can_frame_t *tx, uint32_t *n_tx)
{
    size_t k;
    size_t n;
    for (k = 0; k < cycles; ++k) {
        ecu_step(s, rx, n_rx[k], tx + k * ECU_MAX_TX_FRAMES, &n);
        n_tx[k] = (uint32_t)n;
        rx += n_rx[k];
    }
}
"""

_IN_RANGE_DECL = re.compile(r"^bool (emb_\w+_is_in_range)\((u?int(?:8|16|32|64)_t) value\);$", re.MULTILINE)


def in_range_declarations(c_dir: Path = C_DIR) -> list[str]:
    """The codec's raw range-check declarations (``bool emb_..._is_in_range(T value);``)."""
    text = (c_dir / "emb.h").read_text(encoding="utf-8")
    return [f"bool {name}({ctype} value);" for name, ctype in _IN_RANGE_DECL.findall(text)]


def c_sources(root: Path | None = None) -> list[str]:
    """The firmware's .c files (firmware_model/c, not its subfolders), sorted; relative to
    ``root`` when given (setuptools wants paths relative to setup.py)."""
    paths = sorted(C_DIR.glob("*.c"))
    if root is None:
        return [str(p) for p in paths]
    return [str(p.relative_to(root.resolve())) for p in paths]


def sources_digest(c_dir: Path = C_DIR) -> str:
    """SHA-256 over the names and bytes of the firmware's .c and .h files (not subfolders):
    compiled into the module, so a module built from other sources is recognised."""
    h = hashlib.sha256()
    for path in sorted([*c_dir.glob("*.c"), *c_dir.glob("*.h")]):
        h.update(path.name.encode() + b"\0" + path.read_bytes() + b"\0")
    return h.hexdigest()


def make_ffi(root: Path | None = None) -> FFI:
    """The builder; source and include paths relative to ``root`` when given."""
    ffi = FFI()
    ffi.cdef(CDEF + "\n".join(in_range_declarations()))
    include = str(C_DIR if root is None else C_DIR.relative_to(root.resolve()))
    preamble = PREAMBLE + (f'\nconst char *ecu_c_sources_sha256(void)\n{{\n    return "{sources_digest()}";\n}}\n')
    ffi.set_source(MODULE_NAME, preamble, sources=c_sources(root), include_dirs=[include],
                   extra_compile_args=EXTRA_COMPILE_ARGS)
    return ffi


def __getattr__(name: str) -> FFI:
    """``ffibuilder`` (cffi's convention), made on first use."""
    if name == "ffibuilder":
        return make_ffi()
    raise AttributeError(name)

if __name__ == "__main__":
    # in place: firmware_model/_ecu_c*.so beside this file (the build files under build/)
    root = PACKAGE_DIR.parent
    built = make_ffi().compile(tmpdir=str(root / "build" / "cffi"), verbose=True)
    target = PACKAGE_DIR / Path(built).name
    Path(built).replace(target)
    print(f"built {target}")
