"""The model families at run time, looked up from a generated module's MODEL["family"].

Each family package provides ``validate(model, quick=False, out=None, progress=False,
runs=None, workers=None, force=False) -> Path`` (the report); the traffic family also ``simulate`` and
``resume``, the granular one ``run_noisy`` and ``run_ensemble``.
"""

from __future__ import annotations

from importlib import import_module
from types import ModuleType

from .core.errors import UsageError

PACKAGES = {"traffic": "runtime.traffic", "granular": "runtime.granular"}


def family_of(mod: ModuleType) -> ModuleType:
    """The runtime package of a generated module's family."""
    name = mod.MODEL.get("family")
    if name not in PACKAGES:
        raise UsageError(f"{mod.MODEL.get('name')}: unknown model family {name!r} (known: {', '.join(PACKAGES)})")
    return import_module(PACKAGES[name])
