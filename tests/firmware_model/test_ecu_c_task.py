"""CEcuTask, the C ECU behind EcuTask's interface: its parameters are the Python
model's, the codec's range check is FrameLayout's, clones are independent, and what
the C build does not support is refused with an InputError."""

from __future__ import annotations

import copy
import dataclasses
from collections import Counter
from pathlib import Path

import pytest

from firmware_model import c_gen
from firmware_model.com import TxChannel
from firmware_model.controllers import C_ECU_CONTROLLERS, DEFAULT_CONTROLLER
from firmware_model.com_contract import (
    CORNER_CLAMP_FORCE,
    CORNER_MOTOR_STATE,
    DEFAULT_DBC_PATH,
    VCU_BRAKE_REQUEST,
    EcuState,
    load_contract,
)
from firmware_model.ecu import EcuTask
from firmware_model.ecu_c import NOT_BUILT, CEcuTask, c_ecu_unavailable
from firmware_model.ecu_config import EcuConfig
from firmware_model.errors import InputError
from firmware_model.fuzzy_fixed import FixedFuzzyController
from firmware_model.fuzzy_rate import RateBandDesign
from firmware_model.pi_control import PiGains
from firmware_model.stiffness_table import StiffnessTable, default_table

pytestmark = pytest.mark.skipif(c_ecu_unavailable() is not None, reason=str(c_ecu_unavailable()))

CONTRACT = load_contract()


def _lib():
    from firmware_model._ecu_c import ffi, lib
    return ffi, lib


def _healthy_cycle(tx: dict[str, TxChannel], k: int, force_n: int, request_n: int) -> list:
    table = default_table()
    spindle = next(z for z in range(table.origin_raw, table.end_raw + 1) if table.force_raw(z) >= force_n)
    frames = [tx[CORNER_CLAMP_FORCE].frame({"ClampForce_Measured": force_n})]
    if k % 10 == 0:
        frames.append(tx[CORNER_MOTOR_STATE].frame({"MotorState_DriverStatus": 1, "MotorState_SpindlePos": spindle}))
        frames.append(tx[VCU_BRAKE_REQUEST].frame({"BrakeRequest_ClampForce": request_n}))
    return frames


def _senders() -> dict[str, TxChannel]:
    return {n: TxChannel(CONTRACT.frame(n)) for n in (CORNER_CLAMP_FORCE, CORNER_MOTOR_STATE, VCU_BRAKE_REQUEST)}


def test_the_module_is_built() -> None:
    assert c_ecu_unavailable() is None
    assert "pip install -e ." in NOT_BUILT  # the reason a missing build gives names the fix


def test_default_params_are_the_python_artifacts() -> None:
    ffi, lib = _lib()
    p = lib.ECU_DEFAULT_PARAMS
    cfg = EcuConfig()
    assert {f.name: getattr(p.config, f.name) for f in dataclasses.fields(cfg)} == dataclasses.asdict(cfg)
    fuzzy = c_gen.default_fuzzy_table()
    assert [p.fuzzy.values[i] for i in range(p.fuzzy.n_values)] == list(fuzzy.values)
    assert (p.fuzzy.input_min_raw, p.fuzzy.input_max_raw, p.fuzzy.split_raw, p.fuzzy.fine_log2,
            p.fuzzy.spacing_log2, p.fuzzy.frac_bits, bool(p.fuzzy.fold_odd)) == (
        fuzzy.input_min_raw, fuzzy.input_max_raw, fuzzy.split_raw, fuzzy.fine_log2,
        fuzzy.spacing_log2, fuzzy.frac_bits, fuzzy.fold_odd)
    stiff = default_table()
    assert [p.stiffness.values[i] for i in range(p.stiffness.n_values)] == list(stiff.values)
    assert (p.stiffness.origin_raw, p.stiffness.spacing_log2) == (stiff.origin_raw, stiff.spacing_log2)
    # the ECU's default controller; every controller's constants are their Python defaults
    assert p.controller == getattr(lib, C_ECU_CONTROLLERS[DEFAULT_CONTROLLER]) == lib.ECU_CONTROLLER_FUZZY_RATE
    assert {f.name: getattr(p.pi, f.name) for f in dataclasses.fields(PiGains)} == dataclasses.asdict(PiGains())
    assert ({f.name: getattr(p.fuzzy_rate, f.name) for f in dataclasses.fields(RateBandDesign)}
            == dataclasses.asdict(RateBandDesign()))
    state = ffi.new("ecu_state_t *")
    assert lib.ecu_init(state, lib.ecu_c_default_params()) == lib.ECU_OK
    assert lib.ecu_init(state, ffi.NULL) == lib.ECU_ERR_NULL


def test_codec_range_checks_equal_the_dbc_ranges_of_framelayout() -> None:
    """Every signal's generated *_is_in_range over its whole bit field equals
    SignalLayout.is_valid (the DBC's [min|max] on raw values, FrameLayout.out_of_range)."""
    from cantools.database.can.c_source import camel_to_snake_case

    _ffi, lib = _lib()
    checked = 0
    for layout in CONTRACT.frames:
        msg = camel_to_snake_case(layout.name)
        for sig in layout.signals:
            fn = getattr(lib, f"emb_{msg}_{camel_to_snake_case(sig.name)}_is_in_range")
            for raw in range(sig.raw_min, sig.raw_max + 1):
                assert bool(fn(raw)) == sig.is_valid(raw), f"{layout.name}.{sig.name} at raw {raw}"
            checked += 1
    assert checked == sum(len(f.signals) for f in CONTRACT.frames)


def test_clones_are_independent_and_equal() -> None:
    tx = _senders()
    task = CEcuTask()
    for k in range(40):
        task.step(_healthy_cycle(tx, k, 5_000, 8_000))
    assert task.state == EcuState.ACTIVE
    clone = copy.deepcopy(task)
    assert clone.cycle == task.cycle and clone.rx == task.rx
    tx_a, tx_b = copy.deepcopy(tx), copy.deepcopy(tx)
    a = [task.step(_healthy_cycle(tx_a, k, 5_000, 8_000)) for k in range(40, 60)]
    b = [clone.step(_healthy_cycle(tx_b, k, 5_000, 8_000)) for k in range(40, 60)]
    assert a == b
    for _ in range(40):  # the clone loses its inputs, the original does not notice
        clone.step([])
    assert clone.state == EcuState.FAULT and task.state == EcuState.ACTIVE


def test_views_match_the_python_task_and_the_harness_counts_rx() -> None:
    from hil.nodes.base import count_rx_checks

    tx_py, tx_c = _senders(), _senders()
    ctl = FixedFuzzyController.load()
    py, c = EcuTask(ctl), CEcuTask(ctl)
    assert py.rx == c.rx == {}
    counts_py: dict[str, Counter[str]] = {}
    counts_c: dict[str, Counter[str]] = {}
    for k in range(120):
        force = 2_000 + 10 * k
        assert py.step(_healthy_cycle(tx_py, k, force, 9_000)) == c.step(_healthy_cycle(tx_c, k, force, 9_000))
        assert py.status_signals() == c.status_signals()
        for name, res in py.rx.items():
            count_rx_checks(counts_py.setdefault(name, Counter()), res)
            count_rx_checks(counts_c.setdefault(name, Counter()), c.rx[name])
    assert counts_py == counts_c and counts_py[CORNER_CLAMP_FORCE]["valid_frames"] == 120
    assert (py.state, py.force_raw, py.voltage_raw, py.drive_enable) == (c.state, c.force_raw, c.voltage_raw,
                                                                         c.drive_enable)
    assert c.voltage_raw != 0 and c.state == EcuState.ACTIVE


def test_a_different_contract_is_refused(tmp_path: Path) -> None:
    text = Path(DEFAULT_DBC_PATH).read_text()
    dbc = tmp_path / "other.dbc"
    dbc.write_text(text.replace('BA_ "GenMsgCycleTime" BO_ 192 10;', 'BA_ "GenMsgCycleTime" BO_ 192 20;'))
    other = load_contract(dbc)
    EcuTask(FixedFuzzyController.load(), contract=other)  # the Python model takes it
    with pytest.raises(InputError, match="default contract"):
        CEcuTask(contract=other)
    CEcuTask(contract=load_contract())  # the default one, passed explicitly, is fine


def test_unsupported_parameters_are_refused() -> None:
    with pytest.raises(InputError, match="uint32"):
        CEcuTask(config=EcuConfig(degraded_hold_cycles=1 << 40))
    decreasing = StiffnessTable(3696, 4, (0, 500, 400, 900), "x")
    EcuTask(FixedFuzzyController.load(), stiffness=decreasing)  # not checked by the Python task
    with pytest.raises(InputError, match="stiffness table"):
        CEcuTask(stiffness=decreasing)

    class Proportional:
        def step(self, e: int) -> int:
            return e // 4

    with pytest.raises(InputError, match="table controller"):
        CEcuTask(controller=Proportional())  # type: ignore[arg-type]


def test_the_c_calibration_check_is_ecuconfigs() -> None:
    """ecu_config_check accepts and refuses at the same bounds as EcuConfig (each
    bounded field at its maximum and one above, every field at 1 and 0)."""
    from firmware_model.ecu_config import _MAX

    ffi, lib = _lib()

    def c_accepts(**changes: int) -> bool:
        cfg = ffi.new("ecu_config_t *")
        for name, value in {**dataclasses.asdict(EcuConfig()), **changes}.items():
            setattr(cfg, name, value)
        return lib.ecu_config_check(cfg) == lib.ECU_OK

    def py_accepts(**changes: int) -> bool:
        try:
            EcuConfig(**changes)
        except InputError:
            return False
        return True

    cases = [{name: bound} for name, bound in _MAX.items()] + [{name: bound + 1} for name, bound in _MAX.items()]
    cases += [{f.name: v} for f in dataclasses.fields(EcuConfig) for v in (0, 1)]
    cases += [{"driver_watchdog_fault_frames": 5, "driver_watchdog_window_frames": 4},
              {"fault_retry_limit": 1}]
    verdicts = set()
    for case in cases:
        verdict = py_accepts(**case)
        assert c_accepts(**case) == verdict, case
        verdicts.add(verdict)
    assert verdicts == {True, False}
