"""Every ECU controller the C firmware implements is bit-exact with the Python model.

For the table law, the PI (firmware_model/pi_control.py) and fuzzy-rate
(firmware_model/fuzzy_rate.py):

* the bare step, C (pi_control.c, fuzzy_rate.c through the binding's
  ``ecu_c_controller_steps``) against the Python class, output and integral after every
  step, over seeded sequences that saturate the command, hold the integral by clamping,
  run it into its own limit, leave and enter the integral band, reset it (a zero
  request, ``reset()``) and cross zero, for the default constants and their extremes;
* the full task on random faulty traffic (:func:`firmware_model.ecu_c_check.compare_episodes`,
  the controller's state compared as well);
* (the closed loop of every scenario, Python against C, per controller:
  tests/hil/sim/test_closed_loop_ecu_c.py; the node process: tests/hil/run/test_run_ecu_c.py);
* the C checks of the constants accept and refuse exactly where PiGains and
  RateBandDesign do, ``ecu_init`` refuses an unknown controller kind, and the registry's
  C_ECU_CONTROLLERS names exactly the controllers CEcuTask takes.
"""

from __future__ import annotations

import copy
import dataclasses
import random

import numpy as np
import pytest

from firmware_model.controllers import (
    C_ECU_CONTROLLERS,
    ECU_CONTROLLERS,
    make_ecu_controller,
)
from firmware_model.ecu import EcuTask, controller_step
from firmware_model.ecu_c import (
    C_CONTROLLER_KINDS,
    CEcuTask,
    c_ecu_unavailable,
    python_controller_state,
)
from firmware_model.ecu_c_check import compare_episodes, random_episodes
from firmware_model.errors import InputError
from firmware_model.fuzzy_fixed import FixedFuzzyController
from firmware_model.fuzzy_rate import FixedFuzzyRateController, RateBandDesign
from firmware_model.pi_control import FixedPiController, PiGains
from firmware_model.scaling import SUPPLY_LIMIT_RAW

pytestmark = pytest.mark.skipif(c_ecu_unavailable() is not None, reason=str(c_ecu_unavailable()))

INT32_MIN, INT32_MAX = -(1 << 31), (1 << 31) - 1
CONTROLLER_NAMES = sorted(C_ECU_CONTROLLERS)


def _lib():
    from firmware_model._ecu_c import ffi, lib
    return ffi, lib


# ---------------------------------------------------------------------- the bare step
def _sequence(rng: random.Random, n: int, band: int) -> tuple[list[int], list[int], list[int]]:
    """Errors, requests and reset flags: segments of small errors around the band,
    large steps, int32 extremes, sign changes; zero requests and resets now and then."""
    errors, requests, resets = [], [], []
    e = 0
    request = rng.randint(1, 50_000)
    while len(errors) < n:
        kind = rng.choice(("walk", "walk", "step", "extreme", "flip", "ramp"))
        length = rng.randint(5, 400)
        if rng.random() < 0.1:
            request = 0
        elif request == 0 or rng.random() < 0.2:
            request = rng.randint(1, 65_535)
        for _ in range(length):
            if kind == "walk":
                e = max(-3 * band - 50, min(3 * band + 50, e + rng.randint(-40, 40)))
            elif kind == "step":
                e = rng.choice((-1, 1)) * rng.randint(1_000, 70_000)
                kind = "hold"
            elif kind == "extreme":
                e = rng.choice((INT32_MIN, INT32_MAX, -65_536, 65_536, -65_535, 65_535))
            elif kind == "flip":
                e = -e if rng.random() < 0.3 else e
            elif kind == "ramp":
                e += rng.choice((-1, 1)) * rng.randint(0, 300)
            e = max(INT32_MIN, min(INT32_MAX, e))
            errors.append(e)
            requests.append(request)
            resets.append(int(rng.random() < 0.004))
    return errors[:n], requests[:n], resets[:n]


def _python_steps(controller, errors, requests, resets) -> tuple[list[int], list[int]]:
    out, acc = [], []
    for e, r, z in zip(errors, requests, resets):
        if z and hasattr(controller, "reset"):  # the table law has no state to reset
            controller.reset()
        out.append(controller_step(controller, e, r))
        acc.append(getattr(controller, "integ_acc", 0))
    return out, acc


def _c_steps(controller, errors, requests, resets) -> tuple[list[int], list[int]]:
    ffi, lib = _lib()
    task = CEcuTask(controller)  # its params: the controller's kind and constants
    state = ffi.new("ecu_state_t *")
    assert lib.ecu_init(state, task._params.params) == lib.ECU_OK
    n = len(errors)
    e = np.array(errors, dtype=np.int32)
    r = np.array(requests, dtype=np.int32)
    z = np.array(resets, dtype=np.uint8)
    out = np.zeros(n, dtype=np.int32)
    acc = np.zeros(n, dtype=np.int32)
    lib.ecu_c_controller_steps(task._params.params, state, ffi.from_buffer("int32_t[]", e),
                               ffi.from_buffer("int32_t[]", r), ffi.from_buffer("uint8_t[]", z),
                               ffi.from_buffer("int32_t[]", out), ffi.from_buffer("int32_t[]", acc), n)
    return out.tolist(), acc.tolist()


@dataclasses.dataclass
class Coverage:
    """What a sequence exercised (counted on the Python model's trace)."""

    saturated: int = 0  # output at +-SUPPLY_LIMIT_RAW
    clamped: int = 0  # saturated, request and error nonzero, inside the band: integral held
    acc_at_limit: int = 0  # the integral at +-(SUPPLY_LIMIT_RAW << acc_frac)
    outside_band: int = 0  # |e| > band with a nonzero request: integral held
    negative_integrating: int = 0  # e < 0 and the integral moved
    zero_request_resets: int = 0  # a nonzero integral cleared by a zero request
    resets: int = 0  # reset() with a nonzero integral


def _coverage(errors, requests, resets, out, acc, acc_frac, band) -> Coverage:
    cov = Coverage()
    acc_max = SUPPLY_LIMIT_RAW << acc_frac
    prev = 0
    for e, r, z, u, a in zip(errors, requests, resets, out, acc):
        es = max(-65_535, min(65_535, e))
        cov.saturated += abs(u) == SUPPLY_LIMIT_RAW
        cov.acc_at_limit += abs(a) == acc_max
        cov.resets += bool(z and prev)
        cov.zero_request_resets += bool(r == 0 and prev and not z)
        if r and es and abs(es) <= band and abs(u) == SUPPLY_LIMIT_RAW and (u > 0) == (es > 0):
            cov.clamped += a == prev
        if r and abs(es) > band:
            cov.outside_band += a == prev
        cov.negative_integrating += es < 0 and a != prev and r != 0 and not z
        prev = a
    return cov


def _assert_bare_steps_equal(controller, errors, requests, resets) -> tuple[list[int], list[int]]:
    want_out, want_acc = _python_steps(controller, errors, requests, resets)
    got_out, got_acc = _c_steps(controller, errors, requests, resets)
    for i, (a, b, c, d) in enumerate(zip(want_out, got_out, want_acc, got_acc)):
        assert (a, c) == (b, d), (f"step {i} (e={errors[i]}, request={requests[i]}, reset={resets[i]}): "
                                  f"Python voltage {a} integral {c}, C voltage {b} integral {d}")
    return want_out, want_acc


PI_GAINS = [PiGains(), PiGains(kp_num=0, kp_shift=0, ki_num=1023, acc_frac=16),
            PiGains(kp_num=1023, kp_shift=16, ki_num=1, acc_frac=0), PiGains(kp_num=7, kp_shift=0, ki_num=300,
                                                                             acc_frac=5)]


@pytest.mark.parametrize("gains", PI_GAINS, ids=lambda g: f"kp{g.kp_num}s{g.kp_shift}ki{g.ki_num}a{g.acc_frac}")
def test_pi_bare_step_equals_python(gains: PiGains) -> None:
    rng = random.Random(hash((gains.kp_num, gains.ki_num, gains.acc_frac)) & 0xFFFF)
    # the walks stay mostly inside the P term's linear range (|Kp e| < 20 V)
    linear = SUPPLY_LIMIT_RAW * (1 << gains.kp_shift) // max(gains.kp_num, 1)
    errors, requests, resets = _sequence(rng, 30_000, min(1000, linear // 3 + 10))
    out, acc = _assert_bare_steps_equal(FixedPiController(gains), errors, requests, resets)
    cov = _coverage(errors, requests, resets, out, acc, gains.acc_frac, band=1 << 40)
    assert cov.saturated > 100 and cov.negative_integrating > 100 and cov.zero_request_resets > 0, cov
    assert cov.resets > 0, cov
    if gains.ki_num:
        assert cov.clamped > 10, cov
    if gains.kp_num == 0:  # no P term: the integral alone reaches its own limit
        assert cov.acc_at_limit > 10, cov


RATE_DESIGNS = [RateBandDesign(), RateBandDesign(rate_shift=0, band_n=4096, ki_shift=12, acc_frac=16),
                RateBandDesign(rate_shift=4, band_n=0, ki_shift=0, acc_frac=0),
                RateBandDesign(rate_shift=2, band_n=100, ki_shift=12, acc_frac=3)]


@pytest.mark.parametrize("design", RATE_DESIGNS,
                         ids=lambda d: f"r{d.rate_shift}b{d.band_n}k{d.ki_shift}a{d.acc_frac}")
def test_fuzzy_rate_bare_step_equals_python(design: RateBandDesign) -> None:
    rng = random.Random(design.band_n * 31 + design.ki_shift)
    errors, requests, resets = _sequence(rng, 30_000, max(design.band_n, 50))
    ctl = FixedFuzzyRateController(design)
    out, acc = _assert_bare_steps_equal(ctl, errors, requests, resets)
    cov = _coverage(errors, requests, resets, out, acc, design.acc_frac, design.band_n)
    assert cov.saturated > 100 and cov.outside_band > 1000, cov
    if design.band_n:
        assert cov.negative_integrating > 100 and cov.zero_request_resets > 0 and cov.resets > 0, cov
        assert cov.clamped > 0 or cov.acc_at_limit > 0, cov
    if design.band_n == 100:  # a fast integral in a narrow band: at its limit, and clamped
        assert cov.acc_at_limit > 10 and cov.clamped > 0, cov


def test_fuzzy_rate_first_step_after_reset_has_no_change_of_error() -> None:
    """After reset() the prediction uses no previous error (have_prev = 0), in C too; the
    table map changes with the previous error, so the step below is sensitive to it."""
    errors = [3000, -200, -200, 5000, 100]
    requests = [1000] * 5
    resets = [0, 0, 1, 0, 1]
    ctl = FixedFuzzyRateController()
    out, _acc = _assert_bare_steps_equal(ctl, errors, requests, resets)
    fresh = FixedFuzzyRateController()
    assert out[2] == fresh.step(-200, 1000)  # as the first step of a fresh controller
    assert out[1] != out[2]  # ... which differs from the same error after a change


def test_table_law_through_the_same_loop_equals_python() -> None:
    rng = random.Random(5)
    errors, requests, resets = _sequence(rng, 5_000, 500)
    _assert_bare_steps_equal(FixedFuzzyController.load(), errors, requests, resets)


# ---------------------------------------------------------------------- the full task
@pytest.mark.parametrize("name", CONTROLLER_NAMES)
def test_full_task_on_random_traffic_is_bit_exact(name: str) -> None:
    cycles = running = 0
    voltages: set[int] = set()
    for seed in (21, 22, 23):
        rng = random.Random(seed)
        result = compare_episodes(random_episodes(rng, 2_000), seed=rng.getrandbits(32),
                                  controller=make_ecu_controller(name))
        assert result.mismatches == 0, result.first
        cycles += result.cycles
        running += result.running_cycles
        voltages |= result.voltages
    assert cycles == 6_000
    assert running > 500 and len(voltages) > 10, (running, sorted(voltages))


@pytest.mark.parametrize("name", ["pi", "fuzzy-rate"])
def test_the_controller_state_is_compared_and_deepcopy_carries_it(name: str) -> None:
    """A task with a nonzero integral: CEcuTask's controller_state equals the Python
    controller's; a deepcopy continues identically and independently."""
    from firmware_model.com_contract import load_contract
    from firmware_model.ecu_c_check import Episode, Traffic
    from firmware_model.stiffness_table import default_table

    controller = make_ecu_controller(name)
    py, c = EcuTask(controller), CEcuTask(controller)
    traffic = Traffic(load_contract(), default_table(), seed=4)
    frames_seen = []
    for frames, _reset in traffic.cycles(Episode("normal", 400, 1)):
        py.step(frames)
        c.step(frames)
        frames_seen.append(frames)
    assert c.controller_state == python_controller_state(controller)
    assert c.controller_state["integ_acc"] != 0
    twin = copy.deepcopy(c)
    assert twin.controller_state == c.controller_state
    more = [frames for frames, _ in traffic.cycles(Episode("request_change", 200, 9))]
    outs = [c.step(f) for f in more]
    assert [twin.step(f) for f in more] == outs
    assert [py.step(f) for f in more] == outs
    assert twin.controller_state == c.controller_state == python_controller_state(controller)
    twin.reset()
    assert twin.controller_state["integ_acc"] == 0 and c.controller_state["integ_acc"] != 0


# ---------------------------------------------------------------------- checks and registry
def _accepts(make, **changes: int) -> bool:
    try:
        make(**changes)
    except ValueError:
        return False
    return True


def test_the_c_constant_checks_are_the_python_ones() -> None:
    ffi, lib = _lib()

    def c_pi(**changes: int) -> bool:
        g = ffi.new("pi_gains_t *")
        for k, v in {**dataclasses.asdict(PiGains()), **changes}.items():
            setattr(g, k, v)
        return lib.pi_gains_check(g) == 0

    def c_rate(**changes: int) -> bool:
        d = ffi.new("fuzzy_rate_design_t *")
        for k, v in {**dataclasses.asdict(RateBandDesign()), **changes}.items():
            setattr(d, k, v)
        return lib.fuzzy_rate_design_check(d) == 0

    verdicts = set()
    for make, c_check, bounds in ((PiGains, c_pi, {"kp_num": 1023, "kp_shift": 16, "ki_num": 1023, "acc_frac": 16}),
                                  (RateBandDesign, c_rate,
                                   {"rate_shift": 4, "band_n": 4096, "ki_shift": 12, "acc_frac": 16})):
        for name, hi in bounds.items():
            for value in (0, 1, hi, hi + 1):
                verdict = _accepts(make, **{name: value})
                assert c_check(**{name: value}) == verdict, (make.__name__, name, value)
                verdicts.add(verdict)
    assert verdicts == {True, False}
    assert lib.pi_gains_check(ffi.NULL) == -1 and lib.fuzzy_rate_design_check(ffi.NULL) == -1


def test_ecu_init_checks_the_controller_kind_and_constants() -> None:
    ffi, lib = _lib()
    state = ffi.new("ecu_state_t *")
    pi_task = CEcuTask(FixedPiController())
    params = pi_task._params.params
    assert params.controller == lib.ECU_CONTROLLER_PI and params.fuzzy == ffi.NULL  # no table needed
    assert lib.ecu_init(state, params) == lib.ECU_OK
    bad = ffi.new("ecu_params_t *")
    ffi.memmove(bad, params, ffi.sizeof("ecu_params_t"))
    bad.controller = 3
    assert lib.ecu_init(state, bad) == lib.ECU_ERR_CONTROLLER
    bad.controller = lib.ECU_CONTROLLER_PI
    bad.pi.kp_num = 1024
    assert lib.ecu_init(state, bad) == lib.ECU_ERR_CONTROLLER
    bad.controller = lib.ECU_CONTROLLER_FUZZY  # the table law without its table
    assert lib.ecu_init(state, bad) == lib.ECU_ERR_FUZZY
    rate_task = CEcuTask(FixedFuzzyRateController())  # owns the tables the params point to
    ffi.memmove(bad, rate_task._params.params, ffi.sizeof("ecu_params_t"))
    assert lib.ecu_init(state, bad) == lib.ECU_OK
    bad.fuzzy_rate.rate_shift = 5
    assert lib.ecu_init(state, bad) == lib.ECU_ERR_CONTROLLER


def test_cecutask_copies_the_constants_and_refuses_other_controllers() -> None:
    gains = PiGains(kp_num=9, kp_shift=2, ki_num=77, acc_frac=11)
    p = CEcuTask(FixedPiController(gains))._params.params
    assert (p.pi.kp_num, p.pi.kp_shift, p.pi.ki_num, p.pi.acc_frac) == (9, 2, 77, 11)
    design = RateBandDesign(rate_shift=3, band_n=700, ki_shift=5, acc_frac=9)
    p = CEcuTask(FixedFuzzyRateController(design))._params.params
    assert (p.fuzzy_rate.rate_shift, p.fuzzy_rate.band_n, p.fuzzy_rate.ki_shift,
            p.fuzzy_rate.acc_frac) == (3, 700, 5, 9)

    class Tweaked(FixedPiController):  # a subclass may change the law: not the C one
        def step(self, force_error_raw: int, request_raw: int) -> int:
            return 0

    with pytest.raises(InputError, match="table controller, the PI and fuzzy-rate only"):
        CEcuTask(Tweaked())
    with pytest.raises(InputError, match="fuzzy-rate only"):
        CEcuTask(FixedFuzzyRateController(table_controller=Tweaked()))  # type: ignore[arg-type]


def test_c_ecu_controllers_are_exactly_those_cecutask_takes() -> None:
    """The registry's C list agrees with CEcuTask for every registered controller (so a
    controller added to the registry without a C twin is refused with --ecu c)."""
    assert {"fuzzy", "pi", "fuzzy-rate"} <= set(C_ECU_CONTROLLERS) <= set(ECU_CONTROLLERS)
    _ffi, lib = _lib()
    for name in ECU_CONTROLLERS:
        kind = C_CONTROLLER_KINDS.get(type(make_ecu_controller(name)))
        assert (kind is not None) == (name in C_ECU_CONTROLLERS), name
        if kind is not None:  # the registry's ecu.h macro is the kind CEcuTask gives the C
            assert getattr(lib, C_ECU_CONTROLLERS[name]) == kind, name
