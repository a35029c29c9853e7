"""The ECU's integer controllers by name (the registry `emb-hil run --controller` uses).

Each factory takes the fuzzy table path of the run (None: the packaged table; the
controllers built on the paper's map use it) and returns a fresh controller speaking
the raw protocol of :class:`firmware_model.ecu.RawController`. ``fuzzy`` is the
paper's single-input table law, kept as the baseline; the ECU's default is
:data:`DEFAULT_CONTROLLER`, ``fuzzy-rate`` (the paper's table 2 ms ahead plus a
band-limited integral, :mod:`firmware_model.fuzzy_rate`): of the family it is the one
closest to the full-voltage bound on the scenarios and the perturbed plants with no
steady-state error (`emb-hil compare`; README). The C firmware
(:mod:`firmware_model.ecu_c`) runs those in :data:`C_ECU_CONTROLLERS`.
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

from firmware_model.errors import InputError

#: the ECU's controller when none is named: every run, node, replay, check and the
#: C firmware's default parameters (ECU_DEFAULT_PARAMS, generated from this name)
DEFAULT_CONTROLLER = "fuzzy-rate"


def _fuzzy(tables_path: Path | None):  # noqa: ANN202 - FixedFuzzyController
    from firmware_model.fuzzy_fixed import FixedFuzzyController

    return FixedFuzzyController.load(tables_path)


def _pi(_tables_path: Path | None):  # noqa: ANN202 - FixedPiController
    from firmware_model.pi_control import FixedPiController

    return FixedPiController()


def _fuzzy_rate(tables_path: Path | None):  # noqa: ANN202 - FixedFuzzyRateController
    from firmware_model.fuzzy_fixed import FixedFuzzyController
    from firmware_model.fuzzy_rate import FixedFuzzyRateController

    return FixedFuzzyRateController(table_controller=FixedFuzzyController.load(tables_path))


def _fuzzy_pi(_tables_path: Path | None):  # noqa: ANN202 - FixedFuzzyPiController
    from firmware_model.fuzzy_pi import FixedFuzzyPiController

    return FixedFuzzyPiController.load()


#: controller name -> factory(tables_path) of the integer ECU controller
ECU_CONTROLLERS: dict[str, Callable[[Path | None], object]] = {
    "fuzzy": _fuzzy,
    "pi": _pi,
    "fuzzy-rate": _fuzzy_rate,
    "fuzzy-pi": _fuzzy_pi,  # two-input fuzzy PI, its own 2-D table (firmware_model.fuzzy_pi)
}
#: the controllers the C firmware implements -> their ecu.h ECU_CONTROLLER_* macro
C_ECU_CONTROLLERS: dict[str, str] = {
    "fuzzy": "ECU_CONTROLLER_FUZZY",
    "pi": "ECU_CONTROLLER_PI",
    "fuzzy-rate": "ECU_CONTROLLER_FUZZY_RATE",
}


def check_controller(name: str, ecu_impl: str = "python", flag: str = "--controller") -> None:
    """InputError (one line) for an unknown name, or one the ECU ``ecu_impl`` lacks."""
    if name not in ECU_CONTROLLERS:
        raise InputError(f"{flag} {name!r}: unknown ECU controller "
                         f"(known: {', '.join(ECU_CONTROLLERS)})")
    if ecu_impl == "c" and name not in C_ECU_CONTROLLERS:
        raise InputError(f"{flag} {name}: not in the C ECU, which runs "
                         f"{', '.join(sorted(C_ECU_CONTROLLERS))}; use --ecu python")


def make_ecu_controller(name: str = DEFAULT_CONTROLLER,
                        tables_path: Path | None = None):  # noqa: ANN201
    """A fresh integer controller registered as ``name`` (default: the ECU's default;
    InputError if unknown)."""
    check_controller(name)
    return ECU_CONTROLLERS[name](tables_path)
