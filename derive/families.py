"""The model families and their registry: every entry point looks a family up here.

A family is a kind of lattice model with its own functions of the headway and its own
analysis. The registry holds what loading a model file needs (the names that identify the
family, its model constants) and the package that implements the family, imported only when
a model of that family is derived. Each family package provides the same five functions:

* ``derive(model) -> derivation`` (raises :class:`~derive.errors.ModelError`),
* ``verify(derivation) -> dict`` (the VERIFICATION record; raises VerificationError),
* ``render_module(derivation, verification) -> str`` (``generated/NAME.py``),
* ``render_report(derivation, verification) -> str`` (``generated/NAME.md``),
* ``summary(derivation, verification) -> str`` (one line for the command line);

and may provide ``prepare()``: the model-independent part, loaded from derive's cache or computed,
which the command line runs once before it derives several models on the cores.
"""

from __future__ import annotations

from dataclasses import dataclass
from importlib import import_module
from types import ModuleType


@dataclass(frozen=True)
class ModelConstant:
    """A number a family's model file must define besides its functions (e.g. the drag zeta)."""

    name: str
    meaning: str
    positive: bool = True


@dataclass(frozen=True)
class Family:
    """One model family: what identifies its model files and which package derives them."""

    name: str
    functions: tuple[str, ...]  # the functions of h a model defines; the last one identifies the family
    constants: tuple[ModelConstant, ...]
    package: str
    equation: str  # the lattice equation, for messages and docs
    #: "module:function" that loads a model file of this family itself, from the executed file's namespace
    #: (load(src, path, raw, text, namespace, conversions) -> Model); "" for the families of U(h) and one more
    #: function of h, which derive.model loads. A family with its own loader is tried first, by its marker.
    loader: str = ""
    #: "module:function" giving such a family's model at other parameter values (at(model, values, name) -> Model)
    at: str = ""
    #: the arguments of the marker function, for messages ("h" for the families of functions of the headway)
    arguments: str = "h"

    @property
    def marker(self) -> str:
        """The function whose presence in a model file selects this family (V, phi, F)."""
        return self.functions[-1]

    def hook(self, which: str):
        """The function named by :attr:`loader` or :attr:`at` (``which``), imported on first use."""
        module, _, function = getattr(self, which).partition(":")
        return getattr(import_module(module), function)

    def implementation(self) -> ModuleType:
        """The family's package (derive, verify, render_module, render_report, summary)."""
        return import_module(self.package)


REGISTRY: dict[str, Family] = {
    "traffic": Family("traffic", ("U", "V"), (), "derive.traffic",
                      "x_n'' = a [U(x_{n+1} - x_n) V(x_n - x_{n-1}) - x_n'] (eq. rOV)"),
    "granular": Family("granular", ("U", "phi"), (ModelConstant("zeta", "the drag coefficient zeta"),), "derive.granular",
                       "h_n'' = zeta [U~(m_n) - U~(m_{n-1}) - h_n'] + T [phi'(h_{n+1}) + phi'(h_{n-1}) - 2 phi'(h_n)] + f_n "
                       "(eq. 1d_powder)"),
    # a law is identified by F alone (it defines no U): derive.model tries it before the U-based families
    "law": Family("law", ("F",), (), "derive.law",
                  "x_n'' = F(h_n, dv_n, v_n; h_back_n), h_n = x_{n+1} - x_n, dv_n = v_{n+1} - v_n, h_back_n = x_n - x_{n-1}",
                  loader="derive.law.load:load_law", at="derive.law.load:law_at", arguments="h, dv, v, h_back"),
}


def family(name: str) -> Family:
    """The registered family of that name.

    Parameters
    ----------
    name : str
        A key of :data:`REGISTRY` ("traffic", "granular" or "law").

    Returns
    -------
    Family
        Its registry entry.

    Raises
    ------
    KeyError
        An unknown family.
    """
    try:
        return REGISTRY[name]
    except KeyError:
        raise KeyError(f"unknown model family {name!r}; known: {', '.join(REGISTRY)}") from None
