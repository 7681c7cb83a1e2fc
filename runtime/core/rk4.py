"""One RK4 ring skeleton for every family: the template ``rk4.py.in`` and its compiled steppers.

Both lattices of the paper are second-order rings, x_i'' = F_i(x, x') with x_i' = v_i: the
traffic lattice in the headway deviations r (eq. rOV2), the granular one in the headways h
(eq. 1d_powder). The state maps differ, the scheme does not. So the classical RK4 step (the
four stages and their slopes, the update with the weights 1/6, 1/3, 1/3, 1/6, the flush of
vanishing velocities, the health check and its status codes, the steps of a chunk that may
begin and end inside a sample, the copy into aligned rows) is written once, in ``rk4.py.in``,
and each family supplies its part as a template of its own (``runtime/<family>/stepper.py.in``;
both are Jinja2 templates of the runtime's one environment, :mod:`runtime.core.templates`):
the model pass per stage, the slope of a site, the headway of a state, the noise of a step, an
auxiliary pair riding along (the granular centre of mass) and the observables of a sample. The
family part is inserted into the skeleton; the rendered module is one file per generated
module, compiled and cached by numba (:mod:`runtime.core.compile`), and plain Python that a
linter reads (``ruff check --select F,E9`` on every rendered stepper is a test).

Parameters of a parametric model (``PARAMETERS = {'f0': 0.5}``, kernels ``site(y, p_f0)``) are
not rendered as numbers: the family part calls its kernels with ``{{ param_args }}`` (``, p_f0``)
after ``{{ unpack_params }}`` (``p_f0 = params[0]``) read them from the float64 ``params`` argument,
so one compiled stepper serves every value (:func:`runtime.core.bound.parameter_values`), and a
model without parameters gets exactly the code it had before (an unused, empty ``params``).

Why the steppers do not call the generated ``rhs`` four times per step: dx/dt = v, so RK4's
position slopes are the stage velocities v + c k, which need not be stored; each stage is then
one model pass (the expensive part: a tanh per site) and one cheap pass that forms the slopes
and the next stage's headways, and the update and the health check ride on the fourth stage's
cheap pass. Against ``rhs`` plus separate stage updates that is about half the loads and
stores. The arithmetic is the textbook scheme's, operation for operation up to fused
multiply-adds; the tests compare every family's stepper with RK4 on the generated
``rhs_reference``, the plain-Python oracle.

Subnormal numbers. Where neighbouring headways are bit-identical (a relaxed plateau of eq.
rOV2, whose stage headways h + r round to the spacing of h; a quiet granular ring), the slopes
reduce to -rate v and the velocities decay by ~e^(-rate) per unit time, through 2.2e-308 into
subnormal numbers, on which x86 arithmetic is many times slower (4096 cars at eps = 1/16 from
the paper's profile: half the velocities subnormal by t = 2000, a step 10-15x slower). The
update pass sets v to 0 below TINY = 1e-250 (a compare and a blend). From |v| >= TINY or 0,
every value of the next step is 0 or above TINY dt 2^-53 / 6 ~ 1e-270, never subnormal;
differences of the O(1) headways are multiples of 2^-53 or more. x is not flushed: it only
moves by the vanishing velocities and stops at its plateau value. The flushed values are 250
orders of magnitude below any physical scale, and the results do not depend on the machine's
floating-point mode (the alternative, FTZ/DAZ in MXCSR around the call, is x86-only and
changes the arithmetic of the whole thread).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from types import ModuleType
from typing import ClassVar

import numpy as np

from . import templates
from .aligned import aligned_rows
from .bound import parameter_values
from .compile import STATUS_COLLISION, STATUS_NONFINITE, STATUS_OK, compiled_source, template_fields
from .errors import UsageError

SKELETON = "core/rk4.py.in"  # in the runtime's template environment (runtime.core.templates)
CORE_ROWS = 6  # x, v, y, k1, k2, k3 (rk4.py.in)


def parameter_fields(mod: ModuleType) -> dict[str, str]:
    """The template's parameter fields: ``param_args`` (the trailing arguments of a kernel call, ``, p_f0``)
    and ``unpack_params`` (one statement reading them from ``params``, or a comment without parameters)."""
    names = [f"p_{name}" for name in getattr(mod, "PARAMETERS", {})]
    if not names:
        return {"param_args": "", "unpack_params": "# the model has no parameters"}
    values = ", ".join(f"params[{j}]" for j in range(len(names)))
    return {"param_args": "".join(f", {n}" for n in names), "unpack_params": f"{', '.join(names)} = {values}"}


def render(family: str, template: Path, mod: ModuleType, family_rows: int, family_fields: dict | None = None,
           ghost: int = 0) -> str:
    """The stepper module of a generated module: the family's part (``template``, with its ``family_rows``
    scratch rows, the family stepper class's ``FAMILY_ROWS``, and its own ``family_fields``, the class's
    :meth:`RingStepper.family_fields`) inside the skeleton (with the class's ``GHOST``)."""
    fields = {**template_fields(mod), **parameter_fields(mod)}
    part = templates.render(templates.template_name(template), family_rows=family_rows, **fields,
                            **(family_fields or {})).strip("\n")
    return templates.render(SKELETON, family=part, family_name=family, family_template=f"runtime/{family}/{template.name}",
                            ghost=int(ghost),
                            core_rows=CORE_ROWS, status_ok=STATUS_OK, status_nonfinite=STATUS_NONFINITE,
                            status_collision=STATUS_COLLISION, **fields)


@dataclass(frozen=True)
class RingStepper:
    """A generated module and its compiled RK4 ring stepper (the family classes add typed calls).

    ``compiled.advance_steps(x, v, aux, base, coef, dt, n_steps, first_step, steps_per_sample, work,
    params, forcing, obs)`` is the compiled call (rk4.py.in); ``params`` holds the model's parameter
    values (:func:`~runtime.core.bound.parameter_values`, empty without parameters)."""

    #: The family part's scratch rows after the skeleton's CORE_ROWS (defined here, rendered into the template).
    FAMILY_ROWS: ClassVar[int]
    #: Columns of the rows beyond the sites (rk4.py.in's GHOST: 1 for a family whose slope reads the stage row y).
    GHOST: ClassVar[int] = 0

    model: ModuleType
    compiled: ModuleType
    params: np.ndarray = field(repr=False)

    @classmethod
    def family_fields(cls, mod: ModuleType) -> dict[str, str]:
        """Fields of the family's part beyond the shared ones, for the module ``mod`` (none by default)."""
        return {}

    @property
    def work_rows(self) -> int:
        return CORE_ROWS + self.FAMILY_ROWS

    def workspace(self, n: int) -> np.ndarray:
        """The scratch rows of a call on n sites (allocate once per run, never per call)."""
        return aligned_rows(self.work_rows, n + self.GHOST)

    def check_call(self, x: np.ndarray, v: np.ndarray, work: np.ndarray, n_steps: int, first_step: int,
                   steps_per_sample: int, records: dict[str, np.ndarray]) -> None:
        """Refuse a call the compiled loop would run out of bounds (it checks nothing, for speed): state
        arrays of different lengths or not float64, a workspace too small, or a record array shorter
        than the samples the call completes. Once per call (a chunk of steps), not per step."""
        n = x.shape[0]
        if x.dtype != np.float64 or v.dtype != np.float64 or v.shape != (n,) or x.ndim != 1:
            raise UsageError(f"the state must be two float64 arrays of one length (got {x.dtype}{x.shape}, "
                             f"{v.dtype}{v.shape})")
        if work.ndim != 2 or work.shape[0] < self.work_rows or work.shape[1] < n + self.GHOST:
            raise UsageError(f"workspace of shape {work.shape}: need at least ({self.work_rows}, {n + self.GHOST}) "
                             "(stepper.workspace(n))")
        if n_steps < 0 or first_step < 0 or steps_per_sample < 1:
            raise UsageError(f"n_steps = {n_steps}, first_step = {first_step}, steps_per_sample = "
                             f"{steps_per_sample}: need n_steps, first_step >= 0 and steps_per_sample >= 1")
        samples = (first_step + n_steps) // steps_per_sample
        for name, array in records.items():
            if array.shape[0] < samples:
                raise UsageError(f"{name} has {array.shape[0]} samples; this call records sample "
                                 f"{samples - 1} (length >= {samples} needed)")


def compile_stepper(cls: type[RingStepper], family: str, template: Path, mod: ModuleType, prefix: str) -> RingStepper:
    """The family's stepper ``cls`` for the generated module ``mod`` (a plain or a bound one): rendered and
    compiled once per generated file, and given the parameter values ``mod`` stands for."""
    compiled = compiled_source(render(family, template, mod, cls.FAMILY_ROWS, cls.family_fields(mod), cls.GHOST), mod,
                                prefix)
    return cls(mod, compiled, np.array(parameter_values(mod), dtype=np.float64))
