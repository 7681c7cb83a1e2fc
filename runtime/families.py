"""The model families at run time: the registry every entry point looks a family up in.

A :class:`RuntimeFamily` says what the runtime needs to know of a family without importing its
numerical code: its package, the names of a generated module it reads (:attr:`~RuntimeFamily.contract`,
plus names required by a flag of the module), the commands that run its models, and the options
of its ``validate`` beyond the shared ones. Nothing outside this registry compares a family's
name: entry points ask :func:`require` whether a command runs a module's family (and get a
one-line refusal that names the commands that do), and :func:`validate_options` which options a
family's validation takes.

Each family package provides the hooks ``validate(model, quick=False, out=None, progress=False,
force=False, **options) -> Path`` (the report; ``options`` those of :attr:`RuntimeFamily.validate_options`),
``stepper_for`` (its RK4 ring stepper: :mod:`runtime.core.rk4` with the family's part
``stepper.py.in``), ``resume`` (continue a checkpoint) and ``describe(result, path) -> str`` (the
command line's one line about a finished run); the traffic family also ``simulate``, the granular
one ``run_noisy`` and ``run_ensemble``.

:data:`CONTRACT` lists, per family, the names of a generated module that the runtime reads:
what derive must emit for the runtime to work (a test holds every shipped module to it). The
generated ``rhs`` is not in it: the steppers apply the lattice equation through the per-site
kernels (``site``; ``bond``/``force``), which halves the loads and stores of RK4 on ``rhs``
(see :mod:`runtime.core.rk4`), and nothing else in the runtime calls it. ``rhs_reference``,
the plain-Python statement of the equation, is in it: it is the oracle the tests compare every
stepper with. A parametric module adds ``PARAMETERS`` and ``constants`` (:mod:`runtime.core.bound`).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from importlib import import_module
from types import ModuleType

from .core.errors import UsageError

_COMMON = ("MODEL", "FAST", "H_C", "C0", "U", "neutral_curve", "linear_coefficients", "growth_rate", "rhs_reference")
#: Names a granular module has when its SHARED_TANH is True (one tanh per particle, derive.granular.shared_tanh).
SHARED_TANH_NAMES = ("site_tanh", "bond_from", "force_from")


@dataclass(frozen=True)
class RuntimeFamily:
    """One model family at run time: its package, what it reads of a generated module, what runs it."""

    name: str
    package: str
    contract: tuple[str, ...]  # names of a generated module the runtime reads
    commands: tuple[str, ...]  # the subcommands of ``python -m runtime`` that take its models
    equation: str  # the lattice it integrates, for messages
    validate_options: tuple[str, ...] = ()  # keyword options of its validate beyond quick, out, progress, force
    flagged: dict[str, tuple[str, ...]] = field(default_factory=dict)  # names required when the module's flag is true
    inits: tuple[str, ...] = ()  # the initial conditions its simulate takes from the command line (simulate --init)

    def implementation(self) -> ModuleType:
        """The family's package (validate, stepper_for, resume, describe, ...)."""
        return import_module(self.package)

    def required_names(self, mod: ModuleType) -> list[str]:
        """The names a generated module of this family must define (:attr:`contract` and its flags' names)."""
        names = list(self.contract)
        for flag, extra in self.flagged.items():
            if getattr(mod, flag, False):
                names += extra
        return names


REGISTRY: dict[str, RuntimeFamily] = {
    "traffic": RuntimeFamily(
        "traffic", "runtime.traffic",
        (*_COMMON, "A_C", "AMPLITUDE", "GAMMA_STAR", "THETA_PLUS", "THETA_MINUS", "RELAX_C", "RELAX_WIDTH", "V", "site",
         "site_slopes", "coexistence_curve", "kink_profile", "kink_headway", "jam_velocity", "relaxation_rate"),
        ("simulate", "validate", "sweep", "phase-diagram"), "the traffic lattice (eq. rOV2)",
        inits=("paper", "paper-exact", "uniform", "file", "continue", "travelling")),
    "granular": RuntimeFamily(
        "granular", "runtime.granular",
        (*_COMMON, "T_C", "ZETA", "phi", "bond", "force", "SHARED_TANH", "scaled_variables"),
        ("spectrum", "validate"), "the noisy granular lattice (eq. 1d_powder)",
        validate_options=("runs", "workers", "scheduler"), flagged={"SHARED_TANH": SHARED_TANH_NAMES}),
    # any law x_n'' = F(h, dv, v, h_back) (issue 19; kernels take the parameters as trailing p_NAME arguments):
    # what runtime.law's stepper reads; CONTROL_C and H_C only for eps, where the law has a critical point;
    # its analysis commands (stability-map, phase-diagram, travelling waves) also read LAW_ANALYSIS
    "law": RuntimeFamily(
        "law", "runtime.law",
        ("MODEL", "FAST", "PARAMETERS", "CONTROL", "H_MIN", "acceleration", "acceleration_slopes", "equilibrium_speed"),
        ("simulate", "stability-map", "phase-diagram"), "a car-following law x_n'' = F(h, dv, v, h_back)",
        inits=("perturbed", "uniform")),
}
#: What the law family's analysis commands read beyond its contract (runtime.law: stability-map, travelling
#: waves, phase-diagram): the linear theory of the generated module (issue 19 item 2); refused by name when missing.
LAW_ANALYSIS = ("linear_coefficients", "string_unstable", "growth_rate", "neutral_curve")
#: The family of a checkpoint that records none: format 1, written when traffic was the only family with
#: checkpoints (the traffic family then refuses it as an older runtime's, naming what to do).
UNRECORDED_CHECKPOINT_FAMILY = "traffic"
PACKAGES = {name: f.package for name, f in REGISTRY.items()}
CONTRACT: dict[str, tuple[str, ...]] = {name: f.contract for name, f in REGISTRY.items()}


def entry_named(name: str | None, model: str | None = None) -> RuntimeFamily:
    """The registry entry of the family ``name`` (a one-line UsageError for an unknown one)."""
    if name not in REGISTRY:
        raise UsageError(f"{model}: unknown model family {name!r} (known: {', '.join(REGISTRY)})")
    return REGISTRY[name]


def checkpoint_family(info: dict) -> str:
    """The family a checkpoint's metadata records (:data:`UNRECORDED_CHECKPOINT_FAMILY` for one that records none)."""
    return info.get("family", UNRECORDED_CHECKPOINT_FAMILY)


def entry_of(mod: ModuleType) -> RuntimeFamily:
    """The registry entry of a generated module's family."""
    return entry_named(mod.MODEL.get("family"), mod.MODEL.get("name"))


def family_named(name: str | None, model: str | None = None) -> ModuleType:
    """The runtime package of the family ``name``."""
    return entry_named(name, model).implementation()


def family_of(mod: ModuleType) -> ModuleType:
    """The runtime package of a generated module's family."""
    return entry_of(mod).implementation()


def require(mod: ModuleType, command: str, what: str | None = None) -> RuntimeFamily:
    """The module's family, if ``command`` runs it; else a one-line UsageError naming the commands that do.

    ``what`` names the refusing entry point in the message (default: the command).
    """
    entry = entry_of(mod)
    if command in entry.commands:
        return entry
    name = mod.MODEL.get("name")
    takes = " or ".join(f.name for f in REGISTRY.values() if command in f.commands) or "no"
    runs = " or ".join(f"`python -m runtime {c} {name} ...`" for c in entry.commands)
    raise UsageError(f"{name} is a {entry.name} model, not a {takes} model: {what or command} runs {takes} models; "
                     f"run {entry.equation} with {runs}")


def validate_options(mod: ModuleType, options: dict) -> dict:
    """The options given (not None) for the module's family's validate; a one-line UsageError for one it has not."""
    entry = entry_of(mod)
    given = {k: v for k, v in options.items() if v is not None}
    foreign = [k for k in given if k not in entry.validate_options]
    if foreign:
        owners = [f.name for f in REGISTRY.values() if set(foreign) <= set(f.validate_options)]
        whose = f"; they apply to {' and '.join(owners)} models" if owners else ""
        raise UsageError(f"{mod.MODEL.get('name')}: a {entry.name} validation takes no "
                         f"{', '.join('--' + k for k in foreign)}{whose}")
    return given


def in_family(mod: ModuleType, name: str) -> bool:
    """Whether a generated module is of the family ``name`` (the one place the runtime compares a family's name)."""
    return mod.MODEL.get("family") == name


def missing_names(mod: ModuleType, extra: tuple[str, ...] = ()) -> list[str]:
    """The names of :data:`CONTRACT` (and of the module's flags, e.g. SHARED_TANH_NAMES, and ``extra``, e.g.
    :data:`LAW_ANALYSIS`) that a generated module lacks."""
    entry = REGISTRY.get(mod.MODEL.get("family"))
    names = (entry.required_names(mod) if entry else []) + list(extra)
    return [n for n in names if not hasattr(mod, n)]
