"""The C ECU (firmware_model/c/) behind the interface of :class:`firmware_model.ecu.EcuTask`.

:class:`CEcuTask` runs ``ecu_step`` of the C99 firmware through the cffi module
``firmware_model._ecu_c`` (built at install, :mod:`firmware_model.c_build`). It is a
drop-in for ``EcuTask`` with any of the integer controllers the C firmware implements
(:data:`C_CONTROLLER_KINDS`: the table law :class:`FixedFuzzyController`,
:class:`FixedPiController`, :class:`FixedFuzzyRateController`): the same constructor
arguments, ``step`` / ``reset``, and the attributes the harness reads (``cycle``,
``state``, ``force_raw``, ``voltage_raw``, ``drive_enable``, ``rx``, the monitor
counters ...), all read from the C state. ``copy.deepcopy`` copies the C state (a
memcpy, the controller's state included); tables and calibration are shared, they are
never written.

The controller's constants (its gains, its table) and the stiffness table are copied
into memory the C side reads; the C code checks them as the Python classes and loaders
do (``InputError`` otherwise). The controller's state lives in the C state
(:attr:`CEcuTask.controller_state`): the Python controller object passed in is never
stepped. Only the default DBC's contract is supported: the frame layouts are compiled in.

Differences that cannot show in a run: counters the Python model lets grow without
bound (``saturation_count``, ``degraded_cycles``, the COM totals) saturate at
2^32 - 1 in C; ``RxResult.crc_valid_values`` is always ``()`` (the ECU never reads it).
"""

from __future__ import annotations

import copy
import dataclasses
import functools
from collections.abc import Sequence
from typing import Any

from firmware_model.c_build import C_DIR, sources_digest
from firmware_model.com import RxResult
from firmware_model.com_contract import (
    CORNER_CLAMP_FORCE,
    CORNER_MOTOR_STATE,
    VCU_BRAKE_REQUEST,
    Contract,
    DriverStatus,
    EcuState,
    load_contract,
)
from firmware_model.e2e import E2EStatus
from firmware_model.ecu_config import EcuConfig
from firmware_model.controllers import make_ecu_controller
from firmware_model.errors import InputError
from firmware_model.frames import CanFrame
from firmware_model.fuzzy_fixed import FixedFuzzyController
from firmware_model.fuzzy_rate import FixedFuzzyRateController
from firmware_model.fuzzy_tables import FuzzyTable
from firmware_model.pi_control import FixedPiController
from firmware_model.stiffness_table import StiffnessTable, default_table

try:
    from firmware_model._ecu_c import ffi as _ffi
    from firmware_model._ecu_c import lib as _lib
except ImportError as _err:  # no compiler at install, or a broken build
    _ffi = _lib = None
    _IMPORT_ERROR: ImportError | None = _err
else:
    _IMPORT_ERROR = None

__all__ = ["CEcuTask", "c_ecu_unavailable", "c_controller_params", "python_controller_state",
           "C_CONTROLLER_KINDS", "NOT_BUILT", "STALE"]

#: the controller classes the C firmware implements -> ecu.h ECU_CONTROLLER_* (exact
#: classes: a subclass may change the law the C code would not follow)
C_CONTROLLER_KINDS: dict[type, int] = {
    FixedFuzzyController: 0,  # ECU_CONTROLLER_FUZZY
    FixedPiController: 1,  # ECU_CONTROLLER_PI
    FixedFuzzyRateController: 2,  # ECU_CONTROLLER_FUZZY_RATE
}
#: per controller kind, the Python controller's state attributes = the C state's fields
_CONTROLLER_STATE = {0: ("", ()), 1: ("pi", ("integ_acc",)),
                     2: ("fuzzy_rate", ("integ_acc", "prev_force_raw", "have_prev"))}

#: the estimator's state, the same names in ForceEstimator and force_estimator_t
ESTIMATOR_FIELDS = ("have_anchor", "anchor_pos_raw", "anchor_force_raw", "slope_learned", "slope_q",
                    "learn_pos_raw", "learn_force_raw", "refused_run")

NOT_BUILT = ("the C ECU is not built: no C compiler at install "
             "(reinstall with a C compiler: pip install -e .)")
STALE = ("the C ECU is stale: firmware_model/c changed since firmware_model._ecu_c was built "
         "(rebuild: pip install -e .)")

#: the C receive channels, in the order of EcuTask.rx (ecu.h ECU_RX_*)
RX_NAMES = (CORNER_CLAMP_FORCE, CORNER_MOTOR_STATE, VCU_BRAKE_REQUEST)
#: the C status code -> its E2EStatus (a dict lookup: the harness reads rx every cycle)
_E2E_STATUS = {int(status): status for status in E2EStatus}
#: ECU_Status signal name -> field of ecu_io_status_t
_STATUS_FIELDS = {
    "Status_FltForceE2E": "flt_force_e2e",
    "Status_FltForceRange": "flt_force_range",
    "Status_FltMotorStateInvalid": "flt_motor_state_invalid",
    "Status_FltRequestInvalid": "flt_request_invalid",
    "Status_VoltageSaturated": "voltage_saturated",
    "Status_FltForceRate": "flt_force_rate",
    "Status_FltForcePlausibility": "flt_force_plausibility",
    "Status_EcuState": "ecu_state",
    "Status_FltForceTimeout": "flt_force_timeout",
    "Status_FltMotorStateTimeout": "flt_motor_state_timeout",
    "Status_FltDriverFault": "flt_driver_fault",
    "Status_FltDriverWatchdog": "flt_driver_watchdog",
    "Status_FltActuatorLost": "flt_actuator_lost",
    "Status_ForceEstimated": "force_estimated",
    "Status_FltRequestTimeout": "flt_request_timeout",
    "Status_ClampForce": "clamp_force_raw",
    "Status_ForceRequest": "force_request_raw",
}
_INIT_ERRORS = {
    -1: "no parameters",
    -2: "the calibration is outside the C ECU's ranges",
    -3: "the fuzzy table fails the C ECU's checks",
    -4: "the stiffness table fails the C ECU's checks",
    -5: "the controller's constants fail the C ECU's checks",
}


@functools.lru_cache(maxsize=1)
def _stale() -> bool:
    """The module was built from other firmware sources than those beside it."""
    if not C_DIR.is_dir():
        return False  # sources not shipped: nothing to compare with
    return _ffi.string(_lib.ecu_c_sources_sha256()).decode() != sources_digest(C_DIR)


def c_ecu_unavailable() -> str | None:
    """None when the compiled C ECU imports (and was built from the sources beside it),
    else a one-line reason."""
    if _IMPORT_ERROR is not None:
        if isinstance(_IMPORT_ERROR, ModuleNotFoundError) and _IMPORT_ERROR.name == "firmware_model._ecu_c":
            return NOT_BUILT
        return f"the C ECU does not load: {_IMPORT_ERROR}"
    if _stale():
        return STALE
    return None


def _require_lib() -> Any:
    reason = c_ecu_unavailable()
    if reason is not None:
        raise InputError(reason)
    return _lib


def c_fuzzy_table(table: FuzzyTable) -> tuple[Any, Any]:
    """A C ``fuzzy_table_t`` holding a copy of ``table`` (and the array it points to)."""
    _require_lib()
    if not 2 <= len(table.values) <= 0xFFFF:
        raise InputError(f"fuzzy table of {len(table.values)} entries: the C ECU takes 2..65535")
    values = _ffi.new("int32_t[]", list(table.values))
    t = _ffi.new("fuzzy_table_t *")
    try:
        for name in ("input_min_raw", "input_max_raw", "origin_raw", "split_raw", "fine_log2",
                     "spacing_log2", "frac_bits", "output_min_raw", "output_max_raw"):
            setattr(t, name, getattr(table, name))
    except OverflowError as err:
        raise InputError(f"fuzzy table does not fit the C ECU's fields: {err}") from None
    t.fold_odd = int(table.fold_odd)
    t.values = values
    t.n_values = len(table.values)
    return t, values


def c_stiffness_table(table: StiffnessTable) -> tuple[Any, Any]:
    """A C ``stiffness_table_t`` holding a copy of ``table`` (and the array it points to)."""
    _require_lib()
    if not 2 <= len(table.values) <= 0xFFFF:
        raise InputError(f"stiffness table of {len(table.values)} entries: the C ECU takes 2..65535")
    try:
        values = _ffi.new("int32_t[]", list(table.values))
        t = _ffi.new("stiffness_table_t *")
        t.origin_raw = table.origin_raw
        t.spacing_log2 = table.spacing_log2
    except OverflowError as err:
        raise InputError(f"stiffness table does not fit the C ECU's fields: {err}") from None
    t.values = values
    t.n_values = len(table.values)
    return t, values


def _controller_kind(controller: object) -> int:
    """The ECU_CONTROLLER_* of ``controller`` (InputError for one the C ECU lacks)."""
    kind = C_CONTROLLER_KINDS.get(type(controller))
    if kind == 2 and type(controller.map) is not FixedFuzzyController:  # type: ignore[attr-defined]
        kind = None
    if kind is None:
        raise InputError(f"CEcuTask runs the table controller, the PI and fuzzy-rate only "
                         f"({', '.join(c.__name__ for c in C_CONTROLLER_KINDS)}), "
                         f"not {type(controller).__name__}")
    return kind


def _set_fields(struct: Any, constants: object, what: str) -> None:
    for f in dataclasses.fields(constants):  # type: ignore[arg-type]
        try:
            setattr(struct, f.name, getattr(constants, f.name))
        except OverflowError:
            raise InputError(f"{what}.{f.name} = {getattr(constants, f.name)} does not fit the "
                             "C ECU's field") from None


def c_controller_params(controller: object, params: Any) -> FuzzyTable | None:
    """Write ``controller``'s kind and constants into the ``ecu_params_t`` ``params``; the
    fuzzy table it runs on (None for the PI, which has none)."""
    kind = _controller_kind(controller)
    params.controller = kind
    if kind == 1:
        _set_fields(params.pi, controller.gains, "PiGains")  # type: ignore[attr-defined]
        return None
    if kind == 2:
        _set_fields(params.fuzzy_rate, controller.design, "RateBandDesign")  # type: ignore[attr-defined]
        return controller.map.table  # type: ignore[attr-defined]
    return controller.table  # type: ignore[attr-defined]


def python_controller_state(controller: object) -> dict[str, int]:
    """The state of a Python controller the C ECU implements, as
    :attr:`CEcuTask.controller_state` names it (to compare the two)."""
    _member, names = _CONTROLLER_STATE[_controller_kind(controller)]
    return {name: int(getattr(controller, name)) for name in names}


class _Params:
    """``ecu_params_t`` and the memory it points to (read-only after construction)."""

    def __init__(self, controller: object, stiffness: StiffnessTable, config: EcuConfig) -> None:
        self.params = _ffi.new("ecu_params_t *")
        table = c_controller_params(controller, self.params)
        self.fuzzy, self._fuzzy_values = c_fuzzy_table(table) if table is not None else (_ffi.NULL, None)
        self.stiffness, self._stiffness_values = c_stiffness_table(stiffness)
        for field in config.__dataclass_fields__:
            try:
                setattr(self.params.config, field, getattr(config, field))
            except OverflowError:
                raise InputError(f"EcuConfig.{field} = {getattr(config, field)} does not fit the "
                                 "C ECU's uint32") from None
        self.params.fuzzy = self.fuzzy
        self.params.stiffness = self.stiffness


class CEcuTask:
    """The C ECU task; see the module docstring. Public attributes are read-only views."""

    def __init__(
        self,
        controller: FixedFuzzyController | FixedPiController | FixedFuzzyRateController | None = None,
        config: EcuConfig | None = None,
        contract: Contract | None = None,
        stiffness: StiffnessTable | None = None,
    ) -> None:
        _require_lib()
        if controller is None:
            controller = make_ecu_controller()
        _controller_kind(controller)  # InputError before any other work
        default_contract = load_contract()
        if contract is not None and contract.frames != default_contract.frames:
            raise InputError(f"{contract.path}: the C ECU is compiled for the default contract "
                             f"({default_contract.path}) only")
        self.controller = controller
        self.config = config if config is not None else EcuConfig()
        self.stiffness = stiffness if stiffness is not None else default_table()
        self.contract = contract if contract is not None else default_contract
        self.contract.require()
        self._params = _Params(controller, self.stiffness, self.config)
        self._s = _ffi.new("ecu_state_t *")
        self._tx = _ffi.new("can_frame_t[]", _lib.ECU_MAX_TX_FRAMES)
        self._n_tx = _ffi.new("size_t *")
        self._rx_buf = _ffi.new("can_frame_t[]", 8)
        self._rx_cap = 8
        self.reset()

    def reset(self) -> None:
        """Power-on state (ecu_init): INIT, cycle 0, nothing received."""
        rc = _lib.ecu_init(self._s, self._params.params)
        if rc != _lib.ECU_OK:
            raise InputError(f"C ECU: {_INIT_ERRORS.get(rc, f'ecu_init returned {rc}')}")
        self._rx: dict[str, RxResult] = {}
        self._rx_cycle = -1  # the cycle whose results self._rx holds (-1: none stepped)

    def __deepcopy__(self, memo: dict[int, Any]) -> CEcuTask:
        new = object.__new__(CEcuTask)
        memo[id(self)] = new
        # immutable or stateless: shared (the C side only reads them)
        new.controller, new.config = self.controller, self.config
        new.stiffness, new.contract, new._params = self.stiffness, self.contract, self._params
        new._s = _ffi.new("ecu_state_t *")
        _ffi.memmove(new._s, self._s, _ffi.sizeof("ecu_state_t"))
        new._tx = _ffi.new("can_frame_t[]", _lib.ECU_MAX_TX_FRAMES)
        new._n_tx = _ffi.new("size_t *")
        new._rx_buf = _ffi.new("can_frame_t[]", self._rx_cap)
        new._rx_cap = self._rx_cap
        new._rx = copy.copy(self._rx)
        new._rx_cycle = self._rx_cycle
        return new

    # ------------------------------------------------------------------ task cycle
    def step(self, rx_frames: Sequence[CanFrame]) -> list[CanFrame]:
        """One 1 ms task cycle; returns the frames to send in this cycle, in order."""
        n = len(rx_frames)
        if n > self._rx_cap:
            self._rx_cap = max(n, 2 * self._rx_cap)
            self._rx_buf = _ffi.new("can_frame_t[]", self._rx_cap)
        buf = self._rx_buf
        for i, frame in enumerate(rx_frames):
            slot = buf[i]
            data = frame.data
            slot.id = frame.arbitration_id
            slot.dlc = len(data)
            _ffi.memmove(slot.data, data, len(data))
        _lib.ecu_step(self._s, buf, n, self._tx, self._n_tx)
        self._rx_cycle = -2  # stale: rebuilt on access
        tx = self._tx
        return [CanFrame(tx[i].id, _ffi.unpack(tx[i].data, tx[i].dlc)) for i in range(self._n_tx[0])]

    # ------------------------------------------------------------------ views
    @property
    def rx(self) -> dict[str, RxResult]:
        """This cycle's receive results per input frame (empty before the first step)."""
        if self._rx_cycle == -2:
            self._rx = {name: self._rx_result(c, name) for c, name in enumerate(RX_NAMES)}
            self._rx_cycle = self.cycle
        return self._rx

    def _rx_result(self, c: int, name: str) -> RxResult:
        ch = self._s.rx[c]
        values = None
        if ch.has_values:
            layout = self.contract.frame(name)
            values = layout.unpack(_ffi.unpack(ch.values_data, layout.dlc))
        return RxResult(name, _E2E_STATUS[ch.status], values, ch.frames, ch.e2e_error != 0,
                        ch.range_error != 0, ch.length_errors, ch.cycles_since_valid,
                        ch.timed_out != 0, ch.rate_error != 0, ())

    @property
    def cycle(self) -> int:
        return int(self._s.cycle)

    @property
    def controller_state(self) -> dict[str, int]:
        """The C controller's state under the Python controller's attribute names
        (``integ_acc`` ...; empty for the table law, which has none)."""
        member, names = _CONTROLLER_STATE[self._params.params.controller]
        if not member:
            return {}
        state = getattr(self._s, member)
        return {name: int(getattr(state, name)) for name in names}

    @property
    def state(self) -> EcuState:
        return EcuState(self._s.state)

    @property
    def force_raw(self) -> int:
        return self._s.force_raw

    @property
    def voltage_raw(self) -> int:
        return self._s.voltage_raw

    @property
    def drive_enable(self) -> int:
        return self._s.drive_enable

    @property
    def saturation_count(self) -> int:
        return self._s.saturation_count

    @property
    def gradient_errors(self) -> int:
        return self._s.gradient_errors

    @property
    def stiffness_errors(self) -> int:
        return self._s.stiffness_errors

    @property
    def stiffness_fail_run(self) -> int:
        return self._s.stiffness_fail_run

    @property
    def force_sensor_failed(self) -> bool:
        return bool(self._s.force_sensor_failed)

    @property
    def fault_latched(self) -> bool:
        return bool(self._s.recovery.latched)

    @property
    def fault_actuator_lost(self) -> bool:
        return bool(self._s.fault_actuator_lost)

    @property
    def force_valid_run(self) -> int:
        return self._s.force_valid_run

    @property
    def force_age_cycles(self) -> int:
        return self._s.force_age_cycles

    @property
    def force_timed_out(self) -> bool:
        return bool(_lib.ecu_force_timed_out(self._s))

    @property
    def driver_status(self) -> DriverStatus:
        return DriverStatus(self._s.driver_status)

    @property
    def driver_watchdog_reports(self) -> int:
        return _lib.ecu_driver_watchdog_reports(self._s)

    def actuator_lost(self) -> bool:
        return bool(_lib.ecu_actuator_lost(self._s))

    def sensors_healthy(self) -> bool:
        return (not self.force_timed_out and not self._s.rx[1].timed_out
                and self.driver_status != DriverStatus.FAULT)

    @property
    def model_force_raw(self) -> int:
        return self._s.model_force_raw

    @property
    def force_estimated(self) -> bool:
        return bool(self._s.force_estimated)

    @property
    def estimated_force_raw(self) -> int:
        return self._s.estimated_force_raw

    @property
    def believed_force_raw(self) -> int:
        return self.estimated_force_raw if self.force_estimated else self.force_raw

    @property
    def spindle_raw(self) -> int:
        return self._s.spindle_raw

    @property
    def estimator_state(self) -> dict[str, int]:
        """The estimator's fields (firmware_model.force_estimator.ForceEstimator's names)."""
        e = self._s.estimator
        return {name: int(getattr(e, name)) for name in ESTIMATOR_FIELDS}

    @property
    def request_last_valid_raw(self) -> int:
        return self._s.request_last_valid_raw

    @property
    def request_in_use_raw(self) -> int:
        return self._s.request_in_use_raw

    @property
    def request_qualified(self) -> bool:
        return bool(self._s.request_qualified)

    @property
    def request_valid_run(self) -> int:
        return self._s.request_valid_run

    @property
    def degraded_cycles(self) -> int:
        return self._s.degraded_cycles

    @property
    def rate_errors(self) -> dict[str, int]:
        """Per input frame: cycles whose frames were dropped by the receive-rate check."""
        return {name: self._s.rx[c].total_rate_errors for c, name in enumerate(RX_NAMES)}

    def status_signals(self) -> dict[str, int]:
        """Raw signals of the ECU_Status frame this cycle would send (computed in C)."""
        st = _ffi.new("ecu_io_status_t *")
        _lib.ecu_status_signals(self._s, st)
        return {name: getattr(st, field) for name, field in _STATUS_FIELDS.items()}
