"""derive's one template environment (Jinja2): every fixed piece of text a generated module holds.

The templates are files of the derive package, named by their path inside it:
``traffic/kernels.py.in`` and ``granular/kernels.py.in`` (the kernels every model of a family
shares, taking the parameters as ``{{ p }}``, the trailing arguments ``, p_f0``),
``codegen/critical.py.in`` (the compiled critical-point search of a parametric module),
``codegen/constants.py.in`` (its ``constants(**values)``), ``codegen/parameters.py.in`` (the
checks of the values a ``constants(**values)`` of either kind takes, included by both),
``codegen/tanh.py.in`` (the vectorisable ``_tanh``) and ``law/module.py.j2`` (the generic part of a
law's module). Undefined names are errors (StrictUndefined) and the text is kept as
written, trailing newline included, so the rendered text is the template with its fields filled in
(generated/ is checked in: a template change shows in ``python -m derive --check``). The runtime
has an environment of its own with the same settings (runtime/core/templates.py): derive and
runtime never import each other.
"""

from __future__ import annotations

import json
from pathlib import Path

import jinja2

ROOT = Path(__file__).resolve().parent.parent  # the derive package: template names are relative to it

ENV = jinja2.Environment(loader=jinja2.FileSystemLoader(ROOT), undefined=jinja2.StrictUndefined,
                         keep_trailing_newline=True, autoescape=False)
ENV.filters["tojson"] = json.dumps  # a string as a Python literal (JSON's quoting is valid Python)


def render(name: str, **fields) -> str:
    """The template ``name`` (relative to the derive package) with its fields filled in."""
    return ENV.get_template(name).render(**fields)


def parameter_suffix(arguments) -> str:
    """The trailing arguments of a kernel call or definition: ``, p_f0, p_s`` (empty without parameters)."""
    return "".join(f", {a}" for a in arguments)
