"""Discovery of pluggable modules by name: a registry, not an if-chain.

A package such as :mod:`hil.commands` holds one module per entry. Each module
defines ``NAME`` (the word typed on the command line), ``HELP`` (one line),
``add_arguments(parser)`` and ``run(args) -> int``. Modules are found with
:func:`pkgutil.iter_modules`, so adding a command is adding a file. Other distributions
(and the benchmark tree, :mod:`bench`) add modules of the same shape through an entry
point group: ``name = "package.module"`` under ``[project.entry-points."GROUP"]``.

Start-up cost: building the parser imports every module, but calls a module's
``add_arguments`` only when its name is the one on the command line
(:class:`LazySubParsers`). So ``NAME``, ``HELP`` and ``DESCRIPTION`` must be cheap
(no heavy imports at a module's top level); ``add_arguments`` imports what its
choices need and ``run`` the rest.
"""

from __future__ import annotations

import argparse
import importlib
import pkgutil
from collections.abc import Callable, Sequence
from types import ModuleType
from typing import Any

Handler = Callable[[argparse.Namespace], int]


def discover(package: str, group: str | None = None) -> dict[str, ModuleType]:
    """Import every public module of ``package`` that defines ``NAME``, then every module
    an entry point of ``group`` names; key by ``NAME``."""
    pkg = importlib.import_module(package)
    modules = [importlib.import_module(f"{package}.{info.name}")
               for info in sorted(pkgutil.iter_modules(pkg.__path__), key=lambda i: i.name)
               if not info.name.startswith("_")]
    if group is not None:
        from importlib.metadata import entry_points

        modules += [ep.load() for ep in sorted(entry_points(group=group), key=lambda e: e.name)]
    found: dict[str, ModuleType] = {}
    for module in modules:
        name = getattr(module, "NAME", None)
        if name is None:
            continue
        if name in found:
            raise RuntimeError(f"{package}: two modules register {name!r}")
        found[name] = module
    return found


class LazySubParsers(argparse._SubParsersAction):  # noqa: SLF001 - argparse's hook
    """Subparsers whose arguments are added when their command is chosen.

    ``add_parser(..., populate=f)`` keeps ``f(child)`` until the child is needed: when
    its name is parsed (then it runs first), or on :meth:`populate_all`.
    """

    def __init__(self, *args: Any, **kwargs: Any) -> None:
        super().__init__(*args, **kwargs)
        self._pending: dict[str, Callable[[], None]] = {}

    def add_parser(self, name: str, **kwargs: Any) -> argparse.ArgumentParser:  # type: ignore[override]
        populate = kwargs.pop("populate", None)
        child = super().add_parser(name, **kwargs)
        if populate is not None:
            self._pending[name] = lambda: populate(child)
        return child

    def populate(self, name: str) -> None:
        """Add the arguments of command ``name`` now (once)."""
        pending = self._pending.pop(name, None)
        if pending is not None:
            pending()

    def populate_all(self) -> None:
        """Add every command's arguments (for tools that walk the whole parser)."""
        for name in list(self._pending):
            self.populate(name)

    def __call__(self, parser: argparse.ArgumentParser, namespace: argparse.Namespace,
                 values: Sequence[Any], option_string: str | None = None) -> None:
        if values:
            self.populate(values[0])
        super().__call__(parser, namespace, values, option_string)


def add_subcommands(
    parser: argparse.ArgumentParser, package: str, dest: str, group: str | None = None,
    wrap: Callable[[ModuleType], Handler] | None = None,
) -> dict[str, ModuleType]:
    """Add one subparser per module of ``package``; each sets ``args.handler``
    (``module.run``, or ``wrap(module)`` when given).

    Child parsers are of the parent's class (argparse's default), so they inherit
    its one-line error behaviour; their arguments come when needed (:class:`LazySubParsers`).
    """
    modules = discover(package, group)
    sub = parser.add_subparsers(dest=dest, metavar="{" + ",".join(modules) + "}",
                                action=LazySubParsers)
    sub.required = True
    for name, module in modules.items():
        child = sub.add_parser(
            name,
            help=module.HELP,
            description=getattr(module, "DESCRIPTION", module.HELP),
            formatter_class=argparse.RawDescriptionHelpFormatter,
            populate=module.add_arguments,
        )
        child.set_defaults(handler=module.run if wrap is None else wrap(module))
    return modules
