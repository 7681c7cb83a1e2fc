"""Loading generated modules: one canonical module name per file, registered in sys.modules.

numba's ``cache=True`` stores, with each compiled function, the name of the module it was
compiled in, and resolves that name through ``sys.modules`` when it loads the cache. So a
generated file must always be imported under the same name, and registered before it runs:
``hn_generated_<stem>``. Every consumer (runtime, tests, benchmarks) loads through here.
"""

from __future__ import annotations

import importlib.util
import sys
from pathlib import Path
from types import ModuleType

DEFAULT_DIR = Path("generated")


def resolve(model: str | Path) -> Path:
    """A generated module's path from a path or a bare model name ("gov_paper")."""
    path = Path(model)
    if path.suffix != ".py":
        path = DEFAULT_DIR / f"{path.name}.py"
    if not path.is_file():
        raise FileNotFoundError(
            f"no generated module {path}: run `python -m derive models/{path.stem}.py` (or give the path of one)"
        )
    return path


def module_name(path: Path) -> str:
    return f"hn_generated_{path.stem}"


def load_generated(model: str | Path | ModuleType, name: str | None = None) -> ModuleType:
    """Import a generated module (by name or path) under its canonical (or the given) name; a module is returned as it is."""
    if isinstance(model, ModuleType):
        return model
    path = resolve(model).resolve()
    name = name or module_name(path)
    loaded = sys.modules.get(name)
    if loaded is not None and Path(getattr(loaded, "__file__", "")).resolve() == path:
        return loaded
    spec = importlib.util.spec_from_file_location(name, path)
    if spec is None or spec.loader is None:
        raise ImportError(f"cannot import {path}")
    module = importlib.util.module_from_spec(spec)
    sys.modules[name] = module  # before executing: numba's cache resolves functions through it
    try:
        spec.loader.exec_module(module)
    except BaseException:
        del sys.modules[name]
        raise
    return module
