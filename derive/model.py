"""Loading a user's model file into a :class:`Model` (sympy expressions of the headway).

A model file is the user's own Python code and is executed as such (it is trusted, like a
script the user runs). The family follows from the names it defines (:mod:`derive.families`):

* traffic: ``U`` and ``V`` of the headway ``h`` (eq. rOV); ``V = 1`` is the OV model;
* granular: ``U`` (the U~ of eq. 1d_powder), ``phi`` and ``zeta``.

A function may be a sympy expression of h or a Python function of one argument (called
with the symbol h). Optional names: ``name`` (module name of the output; default the file's
stem), ``h_c_bracket`` (a pair bracketing the critical point), ``h_c_guess`` (a starting
point), ``h_range`` (the interval scanned for critical points; default: the model's own
scale, see :mod:`derive.core.critical`) and ``description``.

Decimals. A decimal in a model means that decimal. Every float literal of the file is read,
before the file runs, as the exact Rational of the digits typed (``0.13`` -> 13/100,
``5.0`` -> 5, ``1e-3`` -> 1/1000), so sympy's arithmetic on it stays exact
(``0.13*(h - 5.0) - 1.57`` is 13 h/100 - 111/50, not a sum of rounded doubles). A float made
while the file runs (``3/5``, ``np.float64``) becomes a sympy Float inside an expression;
each is replaced by the Rational with the smaller denominator of (a) the decimal of the
float's shortest repr (0.6 -> 3/5) and (b) the fraction with denominator at most 10^6 that
rounds to the same double (1/3 -> 1/3, where the repr 0.3333333333333333 would give
3333333333333333/10^16). Floats of more than double precision (``Float("0.13", 30)``) use
their own digits. Every conversion is listed in the derivation report, so a model written
with ``0.6`` and one with ``Rational(3, 5)`` give the same generated constants.
"""

from __future__ import annotations

import ast
import difflib
import hashlib
import re
import types
from dataclasses import dataclass, field, replace
from fractions import Fraction
from pathlib import Path

import sympy as sp

from .errors import ModelError
from .families import REGISTRY, Family
from .families import family as family_entry

#: The headway symbol used inside the derivation; a model's own symbol is mapped onto it.
H = sp.Symbol("h", positive=True)

_NAME_RE = re.compile(r"^[A-Za-z_][A-Za-z0-9_]*$")
_MAX_DENOMINATOR = 10**6


@dataclass(frozen=True)
class Conversion:
    """One decimal literal of a model replaced by its exact rational (see the module docstring)."""

    where: str  # the model name it occurs in: "U", "zeta", ...
    literal: str  # as the float prints
    value: sp.Rational


@dataclass(frozen=True)
class Model:
    """A model as the derivation sees it: sympy expressions in :data:`H` plus settings."""

    name: str
    family: str  # a key of derive.families.REGISTRY
    source: str  # the path as given by the user
    sha256: str  # of the file's bytes
    text: str
    functions: dict[str, sp.Expr]  # "U", "V" (traffic) or "U", "phi" (granular)
    constants: dict[str, sp.Expr] = field(default_factory=dict)  # model constants such as zeta
    h_range: tuple[float, float] | None = None  # None: scan on the model's own scale
    h_c_bracket: tuple[float, float] | None = None
    h_c_guess: float | None = None
    description: str = ""
    conversions: tuple[Conversion, ...] = ()
    label: str | None = None  # the path the outputs record (derive.codegen.files.model_label); set by the CLI
    parameters: dict[str, sp.Rational] = field(default_factory=dict)  # free symbols of the family, with defaults
    parameter_ranges: dict[str, tuple[sp.Rational, sp.Rational]] = field(default_factory=dict)
    #: the sign a parameter's symbol declares ("positive", "nonnegative", "negative", "nonpositive"): values
    #: given with --set or bind() are held to it (symbols("a", positive=True) means a > 0)
    parameter_signs: dict[str, str] = field(default_factory=dict)
    family_name: str | None = None  # set on a fixed-value model made from a parametric one (see at)
    control: str | None = None  # a law's control parameter (family "law"; derive.law.load)
    h_min: sp.Expr | None = None  # a law's declared minimum headway (its car length): at or below it cars collide
    linear_only: bool = False  # a law derived for its linear map only (``--linear-only``)

    @property
    def symbols(self) -> dict[str, sp.Symbol]:
        """The parameters' symbols, as they appear in the functions."""
        return {name: parameter_symbol(name) for name in self.parameters}

    def at(self, values: dict | None = None, name: str | None = None) -> Model:
        """The fixed-value model at the given parameter values (the defaults for the others)."""
        if not self.parameters:
            return self
        entry = family_entry(self.family)
        if entry.at:  # e.g. a law keeps every parameter symbolic (the control above all): new defaults
            return entry.hook("at")(self, values or {}, name)
        unknown = set(values or {}) - set(self.parameters)
        if unknown:
            raise ModelError(self.source, "parameters", f"{', '.join(sorted(unknown))}: not a parameter of the model "
                                                        f"(it has {', '.join(self.parameters)})")
        chosen = {**self.parameters, **{k: as_rational(v) for k, v in (values or {}).items()}}
        check_signs(self.source, "--set", self.parameter_signs, chosen)
        subs = {parameter_symbol(k): v for k, v in chosen.items()}
        return replace(self, name=name or self.name, functions={k: f.subs(subs) for k, f in self.functions.items()},
                       parameters={}, parameter_ranges={}, family_name=self.name,
                       description=(self.description + "\n\n" if self.description else "")
                       + "Parameters: " + ", ".join(f"{k} = {v}" for k, v in chosen.items()))


def as_rational(value) -> sp.Rational:
    """A number given on the command line or in Python, as the exact rational it denotes (see the module docstring)."""
    if isinstance(value, str):
        return sp.Rational(value.strip())
    if isinstance(value, float):
        return exact_rational(sp.Float(value))
    return sp.Rational(value)


def parameter_symbol(name: str) -> sp.Symbol:
    """The canonical symbol of a model parameter (real; a model's own symbol is mapped onto it)."""
    return sp.Symbol(name, real=True)


def load_model(path: str | Path) -> Model:
    """Execute a model file and return its :class:`Model`; raise :class:`ModelError` if unusable.

    Parameters
    ----------
    path : str or Path
        The model file (``.py``; executed as the user's own code).

    Returns
    -------
    Model
        Its functions as sympy expressions of :data:`H`, its constants, settings and parameters.

    Raises
    ------
    ModelError
        An unreadable or unusable model (the message names the file, the function and the condition).
    """
    path = Path(path)
    src = str(path)
    try:
        raw = path.read_bytes()
    except OSError as exc:
        raise ModelError(src, None, f"cannot read the model file ({exc.strerror or exc})") from None
    if path.suffix != ".py":
        raise ModelError(src, None, "a model file is a Python file ending in .py")
    text = raw.decode("utf-8", errors="replace")
    conversions: list[Conversion] = []
    namespace = _execute(src, text, conversions)
    refuse_misspelled_names(src, namespace)
    for entry in REGISTRY.values():  # a family that loads its own files (a general acceleration law: derive.law)
        if entry.loader and entry.marker in namespace:
            return entry.hook("loader")(src, path, raw, text, namespace, conversions)

    family = _family_of(src, namespace)
    headway = _headway_symbol(src, namespace, family)
    parameters, ranges, own = _parameters(src, namespace, headway, conversions)
    signs = parameter_signs(src, namespace, parameters)
    functions = {}
    for fname in family.functions:
        expr = _as_function_of_h(src, fname, namespace[fname], headway, own)
        functions[fname] = _exact_decimals(expr, fname, conversions)
    constants: dict[str, sp.Expr] = {}
    for const in family.constants:
        if const.name not in namespace:
            raise ModelError(src, const.name, f"not defined: the {family.name} family needs {const.meaning} "
                                              f"{const.name}{' > 0' if const.positive else ''}: add {const.name} = ... to the file")
        value = _exact_decimals(_as_constant(src, const.name, namespace[const.name], const.meaning), const.name, conversions)
        if const.positive and not value > 0:
            raise ModelError(src, const.name, f"must be positive, got {value}")
        constants[const.name] = value

    return Model(
        name=_model_name(src, path, namespace),
        family=family.name,
        source=src,
        sha256=hashlib.sha256(raw).hexdigest(),
        text=text,
        functions=functions,
        constants=constants,
        h_range=_interval(src, "h_range", namespace["h_range"]) if "h_range" in namespace else None,
        h_c_bracket=_interval(src, "h_c_bracket", namespace["h_c_bracket"]) if "h_c_bracket" in namespace else None,
        h_c_guess=headway_guess(src, namespace),
        description=str(namespace.get("description", "")).strip(),
        conversions=tuple(conversions),
        parameters=parameters,
        parameter_ranges=ranges,
        parameter_signs=signs,
    )


def _parameters(src: str, namespace: dict, headway, conversions: list[Conversion]):
    """``parameters = {f0: 0.5}`` (symbols or names as keys) and the optional ``parameter_ranges``:
    their defaults and ranges as exact rationals, and the model's own symbols mapped to the canonical ones."""
    declared = namespace.get("parameters", {})
    if not isinstance(declared, dict):
        raise ModelError(src, "parameters", f"must be a dict {{symbol or name: default}}, got {type(declared).__name__}")
    defaults: dict[str, sp.Rational] = {}
    own: dict[sp.Symbol, sp.Symbol] = {}
    for key, value in declared.items():
        name = key.name if isinstance(key, sp.Symbol) else key
        if not isinstance(name, str) or not _NAME_RE.match(name) or name == "h" or (headway is not None and name == str(headway)):
            raise ModelError(src, "parameters", f"a key must be a symbol or a name other than the headway, got {key!r}")
        if name in defaults:
            raise ModelError(src, "parameters", f"{name} is given twice")
        number = _as_constant(src, f"parameters[{name}]", value, "its default value")
        defaults[name] = _exact_decimals(number, f"parameter {name}", conversions)
        for sym in ([key] if isinstance(key, sp.Symbol) else []) + [v for k, v in namespace.items()
                                                                     if isinstance(v, sp.Symbol) and v.name == name]:
            own[sym] = parameter_symbol(name)
    ranges: dict[str, tuple[sp.Rational, sp.Rational]] = {}
    declared_ranges = namespace.get("parameter_ranges", {})
    if not isinstance(declared_ranges, dict):
        raise ModelError(src, "parameter_ranges", f"must be a dict {{symbol or name: (low, high)}}, got {type(declared_ranges).__name__}")
    for key, pair in declared_ranges.items():
        name = key.name if isinstance(key, sp.Symbol) else key
        if name not in defaults:
            raise ModelError(src, "parameter_ranges", f"{name!r} is not a declared parameter (parameters = {{...}})")
        try:
            lo, hi = (_exact_decimals(_as_constant(src, f"parameter_ranges[{name}]", v), f"range of {name}", conversions)
                      for v in pair)
        except (TypeError, ValueError):
            raise ModelError(src, "parameter_ranges", f"{name}: must be a pair (low, high), got {pair!r}") from None
        if not lo < defaults[name] < hi:
            raise ModelError(src, "parameter_ranges", f"{name}: the range ({lo}, {hi}) must contain the default {defaults[name]}")
        ranges[name] = (lo, hi)
    return defaults, ranges, own


#: sympy's sign assumptions a parameter's symbol may carry, strongest first, and what each requires of a value
SIGNS = {"positive": lambda x: x > 0, "negative": lambda x: x < 0, "nonnegative": lambda x: x >= 0,
         "nonpositive": lambda x: x <= 0}


def parameter_signs(src: str, namespace: dict, defaults: dict) -> dict[str, str]:
    """{name: sign} of the parameters whose symbols declare one (``symbols("a", positive=True)``), each default
    checked against it; a name whose symbols declare different signs is refused."""
    signs: dict[str, str] = {}
    declared = namespace.get("parameters", {})
    for name in defaults:
        symbols = {k for k in declared if isinstance(k, sp.Symbol) and k.name == name}
        symbols |= {v for v in namespace.values() if isinstance(v, sp.Symbol) and v.name == name}
        found = {next((sign for sign in SIGNS if getattr(sym, f"is_{sign}")), None) for sym in symbols} - {None}
        if len(found) > 1:
            raise ModelError(src, "parameters", f"{name}: its symbols declare different signs ({', '.join(sorted(found))})")
        if found:
            signs[name] = found.pop()
    check_signs(src, "parameters", signs, defaults, what="the default")
    return signs


def check_signs(src: str, where: str, signs: dict[str, str], values: dict, what: str = "") -> None:
    """ModelError naming the first value that breaks the sign its parameter's symbol declares."""
    for name, sign in signs.items():
        if name in values and not SIGNS[sign](values[name]):
            raise ModelError(src, where, f"{what + ' ' if what else ''}{name} = {values[name]} must be {sign} (the model "
                                         f"declares symbols({name!r}, {sign}=True))")


def exact_rational(x: sp.Float) -> sp.Rational:
    """The exact rational a Float stands for (the rule of the module docstring)."""
    if x._prec > 53:  # more digits than a double: the user's own decimal digits
        return sp.Rational(str(x))
    value = float(x)
    decimal = Fraction(repr(value))
    small = Fraction(value).limit_denominator(_MAX_DENOMINATOR)
    best = small if float(small) == value and small.denominator < decimal.denominator else decimal
    return sp.Rational(best.numerator, best.denominator)


def _exact_decimals(expr: sp.Expr, where: str, conversions: list[Conversion]) -> sp.Expr:
    """expr with every Float replaced by :func:`exact_rational`, each replacement recorded."""
    floats = sorted(expr.atoms(sp.Float), key=lambda f: (float(f), f._prec))
    if not floats:
        return expr
    mapping = {f: exact_rational(f) for f in floats}
    conversions += [Conversion(where, _float_text(f), r) for f, r in mapping.items()]
    return expr.xreplace(mapping)


def _float_text(x: sp.Float) -> str:
    return repr(float(x)) if x._prec <= 53 else str(x)


def _model_name(src: str, path: Path, namespace: dict) -> str:
    if "name" in namespace:
        name = namespace["name"]
        if not isinstance(name, str) or not _NAME_RE.match(name):
            raise ModelError(src, "name", f"must be a Python identifier (it names the generated module), got {name!r}")
        return name
    if not _NAME_RE.match(path.stem):
        suggestion = re.sub(r"\W", "_", path.stem)
        suggestion = suggestion if _NAME_RE.match(suggestion) else f"model_{suggestion}"
        raise ModelError(src, "name", f"the file name {path.stem!r} is not a Python identifier, and it would name the "
                                      f"generated module: add name = \"{suggestion}\" to the file (or rename it)")
    return path.stem


def _family_of(src: str, namespace: dict) -> Family:
    """The registered family whose identifying function (V, phi) the file defines; exactly one must."""
    of_h = [f for f in REGISTRY.values() if not f.loader]  # the families of U(h) and one more function of h
    if "U" not in namespace:
        markers = " or ".join(f"{f.marker} ({f.name})" for f in of_h)
        own = "".join(f", or a {f.name} {f.marker} ({f.arguments})" for f in REGISTRY.values() if f.loader)
        raise ModelError(src, "U", f"not defined: a model must define U(h) and either {markers}{own}")
    found = [f for f in of_h if f.marker in namespace]
    if len(found) > 1:
        raise ModelError(src, "/".join(f.marker for f in found),
                         "both defined: define " + " or ".join(f"{f.marker} for the {f.name} family" for f in found) + ", not both")
    if not found:
        raise ModelError(src, "/".join(f.marker for f in of_h), "neither defined: define "
                         + " or ".join(f"{f.marker}(h) ({f.name} family)" for f in of_h))
    return found[0]


_NUMERIC_HINT = ("numpy and math functions cannot take the sympy symbol h: use sympy's functions instead "
                 "(from sympy import tanh, exp, sqrt, ...; not np.tanh or math.tanh)")


def _numeric_library_error(exc: Exception) -> bool:
    """True for the errors numpy ufuncs and math functions raise on a sympy symbol."""
    text = str(exc)
    return isinstance(exc, TypeError | AttributeError) and (
        "ufunc" in text or "Cannot convert expression to float" in text or "has no callable" in text)


class _ExactDecimals(ast.NodeTransformer):
    """Float literals become calls __decimal__("digits as typed"), recorded in order."""

    def __init__(self, text: str) -> None:
        self.text = text
        self.literals: list[str] = []

    def visit_Constant(self, node: ast.Constant):
        if type(node.value) is not float:
            return node
        typed = ast.get_source_segment(self.text, node) or repr(node.value)
        self.literals.append(typed)
        call = ast.Call(ast.Name("__decimal__", ast.Load()), [ast.Constant(typed)], [])
        return ast.copy_location(call, node)


def _decimal(typed: str) -> sp.Rational:
    return sp.Rational(typed.replace("_", ""))


#: The settings of a model file whose misspelling is refused (it would be ignored); ``control`` for a law only.
SETTINGS = ("parameters", "parameter_ranges", "h_range", "h_c_bracket", "h_c_guess")


def refuse_misspelled_names(src: str, namespace: dict) -> None:
    """Refuse a top-level name that is a near miss of a setting the file does not define (h_c_gues, h_rnage,
    paramters): a misspelt setting would silently be ignored. The file's own helper names are free, a near miss of a
    setting that is defined too (parameters_si beside parameters) included."""
    settings = SETTINGS + (("control", "h_min") if "F" in namespace else ())
    absent = [k for k in settings if k not in namespace]
    for name in namespace:
        if name.startswith("_") or name in settings or isinstance(namespace[name], types.ModuleType | sp.Symbol):
            continue
        close = difflib.get_close_matches(name, absent, n=1, cutoff=0.85)
        if close:
            raise ModelError(src, name, f"not a setting of a model file: did you mean {close[0]}? (it would be ignored)")


def _execute(src: str, text: str, conversions: list[Conversion]) -> dict:
    try:
        tree = ast.parse(text, src)
    except SyntaxError as exc:
        raise ModelError(src, None, f"syntax error on line {exc.lineno}: {exc.msg}") from None
    except ValueError as exc:  # e.g. null bytes
        raise ModelError(src, None, f"not a readable Python file ({exc})") from None
    decimals = _ExactDecimals(text)
    code = compile(ast.fix_missing_locations(decimals.visit(tree)), src, "exec")
    conversions += [Conversion("the file", typed, _decimal(typed)) for typed in dict.fromkeys(decimals.literals)
                    if _decimal(typed) != int(_decimal(typed)) or "." in typed or "e" in typed.lower()]
    namespace: dict = {"__name__": "__model__", "__file__": src, "__decimal__": _decimal}
    try:
        exec(code, namespace)
    except SystemExit as exc:
        raise ModelError(src, None, f"the model file called exit ({exc.code!r}) while it was executed: a model file "
                                    "should only define its functions and settings") from None
    except NameError as exc:
        raise ModelError(src, None, f"undefined name while executing the model: {exc}") from None
    except Exception as exc:
        if _numeric_library_error(exc):
            raise ModelError(src, None, _NUMERIC_HINT) from None
        raise ModelError(src, None, f"executing the model raised {type(exc).__name__}: {exc}") from None
    return namespace


def _headway_symbol(src: str, namespace: dict, family: Family) -> sp.Symbol | None:
    """The model's headway symbol: its ``h`` if it defines one, else the single free symbol."""
    if isinstance(namespace.get("h"), sp.Symbol):
        return namespace["h"]
    declared = {k.name if isinstance(k, sp.Symbol) else k for k in (namespace.get("parameters") or {})} \
        if isinstance(namespace.get("parameters"), dict) else set()
    exprs = [namespace[n] for n in family.functions]
    free = set().union(*(sp.sympify(e).free_symbols for e in exprs if isinstance(e, sp.Basic | int | float)))
    free = {s for s in free if s.name not in declared}
    if len(free) > 1:
        names = ", ".join(sorted(map(str, free)))
        raise ModelError(src, None, f"free symbols {names}: the functions may depend on the headway h and on declared "
                                    "parameters only (add parameters = {name: default} to the file)")
    return free.pop() if free else None


def _sympy_object_hint(name: str, value) -> str | None:
    """A hint when a model name is bound to one of sympy's own functions (e.g. by `from sympy import *`)."""
    if isinstance(value, sp.FunctionClass) or (isinstance(value, type) and issubclass(value, sp.Basic)):
        return (f"is sympy's {getattr(value, '__name__', value)} (from `from sympy import *`?), not a number or "
                f"expression of the model: define {name} = ... in the file")
    return None


def _as_function_of_h(src: str, fname: str, value, headway: sp.Symbol | None, own: dict | None = None) -> sp.Expr:
    hint = _sympy_object_hint(fname, value)
    if hint:
        raise ModelError(src, fname, hint)
    if isinstance(value, types.FunctionType | types.LambdaType):  # a Python function of the headway
        try:
            value = value(headway if headway is not None else H)
        except Exception as exc:
            if _numeric_library_error(exc):
                raise ModelError(src, fname, _NUMERIC_HINT) from None
            raise ModelError(src, fname, f"calling it with the symbol h raised {type(exc).__name__}: {exc}") from None
    if type(value).__module__ == "numpy" and not hasattr(value, "is_real"):
        raise ModelError(src, fname, f"is a numpy {type(value).__name__}, not a sympy expression: {_NUMERIC_HINT}")
    try:
        expr = sp.sympify(value, strict=True)
    except (sp.SympifyError, TypeError):
        raise ModelError(src, fname, f"must be a sympy expression of h, got {type(value).__name__}") from None
    if not isinstance(expr, sp.Expr):
        raise ModelError(src, fname, f"must be a sympy expression of h, got {type(expr).__name__} {expr}")
    if headway is not None:
        expr = expr.subs(headway, H)
    expr = expr.xreplace(own or {})
    extra = expr.free_symbols - {H} - set((own or {}).values())
    if extra:
        names = ", ".join(sorted(map(str, extra)))
        raise ModelError(src, fname, f"depends on {names}: it may depend on the headway h only, or declare "
                                     f"parameters = {{{', '.join(repr(n) + ': default' for n in sorted(map(str, extra)))}}}")
    if expr.has(sp.I) or any(not a.is_real for a in expr.atoms(sp.Number)) or _complex_constant(expr):
        raise ModelError(src, fname, "has complex constants: U, V and phi must be real functions of h")
    for bad in (sp.zoo, sp.oo, -sp.oo, sp.nan):
        if expr.has(bad):
            raise ModelError(src, fname, f"contains {bad}: the function must be finite")
    return expr


def _complex_constant(expr: sp.Expr) -> bool:
    """True when a constant part of expr (no h in it) is not real, e.g. sqrt(tanh(2) - 1)."""
    for sub in sp.preorder_traversal(expr):
        if isinstance(sub, sp.Expr) and not sub.free_symbols and not sub.is_Number:
            value = complex(sub.evalf(30))
            if abs(value.imag) > 1e-25 * max(1.0, abs(value.real)):
                return True
    return False


def _as_constant(src: str, pname: str, value, meaning: str = "") -> sp.Expr:
    hint = _sympy_object_hint(pname, value)
    if hint:
        raise ModelError(src, pname, hint.replace("not a number or expression of the model", f"not a number ({meaning})"))
    try:
        expr = sp.sympify(value, strict=True)
    except (sp.SympifyError, TypeError):
        raise ModelError(src, pname, f"must be a number, got {type(value).__name__}") from None
    if not isinstance(expr, sp.Expr) or expr.free_symbols or not expr.is_real or not expr.is_finite:
        raise ModelError(src, pname, f"must be a real, finite constant, got {expr}")
    return expr


def _real_number(src: str, pname: str, value) -> float:
    try:
        x = float(value)
    except (TypeError, ValueError):
        raise ModelError(src, pname, f"must be a real number, got {value!r}") from None
    if x != x or x in (float("inf"), float("-inf")):
        raise ModelError(src, pname, f"must be finite, got {value!r}")
    return x


def headway_guess(src: str, namespace: dict) -> float | None:
    """``h_c_guess``, a positive headway, or None."""
    if "h_c_guess" not in namespace:
        return None
    x = _real_number(src, "h_c_guess", namespace["h_c_guess"])
    if not x > 0:
        raise ModelError(src, "h_c_guess", f"must be a positive headway, got {namespace['h_c_guess']!r}")
    return x


def _interval(src: str, pname: str, value) -> tuple[float, float]:
    try:
        lo, hi = (_real_number(src, pname, v) for v in value)
    except (TypeError, ValueError):
        raise ModelError(src, pname, f"must be a pair (low, high), got {value!r}") from None
    if not 0 < lo < hi:
        raise ModelError(src, pname, f"must satisfy 0 < low < high, got ({lo}, {hi})")
    return lo, hi
