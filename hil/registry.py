"""Discovery of pluggable modules by name: a registry, not an if-chain.

A package such as :mod:`hil.commands` holds one module per entry. Each module
defines ``NAME`` (the word typed on the command line), ``HELP`` (one line),
``add_arguments(parser)`` and ``run(args) -> int``. Modules are found with
:func:`pkgutil.iter_modules`, so adding a command is adding a file. Other distributions
(and the benchmark tree, :mod:`bench`) add modules of the same shape through an entry
point group: ``name = "package.module"`` under ``[project.entry-points."GROUP"]``.
"""

from __future__ import annotations

import argparse
import importlib
import pkgutil
from importlib.metadata import entry_points
from types import ModuleType


def discover(package: str, group: str | None = None) -> dict[str, ModuleType]:
    """Import every public module of ``package`` that defines ``NAME``, then every module
    an entry point of ``group`` names; key by ``NAME``."""
    pkg = importlib.import_module(package)
    modules = [importlib.import_module(f"{package}.{info.name}")
               for info in sorted(pkgutil.iter_modules(pkg.__path__), key=lambda i: i.name)
               if not info.name.startswith("_")]
    if group is not None:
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


def add_subcommands(
    parser: argparse.ArgumentParser, package: str, dest: str, group: str | None = None
) -> dict[str, ModuleType]:
    """Add one subparser per module of ``package``; each sets ``args.handler``.

    Child parsers are of the parent's class (argparse's default), so they inherit
    its one-line error behaviour.
    """
    modules = discover(package, group)
    sub = parser.add_subparsers(dest=dest, metavar="{" + ",".join(modules) + "}")
    sub.required = True
    for name, module in modules.items():
        child = sub.add_parser(
            name,
            help=module.HELP,
            description=getattr(module, "DESCRIPTION", module.HELP),
            formatter_class=argparse.RawDescriptionHelpFormatter,
        )
        module.add_arguments(child)
        child.set_defaults(handler=module.run)
    return modules
