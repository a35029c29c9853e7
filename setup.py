"""Build of the optional C extension firmware_model._ecu_c (everything else: pyproject.toml).

The cffi module of the C ECU (firmware_model/c_build.py) is an *optional* extension:
without a working C compiler setuptools warns and the install goes on without it
(firmware_model.ecu_c.c_ecu_unavailable() then names the reason). The cffi wrapper
source is generated into the build's temporary directory when build_ext runs, so
sdist and egg_info write nothing into the tree.
"""

import importlib.util
import os
from pathlib import Path

from setuptools import Extension, setup
from setuptools.command.build_ext import build_ext

ROOT = Path(__file__).resolve().parent


def _c_build():
    """firmware_model/c_build.py, loaded by path (no import of the package at build time)."""
    spec = importlib.util.spec_from_file_location("_emb_c_build", ROOT / "firmware_model" / "c_build.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


class BuildExtCffi(build_ext):
    """build_ext that first writes the cffi wrapper source of the C ECU into build_temp."""

    def run(self):
        for ext in self.extensions:
            if getattr(ext, "cffi_builder", None) is not None:
                os.makedirs(self.build_temp, exist_ok=True)
                c_file = os.path.join(self.build_temp, "_ecu_c.c")
                ext.cffi_builder.emit_c_code(c_file)
                ext.sources = [c_file] + [s for s in ext.sources if s != c_file]
        super().run()


def _extensions():
    try:
        cb = _c_build()
    except ImportError as err:  # no cffi: the pure-Python install still works
        print(f"warning: firmware_model._ecu_c not built ({err})")
        return []
    ext = Extension(
        cb.MODULE_NAME,
        sources=cb.c_sources(ROOT),
        include_dirs=[str((cb.C_DIR).relative_to(ROOT))],
        extra_compile_args=list(cb.EXTRA_COMPILE_ARGS),
        depends=[str(p.relative_to(ROOT)) for p in sorted(cb.C_DIR.glob("*.h"))],
        optional=True,
    )
    ext.cffi_builder = cb.make_ffi(ROOT)
    return [ext]


setup(ext_modules=_extensions(), cmdclass={"build_ext": BuildExtCffi})
