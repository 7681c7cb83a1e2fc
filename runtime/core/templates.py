"""The runtime's one template environment (Jinja2): the RK4 skeleton and the families' parts.

``runtime/core/rk4.py.in`` and ``runtime/<family>/stepper.py.in`` are Jinja2 templates, named by
their path inside the runtime package (``core/rk4.py.in``). Undefined names are errors
(StrictUndefined), and the text is kept as written, trailing newline included, so a rendered
stepper is exactly the template with its fields filled in. derive has an environment of its own
(derive/codegen/templates.py) with the same settings: derive and runtime never import each other.
"""

from __future__ import annotations

from pathlib import Path

import jinja2

ROOT = Path(__file__).resolve().parent.parent  # the runtime package: template names are relative to it

ENV = jinja2.Environment(loader=jinja2.FileSystemLoader(ROOT), undefined=jinja2.StrictUndefined,
                         keep_trailing_newline=True, autoescape=False)


def template_name(path: Path) -> str:
    """The name of a template file of the runtime package in :data:`ENV` (``traffic/stepper.py.in``)."""
    return Path(path).resolve().relative_to(ROOT).as_posix()


def render(name: str, **fields) -> str:
    """The template ``name`` (relative to the runtime package) with its fields filled in."""
    return ENV.get_template(name).render(**fields)
