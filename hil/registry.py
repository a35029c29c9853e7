"""Discovery of pluggable modules by name: a registry, not an if-chain.

A package such as :mod:`hil.commands` holds one module per entry. Each module
defines ``NAME`` (the word typed on the command line), ``HELP`` (one line),
``add_arguments(parser)`` and ``run(args) -> int``. Modules are found with
:func:`pkgutil.iter_modules`, so adding a command is adding a file.
"""

from __future__ import annotations

import argparse
import importlib
import pkgutil
from types import ModuleType


def discover(package: str) -> dict[str, ModuleType]:
    """Import every public module of ``package`` that defines ``NAME``; key by it."""
    pkg = importlib.import_module(package)
    found: dict[str, ModuleType] = {}
    for info in sorted(pkgutil.iter_modules(pkg.__path__), key=lambda i: i.name):
        if info.name.startswith("_"):
            continue
        module = importlib.import_module(f"{package}.{info.name}")
        name = getattr(module, "NAME", None)
        if name is None:
            continue
        if name in found:
            raise RuntimeError(f"{package}: two modules register {name!r}")
        found[name] = module
    return found


def add_subcommands(
    parser: argparse.ArgumentParser, package: str, dest: str
) -> dict[str, ModuleType]:
    """Add one subparser per module of ``package``; each sets ``args.handler``.

    Child parsers are of the parent's class (argparse's default), so they inherit
    its one-line error behaviour.
    """
    modules = discover(package)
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
