"""Loading a user's model file into a :class:`Model` (sympy expressions of the headway).

A model file is the user's own Python code and is executed as such (it is trusted, like a
script the user runs). The family follows from the names it defines:

* traffic: ``U`` and ``V`` of the headway ``h`` (eq. rOV); ``V = 1`` is the OV model;
* granular: ``U`` (the U~ of eq. 1d_powder), ``phi`` and ``zeta``.

Optional names: ``name`` (module name of the output; default the file's stem),
``h_c_bracket`` (a pair bracketing the critical point), ``h_c_guess`` (a starting point),
``h_range`` (the interval scanned for critical points; default (0.05, 20)) and
``description``.
"""

from __future__ import annotations

import hashlib
import re
from dataclasses import dataclass, field
from pathlib import Path

import sympy as sp

from .errors import ModelError
from .families import REGISTRY

#: The headway symbol used inside the derivation; a model's own symbol is mapped onto it.
H = sp.Symbol("h", positive=True)

DEFAULT_H_RANGE = (0.05, 20.0)
_NAME_RE = re.compile(r"^[A-Za-z_][A-Za-z0-9_]*$")


@dataclass(frozen=True)
class Model:
    """A model as the derivation sees it: sympy expressions in :data:`H` plus settings."""

    name: str
    family: str  # "traffic" or "granular"
    source: str  # the path as given by the user
    sha256: str  # of the file's bytes
    text: str
    functions: dict[str, sp.Expr]  # "U", "V" (traffic) or "U", "phi" (granular)
    parameters: dict[str, sp.Expr] = field(default_factory=dict)  # e.g. zeta
    h_range: tuple[float, float] = DEFAULT_H_RANGE
    h_c_bracket: tuple[float, float] | None = None
    h_c_guess: float | None = None
    description: str = ""


def load_model(path: str | Path) -> Model:
    """Execute a model file and return its :class:`Model`; raise :class:`ModelError` if unusable."""
    path = Path(path)
    src = str(path)
    try:
        raw = path.read_bytes()
    except OSError as exc:
        raise ModelError(src, None, f"cannot read the model file ({exc.strerror})") from None
    text = raw.decode("utf-8", errors="replace")
    namespace = _execute(src, text)

    family = _family_of(src, namespace)
    names = family.functions
    headway = _headway_symbol(src, namespace, [namespace[n] for n in names])
    functions = {n: _as_function_of_h(src, n, namespace[n], headway) for n in names}
    parameters: dict[str, sp.Expr] = {}
    for const in family.constants:
        if const.name not in namespace:
            raise ModelError(src, const.name, f"not defined: the {family.name} family needs {const.meaning} "
                                              f"{const.name}{' > 0' if const.positive else ''}")
        value = _as_constant(src, const.name, namespace[const.name])
        if const.positive and not value > 0:
            raise ModelError(src, const.name, f"must be positive, got {value}")
        parameters[const.name] = value

    name = namespace.get("name", path.stem)
    if not isinstance(name, str) or not _NAME_RE.match(name):
        raise ModelError(src, "name", f"must be a Python identifier (it names the generated module), got {name!r}")

    return Model(
        name=name,
        family=family.name,
        source=src,
        sha256=hashlib.sha256(raw).hexdigest(),
        text=text,
        functions=functions,
        parameters=parameters,
        h_range=_interval(src, "h_range", namespace.get("h_range", DEFAULT_H_RANGE)),
        h_c_bracket=_interval(src, "h_c_bracket", namespace["h_c_bracket"]) if "h_c_bracket" in namespace else None,
        h_c_guess=_real_number(src, "h_c_guess", namespace["h_c_guess"]) if "h_c_guess" in namespace else None,
        description=str(namespace.get("description", "")).strip(),
    )


def _family_of(src: str, namespace: dict):
    """The registered family whose identifying function (V, phi) the file defines; exactly one must."""
    if "U" not in namespace:
        markers = " or ".join(f"{f.marker} ({f.name})" for f in REGISTRY.values())
        raise ModelError(src, "U", f"not defined: a model must define U(h) and either {markers}")
    found = [f for f in REGISTRY.values() if f.marker in namespace]
    if len(found) > 1:
        raise ModelError(src, "/".join(f.marker for f in found),
                         "both defined: define " + " or ".join(f"{f.marker} for the {f.name} family" for f in found) + ", not both")
    if not found:
        raise ModelError(src, "/".join(f.marker for f in REGISTRY.values()), "neither defined: define "
                         + " or ".join(f"{f.marker}(h) ({f.name} family)" for f in REGISTRY.values()))
    return found[0]


def _execute(src: str, text: str) -> dict:
    try:
        code = compile(text, src, "exec")
    except SyntaxError as exc:
        raise ModelError(src, None, f"syntax error on line {exc.lineno}: {exc.msg}") from None
    namespace: dict = {"__name__": "__model__", "__file__": src}
    try:
        exec(code, namespace)
    except NameError as exc:
        raise ModelError(src, None, f"undefined name while executing the model: {exc}") from None
    except Exception as exc:
        raise ModelError(src, None, f"executing the model raised {type(exc).__name__}: {exc}") from None
    return namespace


def _headway_symbol(src: str, namespace: dict, exprs: list) -> sp.Symbol | None:
    """The model's headway symbol: its ``h`` if it defines one, else the single free symbol."""
    if isinstance(namespace.get("h"), sp.Symbol):
        return namespace["h"]
    free = set().union(*(sp.sympify(e).free_symbols for e in exprs if isinstance(e, sp.Basic | int | float)))
    if len(free) > 1:
        names = ", ".join(sorted(map(str, free)))
        raise ModelError(src, None, f"free symbols {names}: the functions may depend on the headway h only")
    return free.pop() if free else None


def _as_function_of_h(src: str, fname: str, value, headway: sp.Symbol | None) -> sp.Expr:
    try:
        expr = sp.sympify(value, strict=True)
    except (sp.SympifyError, TypeError):
        raise ModelError(src, fname, f"must be a sympy expression of h, got {type(value).__name__}") from None
    if headway is not None:
        expr = expr.subs(headway, H)
    extra = expr.free_symbols - {H}
    if extra:
        names = ", ".join(sorted(map(str, extra)))
        raise ModelError(src, fname, f"depends on {names}: it may depend on the headway h only")
    if expr.has(sp.I) or any(not a.is_real for a in expr.atoms(sp.Number)):
        raise ModelError(src, fname, "has complex constants: U, V and phi must be real functions of h")
    return expr


def _as_constant(src: str, pname: str, value) -> sp.Expr:
    try:
        expr = sp.sympify(value, strict=True)
    except (sp.SympifyError, TypeError):
        raise ModelError(src, pname, f"must be a number, got {type(value).__name__}") from None
    if expr.free_symbols or not expr.is_real:
        raise ModelError(src, pname, f"must be a real constant, got {expr}")
    return expr


def _real_number(src: str, pname: str, value) -> float:
    try:
        x = float(value)
    except (TypeError, ValueError):
        raise ModelError(src, pname, f"must be a real number, got {value!r}") from None
    if x != x or x in (float("inf"), float("-inf")):
        raise ModelError(src, pname, f"must be finite, got {value!r}")
    return x


def _interval(src: str, pname: str, value) -> tuple[float, float]:
    try:
        lo, hi = (_real_number(src, pname, v) for v in value)
    except (TypeError, ValueError):
        raise ModelError(src, pname, f"must be a pair (low, high), got {value!r}") from None
    if not 0 < lo < hi:
        raise ModelError(src, pname, f"must satisfy 0 < low < high, got ({lo}, {hi})")
    return lo, hi
