"""Compiling per-model code that numba can cache: templates rendered once per generated module.

numba cannot cache a function that takes another jitted function as an argument, nor a
closure (numba issues 2065, 2956, 6251). So, as JiTCODE does, a stepping scheme is kept as
template files (``*.py.in``) and, for each generated module, rendered once into a small module
in a cache folder that imports that model's kernels as globals; numba then caches it like any
other function. The file name carries a hash of both the generated module and the rendered
text, so a regenerated model or a changed scheme gets new code, and compile time does not
depend on N. A module is rendered per generated *file*: the values of a parametric model's
parameters are arguments of the compiled code, not part of it (:mod:`runtime.core.rk4`).
"""

from __future__ import annotations

import hashlib
import os
import sys
from pathlib import Path
from types import ModuleType

from .loader import IMPORT_LOCK, import_file, module_name
from .results import atomic_file

#: Status codes the compiled loops return (status, step, site).
STATUS_OK, STATUS_NONFINITE, STATUS_COLLISION = 0, 1, 2


def cache_dir() -> Path:
    """Where rendered steppers live: HN_RUNTIME_CACHE, or ~/.cache/hn-runtime."""
    setting = os.environ.get("HN_RUNTIME_CACHE")
    if setting:
        return Path(setting)
    return Path(os.environ.get("XDG_CACHE_HOME", Path.home() / ".cache")) / "hn-runtime"


def template_fields(mod: ModuleType) -> dict[str, str]:
    """The names a template may use: the generated module's file name and import name."""
    source_path = Path(mod.__file__)
    return {"generated": source_path.name, "module": module_name(source_path)}


def compiled_source(source: str, mod: ModuleType, prefix: str) -> ModuleType:
    """Write rendered ``source`` once to the cache folder and import it; the module's name hashes the
    generated file and the source, so it is compiled (and cached by numba) once per generated file."""
    source_path = Path(mod.__file__)
    digest = hashlib.sha256(source_path.read_bytes() + source.encode()).hexdigest()[:16]
    name = f"{prefix}_{source_path.stem}_{digest}"
    with IMPORT_LOCK:  # one thread renders and imports it; the others wait and take it whole
        if name in sys.modules:
            return sys.modules[name]
        folder = cache_dir()
        folder.mkdir(parents=True, exist_ok=True)
        path = folder / f"{name}.py"
        if not path.exists():
            with atomic_file(path) as tmp:
                Path(tmp).write_text(source, encoding="utf-8")
        return import_file(path, name)

