"""The ECU task's implementations by name: the Python integer model and the C firmware.

``python`` is :class:`firmware_model.ecu.EcuTask`, the executable specification;
``c`` is :class:`firmware_model.ecu_c.CEcuTask`, the C99 sources of firmware_model/c/
through their cffi module, bit-exact with it (tests/firmware_model/test_ecu_c_*). Both
take ``(controller, config, contract, stiffness)`` and step one 1 ms task cycle per
``step(rx_frames)``. Every command that runs an ECU selects one by this name
(``--impl`` / ``--ecu``); :func:`check_ecu_impl` refuses an unknown name, or ``c``
where the module was not built (no C compiler at install), in one line before any work.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

from firmware_model.errors import InputError


def _python(*args: Any, **kwargs: Any) -> Any:
    from firmware_model.ecu import EcuTask

    return EcuTask(*args, **kwargs)


def _c(*args: Any, **kwargs: Any) -> Any:
    from firmware_model.ecu_c import CEcuTask

    return CEcuTask(*args, **kwargs)


#: implementation name -> factory(controller, config=None, contract=None, stiffness=None)
ECU_IMPLS: dict[str, Callable[..., Any]] = {"python": _python, "c": _c}
DEFAULT_ECU_IMPL = "python"


def ecu_impl_unavailable(name: str) -> str | None:
    """None when implementation ``name`` can run here, else why not (one line)."""
    if name not in ECU_IMPLS:
        return f"unknown ECU implementation {name!r} (known: {', '.join(ECU_IMPLS)})"
    if name == "c":
        from firmware_model.ecu_c import c_ecu_unavailable

        return c_ecu_unavailable()
    return None


def check_ecu_impl(name: str, flag: str = "--impl") -> None:
    """InputError naming ``flag`` when implementation ``name`` cannot run here."""
    reason = ecu_impl_unavailable(name)
    if reason is not None:
        raise InputError(f"{flag} {name}: {reason}")


def make_ecu_task(name: str, *args: Any, **kwargs: Any) -> Any:
    """A fresh ECU task of implementation ``name`` (arguments as :class:`EcuTask`)."""
    check_ecu_impl(name)
    return ECU_IMPLS[name](*args, **kwargs)
