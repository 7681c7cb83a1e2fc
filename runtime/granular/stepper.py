"""The granular family's stepper: noisy RK4 with a fixed step, the whole time loop compiled.

The scheme is the template ``stepper.py.in`` beside this file, rendered once per generated
module with that model's bond and force kernels as globals and cached
(:mod:`runtime.core.compile`); :mod:`runtime.granular.run` describes the noise and the
observables.
"""

from __future__ import annotations

from pathlib import Path
from types import ModuleType

from ..core.compile import compiled_template
from ..core.errors import UsageError
from ..core.loader import load_generated

TEMPLATE = (Path(__file__).parent / "stepper.py.in").read_text(encoding="utf-8")


def noisy_stepper(model: str | Path | ModuleType):
    """The compiled noisy stepper of a granular generated module."""
    mod = load_generated(model)
    check_family(mod)
    return mod, compiled_template(TEMPLATE, mod, "hn_noisy").advance


def check_family(mod: ModuleType) -> None:
    """Refuse a module of another family, pointing at the command that runs it."""
    family = mod.MODEL.get("family")
    if family != "granular":
        name = mod.MODEL.get("name")
        hint = f"; run it with `python -m runtime simulate {name} ...`" if family == "traffic" else ""
        raise UsageError(f"{name}: not a granular model (family {family!r}); the noisy simulation needs U and phi{hint}")
