"""Loading a law's model file: ``F`` of (h, dv, v, h_back), ``parameters`` and ``control``.

The same machinery as every model file (:mod:`derive.model`): decimals read as the exact
rationals typed, parameters with defaults (symbols or names as keys), the refusals in one line.
A law's own symbols named h, dv, v and h_back are mapped onto :mod:`derive.law.variables`, its
parameters onto the canonical parameter symbols. Refusals: F not an expression, F without h or
without v, a symbol that is neither a variable nor a declared parameter, ``control`` missing, not
a parameter, without a default, or with a default that is not positive (the neutral curve is
searched over positive values of the control).
"""

from __future__ import annotations

import hashlib
import types
from dataclasses import replace
from pathlib import Path

import sympy as sp

from ..errors import ModelError
from ..model import (
    Conversion,
    Model,
    _as_constant,
    _complex_constant,
    _exact_decimals,
    _interval,
    _model_name,
    _numeric_library_error,
    _parameters,
    _sympy_object_hint,
    as_rational,
    check_signs,
    headway_guess,
    parameter_signs,
    parameter_symbol,
)
from .variables import VARIABLES

_NAMES = {s.name: s for s in VARIABLES}
_HINT = "F may depend on h, dv, v, h_back and declared parameters only"


def load_law(src: str, path: Path, raw: bytes, text: str, namespace: dict, conversions: list[Conversion]) -> Model:
    """The :class:`~derive.model.Model` of a law (family "law"; functions {"F": F}); ModelError if unusable."""
    # F defines the model: U, V (or phi) beside it are the law's own intermediate expressions (the paper's model
    # written as F = a (U V_back - v) names them so), not a second model
    declared = namespace.get("parameters", {})
    clash = [k for k in (declared if isinstance(declared, dict) else {})
             if (k.name if isinstance(k, sp.Symbol) else k) in _NAMES]
    if clash:
        raise ModelError(src, "parameters", f"{clash[0]} is a variable of the law (h, dv, v, h_back), not a parameter")
    parameters, ranges, own = _parameters(src, namespace, None, conversions)
    signs = parameter_signs(src, namespace, parameters)
    control = _control(src, namespace, parameters)
    expr = _law_expression(src, namespace["F"], own)
    return Model(
        name=_model_name(src, path, namespace),
        family="law",
        source=src,
        sha256=hashlib.sha256(raw).hexdigest(),
        text=text,
        functions={"F": _exact_decimals(expr, "F", conversions)},
        h_range=_interval(src, "h_range", namespace["h_range"]) if "h_range" in namespace else None,
        h_c_bracket=_interval(src, "h_c_bracket", namespace["h_c_bracket"]) if "h_c_bracket" in namespace else None,
        h_c_guess=headway_guess(src, namespace),
        description=str(namespace.get("description", "")).strip(),
        conversions=tuple(conversions),
        parameters=parameters,
        parameter_ranges=ranges,
        parameter_signs=signs,
        control=control,
        h_min=_declared_minimum(src, namespace, own, parameters, conversions),
    )


def _declared_minimum(src: str, namespace: dict, own: dict, parameters: dict,
                      conversions: list[Conversion]) -> sp.Expr | None:
    """``h_min``: the headway at or below which cars have collided (a car length, an expression of the parameters),
    for a law whose F is defined below it (an OV function of h - lc, Gipps' safe speed); None when not given."""
    if "h_min" not in namespace:
        return None
    value = namespace["h_min"]
    try:
        expr = sp.sympify(value, strict=True)
    except (sp.SympifyError, TypeError):
        expr = None
    if not isinstance(expr, sp.Expr):
        raise ModelError(src, "h_min", f"must be a number or an expression of the parameters, got {value!r}")
    expr = _exact_decimals(expr.xreplace(own), "h_min", conversions)
    canonical = {parameter_symbol(name): default for name, default in parameters.items()}
    extra = sorted(s.name for s in expr.free_symbols - set(canonical))
    if extra:
        raise ModelError(src, "h_min", f"may depend on the parameters only (a car length), not on {', '.join(extra)}")
    at = expr.xreplace(canonical)
    if not (at.is_number and at.is_finite and at.is_nonnegative):
        raise ModelError(src, "h_min", f"must be a headway >= 0 at the defaults, got {value!r} = {at}")
    return expr


def _control(src: str, namespace: dict, parameters: dict) -> str:
    if "control" not in namespace:
        raise ModelError(src, "control", "not defined: a law needs control = NAME, the parameter whose neutral curve "
                                         "and critical point are derived (one of parameters)")
    value = namespace["control"]
    name = value.name if isinstance(value, sp.Symbol) else value
    if not isinstance(name, str):
        raise ModelError(src, "control", f"must be a parameter's symbol or name, got {type(value).__name__} {value!r}")
    if name in _NAMES:
        raise ModelError(src, "control", f"{name} is a variable of the law (h, dv, v, h_back), not a parameter: the "
                                         "control is a parameter of F (a sensitivity, a time gap ...)")
    if name not in parameters:
        if isinstance(value, sp.Symbol) and _appears_in_f(namespace, value):
            raise ModelError(src, "control", f"{name} has no default: add it to parameters = {{{name}: value}}")
        known = ", ".join(parameters) or "none"
        raise ModelError(src, "control", f"{name} is not a parameter of the law (its parameters: {known})")
    if not parameters[name] > 0:
        raise ModelError(src, "control", f"{name} must have a positive default (the neutral curve is searched over "
                                         f"positive values of the control), got {parameters[name]}")
    return name


def _appears_in_f(namespace: dict, symbol: sp.Symbol) -> bool:
    f = namespace.get("F")
    return isinstance(f, sp.Basic) and any(s.name == symbol.name for s in f.free_symbols)


def _law_expression(src: str, value, own: dict) -> sp.Expr:
    """F as a sympy expression of the canonical variables and parameter symbols."""
    hint = _sympy_object_hint("F", value)
    if hint:
        raise ModelError(src, "F", hint)
    if isinstance(value, types.FunctionType | types.LambdaType):  # a Python function F(h, dv, v, h_back)
        try:
            value = value(*VARIABLES)
        except Exception as exc:
            reason = "numpy and math functions cannot take sympy symbols: use sympy's" if _numeric_library_error(exc) \
                else f"calling it with the symbols (h, dv, v, h_back) raised {type(exc).__name__}: {exc}"
            raise ModelError(src, "F", reason) from None
    try:
        expr = sp.sympify(value, strict=True)
    except (sp.SympifyError, TypeError):
        raise ModelError(src, "F", f"must be a sympy expression of h, dv, v, h_back, got {type(value).__name__}") from None
    if not isinstance(expr, sp.Expr):
        raise ModelError(src, "F", f"must be a sympy expression of h, dv, v, h_back, got {type(expr).__name__} {expr}")
    mapping = dict(own)
    for sym in expr.free_symbols:
        if sym.name in _NAMES:
            mapping[sym] = _NAMES[sym.name]
    expr = expr.xreplace(mapping)
    known = set(VARIABLES) | set(own.values())
    unknown = sorted(s.name for s in expr.free_symbols - known)
    if unknown:
        raise ModelError(src, "F", f"unknown symbol(s) {', '.join(unknown)}: {_HINT} (declare parameters = "
                                   f"{{{', '.join(repr(n) + ': default' for n in unknown)}}})")
    for needed, meaning in (("h", "the headway x_{n+1} - x_n"), ("v", "the car's own speed")):
        if not expr.has(_NAMES[needed]):
            raise ModelError(src, "F", f"does not depend on {needed} ({meaning}): a car-following law F(h, dv, v, h_back) "
                                       "needs both h and v")
    if expr.has(sp.I) or _complex_constant(expr):
        raise ModelError(src, "F", "has complex constants: F must be real")
    for bad in (sp.zoo, sp.oo, -sp.oo, sp.nan):
        if expr.has(bad):
            raise ModelError(src, "F", f"contains {bad}: F must be finite")
    return expr


def law_at(model: Model, values: dict, name: str | None) -> Model:
    """The law at other parameter values (``--set``): the same F and parameters, with those values as defaults."""
    unknown = set(values) - set(model.parameters)
    if unknown:
        raise ModelError(model.source, "parameters", f"{', '.join(sorted(unknown))}: not a parameter of the model "
                                                     f"(it has {', '.join(model.parameters)})")
    chosen = {**model.parameters, **{k: as_rational(v) for k, v in values.items()}}
    check_signs(model.source, "--set", model.parameter_signs, chosen)
    if not chosen[model.control] > 0:
        raise ModelError(model.source, "--set", f"{model.control} must be positive, got {chosen[model.control]}")
    return replace(model, name=name or model.name, parameters=chosen, parameter_ranges={}, family_name=model.name,
                   description=(model.description + "\n\n" if model.description else "")
                   + "Parameters: " + ", ".join(f"{k} = {v}" for k, v in chosen.items()))


def symbols_of(model: Model) -> dict[sp.Symbol, sp.Rational]:
    """{parameter symbol: default} of a law, in PARAMETERS order."""
    return {parameter_symbol(k): v for k, v in model.parameters.items()}


__all__ = ["_as_constant", "law_at", "load_law", "symbols_of"]
