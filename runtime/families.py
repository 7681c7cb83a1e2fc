"""The model families at run time, looked up from a generated module's MODEL["family"].

Each family package provides ``validate(model, quick=False, out=None, progress=False,
runs=None, workers=None, force=False, scheduler=None) -> Path`` (the report), ``stepper_for``
(its RK4 ring stepper: :mod:`runtime.core.rk4` with the family's part ``stepper.py.in``) and
``resume`` (continue a checkpoint); the traffic family also ``simulate``, the granular one
``run_noisy`` and ``run_ensemble``.

:data:`CONTRACT` lists, per family, the names of a generated module that the runtime reads:
what derive must emit for the runtime to work (a test holds every shipped module to it). The
generated ``rhs`` is not in it: the steppers apply the lattice equation through the per-site
kernels (``site``; ``bond``/``force``), which halves the loads and stores of RK4 on ``rhs``
(see :mod:`runtime.core.rk4`), and nothing else in the runtime calls it. ``rhs_reference``,
the plain-Python statement of the equation, is in it: it is the oracle the tests compare every
stepper with. A parametric module adds ``PARAMETERS`` and ``constants`` (:mod:`runtime.core.bound`).
"""

from __future__ import annotations

from importlib import import_module
from types import ModuleType

from .core.errors import UsageError

PACKAGES = {"traffic": "runtime.traffic", "granular": "runtime.granular", "law": "runtime.law"}

_COMMON = ("MODEL", "H_C", "C0", "U", "neutral_curve", "linear_coefficients", "growth_rate", "rhs_reference")
CONTRACT: dict[str, tuple[str, ...]] = {
    "traffic": (*_COMMON, "A_C", "AMPLITUDE", "GAMMA_STAR", "THETA_PLUS", "THETA_MINUS", "RELAX_C", "RELAX_WIDTH", "V",
                "site", "site_slopes", "coexistence_curve", "kink_profile", "kink_headway", "jam_velocity",
                "relaxation_rate"),
    "granular": (*_COMMON, "T_C", "ZETA", "phi", "bond", "force", "SHARED_TANH", "scaled_variables"),
    # any law x_n'' = F(h, dv, v, h_back) (issue 19; kernels take the parameters as trailing p_NAME arguments):
    # what runtime.law reads; CONTROL_C and H_C only for eps, where the law has a critical point
    "law": ("MODEL", "PARAMETERS", "CONTROL", "H_MIN", "acceleration", "acceleration_slopes", "equilibrium_speed"),
}
#: Names a granular module has when its SHARED_TANH is True (one tanh per particle, derive.granular.shared_tanh).
SHARED_TANH_NAMES = ("site_tanh", "bond_from", "force_from")


def family_named(name: str | None, model: str | None = None) -> ModuleType:
    """The runtime package of the family ``name``."""
    if name not in PACKAGES:
        raise UsageError(f"{model}: unknown model family {name!r} (known: {', '.join(PACKAGES)})")
    return import_module(PACKAGES[name])


def family_of(mod: ModuleType) -> ModuleType:
    """The runtime package of a generated module's family."""
    return family_named(mod.MODEL.get("family"), mod.MODEL.get("name"))


def missing_names(mod: ModuleType) -> list[str]:
    """The names of :data:`CONTRACT` (and SHARED_TANH_NAMES when it applies) that a generated module lacks."""
    family = mod.MODEL.get("family")
    names = list(CONTRACT.get(family, ()))
    if family == "granular" and getattr(mod, "SHARED_TANH", False):
        names += SHARED_TANH_NAMES
    return [n for n in names if not hasattr(mod, n)]
