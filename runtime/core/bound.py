"""A parametric generated module at other parameter values: ``bind(mod, f0=0.6)``.

A generated module of a model with free parameters (``PARAMETERS = {'f0': 0.5}``) holds its
constants at the defaults, a compiled ``constants(**values)``, and kernels that take the
parameters as trailing arguments (``site(y, p_f0)``); its constant-dependent kernels take the
constants they use as defaulted arguments (``coexistence_curve(h, h_c=H_C, a_c=A_C, ...)``).
:func:`bind` returns a module object that looks like the generated module at the chosen values:
every named constant from ``constants(**values)``, ``MODEL['parameters']`` and
``PARAMETER_VALUES`` at those values, and every kernel wrapped so that the parameters and the
bound constants are filled in by name. The runtime (simulate, travelling waves, validate,
spectra) takes such a module wherever it takes a generated one; the compiled steppers are
shared by all values (they receive ``PARAMETER_VALUES`` as an argument).

A module without parameters, or one bound already, is returned as it is (``bind(mod)`` is ``mod``); a
plain parametric module with no values given is bound at its defaults, so that every entry point of the
runtime can call its kernels without the parameter arguments.
"""

from __future__ import annotations

import inspect
import math
from types import ModuleType

from .errors import UsageError
from .inputs import as_float

#: what each sign a model's symbol may declare (the generated module's PARAMETER_SIGNS) requires of a value
SIGN_TESTS = {"positive": lambda x: x > 0, "negative": lambda x: x < 0, "nonnegative": lambda x: x >= 0,
              "nonpositive": lambda x: x <= 0}


def sign_violation(mod: ModuleType, name: str, value: float) -> str | None:
    """Why ``value`` breaks the sign the model declares for the parameter ``name``, or None when it does not."""
    sign = getattr(mod, "PARAMETER_SIGNS", {}).get(name)
    if sign is None or SIGN_TESTS[sign](value):
        return None
    return f"{name} = {value:g} must be {sign} (the model declares symbols({name!r}, {sign}=True))"


def _number(mod: ModuleType, name: str, value) -> float:
    """A parameter value as a finite float, else a one-line UsageError naming the model and the parameter."""
    x = as_float(value)
    if x is None:
        raise UsageError(f"{mod.MODEL.get('name')}: parameter {name} = {value!r} is not a number")
    if not math.isfinite(x):
        raise UsageError(f"{mod.MODEL.get('name')}: parameter {name} = {x} must be a finite number")
    return x


def parameter_values(mod: ModuleType) -> tuple[float, ...]:
    """The parameter values a (bound or plain) generated module stands for, in PARAMETERS order."""
    bound = getattr(mod, "PARAMETER_VALUES", None)
    if bound is not None:
        return tuple(bound)
    return tuple(float(v) for v in getattr(mod, "PARAMETERS", {}).values())


def kernel(mod: ModuleType, name: str):
    """The kernel ``name`` of a plain or bound generated module as a function of its own arguments: the
    trailing parameters of a parametric kernel filled in with :func:`parameter_values` (the defaults of a
    plain module, the bound values of a bound one); any other kernel as it is."""
    obj = getattr(mod, name)
    if hasattr(obj, "unbound"):
        return obj  # a bound module's wrapper fills them in already
    values = parameter_values(mod)
    if not values or not _takes_parameters(obj):
        return obj
    return lambda *args: obj(*args, *values)


def _takes_parameters(obj) -> bool:
    func = getattr(obj, "py_func", obj)
    try:
        names = list(inspect.signature(func).parameters)
    except (TypeError, ValueError):
        return False
    return bool(names) and names[-1].startswith("p_")


def parse_settings(mod: ModuleType, settings: list[str] | dict | None) -> dict[str, float]:
    """``--set f0=0.6`` items (or a dict) as {name: value}, checked against the module's PARAMETERS."""
    name = mod.MODEL.get("name")
    known = getattr(mod, "PARAMETERS", {})
    items = settings.items() if isinstance(settings, dict) else [s.partition("=")[::2] for s in settings or []]
    out: dict[str, float] = {}
    for key, value in items:
        key = str(key).strip()
        if key not in known:
            have = ", ".join(known) or "none: it is not a parametric model"
            raise UsageError(f"{name}: --set {key}: not a parameter of the model (its parameters: {have})")
        if key in out:  # the last one was taken without a word (stability-map refused it)
            raise UsageError(f"{name}: --set {key} is given twice; give each parameter one value")
        try:
            number = float(value)
        except (TypeError, ValueError):
            raise UsageError(f"{name}: --set {key}={value!r}: not a number") from None
        if not math.isfinite(number):
            raise UsageError(f"{name}: --set {key}={value!r}: must be finite")
        out[key] = number
    return out


def bind(mod: ModuleType, values: dict[str, float] | None = None) -> ModuleType:
    """The generated module ``mod`` at the given parameter values (see the module docstring).

    Parameters
    ----------
    mod : module
        A generated module with PARAMETERS.
    values : dict, optional
        {parameter name: value}; the others keep their values. Empty: ``mod`` itself, or a plain
        parametric module bound at its defaults.

    Returns
    -------
    module
        A module object with the constants at those values, MODEL['parameters'] and PARAMETER_VALUES
        set, and the kernels taking parameters or constants wrapped; the runtime runs it wherever it
        runs a generated module (one compiled stepper per generated file serves every value).

    Raises
    ------
    UsageError
        Not a parametric model, an unknown parameter, a value against the sign the model declares for it
        (PARAMETER_SIGNS), or a value constants() refuses.
    """
    values = dict(values or {})
    if not values:
        if not getattr(mod, "PARAMETERS", None) or hasattr(mod, "__plain_module__"):
            return mod  # nothing to bind, or bound already
        values = dict(mod.PARAMETERS)  # a plain parametric module: its kernels want the parameters; bind the defaults
    if not getattr(mod, "PARAMETERS", None):
        raise UsageError(f"{mod.MODEL.get('name')}: not a parametric model; it has no parameters to set")
    # a bound module is bound again from its plain module, at its own values updated by the new ones (its
    # kernels are wrappers that hold the old values and would otherwise be kept)
    plain = getattr(mod, "__plain_module__", mod)
    chosen = {**dict(zip(plain.PARAMETERS, parameter_values(mod), strict=True)),
              **{k: _number(plain, k, v) for k, v in values.items()}}
    for key, value in chosen.items():
        why = sign_violation(plain, key, value)
        if why:
            raise UsageError(f"{plain.MODEL.get('name')}: parameter {why}")
    try:
        # a module without constants() (a law whose constants do not depend on its parameters, or one with
        # none yet) binds its kernels only
        constants = plain.constants(**chosen) if hasattr(plain, "constants") else {}
    except ValueError as exc:
        raise UsageError(str(exc)) from None
    if chosen == {k: float(v) for k, v in plain.PARAMETERS.items()}:
        # at the defaults, the module's own constants (from the 40-digit derivation; constants() agrees to rounding)
        constants = {k: getattr(plain, k, v) for k, v in constants.items()}
    mod = plain
    bound = ModuleType(mod.__name__, mod.__doc__)
    bound.__dict__.update({k: v for k, v in vars(mod).items() if k not in ("__name__", "__doc__")})
    bound.__plain_module__ = plain
    bound.__dict__.update(constants)
    if _lost_critical_point(plain, constants):
        # the default's texts describe a critical point these values do not have (simulate --eps quoted its mKdV)
        where = ", ".join(f"{k} = {v:g}" for k, v in chosen.items() if v != float(plain.PARAMETERS[k]))
        bound.CRITICAL_KIND = "none"
        bound.CRITICAL_REASON = (f"no critical point at {where} (constants() finds none near the default's; "
                                 f"`python -m derive MODEL --set ...` there says why)")
        bound.REDUCTION, bound.REDUCTION_REASON = "none", "no critical point at these parameter values"
    bound.MODEL = {**mod.MODEL, "parameters": {**mod.MODEL.get("parameters", {}), **chosen},
                   "bound_parameters": dict(chosen)}
    bound.PARAMETER_VALUES = tuple(chosen.values())
    arguments = {f"p_{k}": v for k, v in chosen.items()}
    arguments.update({k.lower(): v for k, v in constants.items()})
    for name, obj in vars(mod).items():
        wrapped = _bound_kernel(obj, arguments)
        if wrapped is not None:
            setattr(bound, name, wrapped)
    return bound


def _lost_critical_point(plain: ModuleType, constants: dict) -> bool:
    """A module with a critical point at its defaults (H_C finite) and none at the bound values."""
    default, here = getattr(plain, "H_C", math.nan), constants.get("H_C", math.nan)
    return hasattr(plain, "CRITICAL_REASON") and math.isfinite(default) and not math.isfinite(here)


def _bound_kernel(obj, arguments: dict[str, float]):
    """A wrapper of a kernel that takes parameters (trailing p_* arguments, filled positionally) or
    constants (defaulted arguments named like them, filled by keyword), or None for other objects."""
    func = getattr(obj, "py_func", obj)
    if not inspect.isfunction(func):
        return None
    try:
        params = list(inspect.signature(func).parameters.values())
    except (TypeError, ValueError):
        return None
    positional = [p.name for p in params if p.name.startswith("p_") and p.name in arguments]
    keywords = {p.name: arguments[p.name] for p in params
                if p.default is not inspect.Parameter.empty and p.name in arguments and not p.name.startswith("p_")}
    if not positional and not keywords:
        return None
    if positional and [p.name for p in params[-len(positional):]] != positional:
        return None  # parameters are always the trailing arguments of a generated kernel
    extra = tuple(arguments[n] for n in positional)

    def kernel(*args, **kwargs):
        return obj(*args, *extra, **{**keywords, **kwargs})

    kernel.__name__ = getattr(func, "__name__", "kernel")
    kernel.__doc__ = func.__doc__
    kernel.py_func = lambda *args, **kwargs: func(*args, *extra, **{**keywords, **kwargs})
    kernel.unbound = obj
    return kernel
