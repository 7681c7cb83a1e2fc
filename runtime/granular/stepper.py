"""The granular family's stepper: noisy RK4 with a fixed step, the whole time loop compiled.

The scheme is the template ``stepper.py.in`` beside this file, rendered once per generated
module with that model's bond and force kernels as globals and cached
(:mod:`runtime.core.compile`); :mod:`runtime.granular.run` describes the noise and the
observables.
"""

from __future__ import annotations

from pathlib import Path
from types import ModuleType

import numpy as np

from ..core.aligned import aligned_rows
from ..core.compile import compiled_template
from ..core.errors import UsageError
from ..core.loader import load_generated

TEMPLATE = (Path(__file__).parent / "stepper.py.in").read_text(encoding="utf-8")
#: Rows of the scratch array: y, U~, phi', k1, k2, k3, noise, observation scratch, tanh values, h and v.
WORK_ROWS = 11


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


def new_workspace(n: int) -> np.ndarray:
    """Scratch space for the noisy stepper, as 64-byte aligned rows (:func:`runtime.core.aligned.aligned_rows`)."""
    return aligned_rows(WORK_ROWS, n)
