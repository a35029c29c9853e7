"""Parameter sets the integrator can run: the physics check of a plant parameter set.

A set can pass every type and sign check of :mod:`plant.params` and still be one the
fixed-step RK4 cannot integrate at the 1 ms control period (a caliper mass of 1e-6 kg
makes a mode of 6.5e9 1/s). :func:`check_physics` refuses a set whose fastest
linearised mode needs more than ``plant.integrator.MAX_STEPS_PER_PERIOD`` RK4 steps
per period (``plant.integrator.check_step``), or whose linearisation overflows, with
one line naming the key to blame (of the keys that differ from the default set, the
one whose reset lowers the fastest mode most) and the key it forms the mode with.
:func:`load_checked_params` is :func:`plant.params.load_params` followed by it: what
every command that takes ``--params`` uses. :class:`plant.corner.BrakeCorner` checks
every set it is given, however it was built.
"""

from __future__ import annotations

import dataclasses
import functools
import math
from pathlib import Path

from firmware_model.errors import InputError
from plant.integrator import MAX_STEPS_PER_PERIOD, StepCheck, check_step, max_stable_rate_per_s
from plant.params import DEFAULT_PARAMS_PATH, FIELD_NAMES, PlantParams, load_params


#: |d ln|lambda| / d ln p| below which a key is not named as the partner of the blamed one
_PARTNER_MIN_SENSITIVITY = 0.2
_SENSITIVITY_STEP = 1e-3      # relative change of a value for its sensitivity (-)


@functools.lru_cache(maxsize=1)
def _default_values() -> dict[str, float]:
    """The packaged default set's values (type-checked, not physics-checked)."""
    params = load_params(DEFAULT_PARAMS_PATH)
    return {name: getattr(params, name) for name in FIELD_NAMES}


def _deviation(value: float, default: float) -> float:
    """How far a value is from the default, |ln(value / default)| (inf from/to 0)."""
    if value == default:
        return 0.0
    if value <= 0.0 or default <= 0.0:
        return math.inf
    return abs(math.log(value) - math.log(default))


def _blame(params: PlantParams) -> str:
    """The key that drives the refused fastest mode: of the keys that differ from the
    default set, the one whose reset to its default value lowers max|lambda| most
    (ties: the one farthest from its default)."""
    defaults = _default_values()
    best: tuple[float, float, str] | None = None
    for name in FIELD_NAMES:
        value = getattr(params, name)
        if value == defaults[name]:
            continue
        rate = check_step(dataclasses.replace(params, **{name: defaults[name]})).rate_per_s
        score = (rate, -_deviation(value, defaults[name]), name)
        if best is None or score[:2] < best[:2]:
            best = score
    if best is not None:
        return best[2]
    partner = _partner(params, "", check_step(params))
    return partner if partner is not None else FIELD_NAMES[0]


def _partner(params: PlantParams, key: str, check: StepCheck) -> str | None:
    """The key other than ``key`` that the fastest mode is most sensitive to (largest
    |d ln|lambda| / d ln p| at the mode's operating point), None below
    ``_PARTNER_MIN_SENSITIVITY`` or when the mode is not finite."""
    if not math.isfinite(check.rate_per_s) or check.rate_per_s <= 0.0:
        return None
    best, best_s = None, _PARTNER_MIN_SENSITIVITY
    for name in FIELD_NAMES:
        value = getattr(params, name)
        if name == key or value <= 0.0:
            continue
        trial = dataclasses.replace(params, **{name: value * (1.0 + _SENSITIVITY_STEP)})
        rate = check_step(trial, points=(check.point,)).rate_per_s
        if not (math.isfinite(rate) and rate > 0.0):
            continue
        sensitivity = abs(math.log(rate / check.rate_per_s) / math.log1p(_SENSITIVITY_STEP))
        if sensitivity > best_s:
            best, best_s = name, sensitivity
    return best


def _where(name: str) -> str:
    """``[section] key`` of a field, as the messages name it."""
    section = PlantParams.__dataclass_fields__[name].metadata["section"]
    return f"[{section}] {name}"


def check_physics(params: PlantParams, source: str) -> None:
    """Raise InputError unless the integrator can run ``params`` at the control period.

    The check is ``plant.integrator.check_step``: the RK4 step of the fastest
    linearised mode (``choose_step_s``) must divide the 1 ms period into at most
    ``MAX_STEPS_PER_PERIOD`` steps. The one-line message names the key to blame
    (:func:`_blame`), the key it forms the mode with, the mode (1/s) and the steps.
    """
    check = check_step(params)
    if check.ok:
        return
    key = _blame(params)
    blamed = f"{source}: {_where(key)} = {getattr(params, key)!r}"
    if not math.isfinite(check.rate_per_s):
        raise InputError(f"{blamed}: overflows the linearised model (non-finite Jacobian); "
                         "the set cannot be integrated")
    partner = _partner(params, key, check)
    with_partner = "" if partner is None else f" (with {_where(partner)} = {getattr(params, partner)!r})"
    raise InputError(
        f"{blamed}{with_partner}: makes a mode of |lambda| = {check.rate_per_s:.3g} 1/s that "
        f"needs {check.steps:.3g} RK4 steps per {1e3 * check.period_s:g} ms control period; "
        f"at most {MAX_STEPS_PER_PERIOD} (|lambda| <= {max_stable_rate_per_s():.3g} 1/s)")


def load_checked_params(path: str | Path | None = None) -> PlantParams:
    """:func:`plant.params.load_params` (default: the packaged set), then
    :func:`check_physics` with the file as the source of the message."""
    params = load_params(path)
    check_physics(params, str(Path(path) if path is not None else DEFAULT_PARAMS_PATH))
    return params
