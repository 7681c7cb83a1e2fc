"""Classical RK4 with a fixed step, the whole time loop compiled (one call per chunk).

numba cannot cache a function that takes another jitted function as an argument, nor a
closure (numba issues 2065, 2956, 6251). So, as JiTCODE does, the stepping scheme is kept
here as source text (:data:`STEPPER_TEMPLATE`) and, for each generated module, written
once to a small module in a cache folder that imports that model's ``site`` kernel (U and
V of one headway) as a global; numba then caches it like any other function. The file
name carries a hash of both the generated module and the template, so a regenerated model
or a changed scheme gets new code, and compile time does not depend on N.

The loop advances ``r`` (headway deviations from the mean h) and ``v = dr/dt`` in place,
records the headway extremes h + max r and h + min r every ``steps_per_sample`` steps, and
after every step stops at the first non-finite value or non-positive headway (a
collision), reporting the step and the car.

Why the stepper applies eq. (rOV2) itself (through ``site``) rather than calling the
generated ``rhs`` four times per step: dr/dt = v, so RK4's position slopes are the stage
velocities v + c k, which need not be stored; each stage is then one pass evaluating the
model (the only expensive part: a tanh per car) and one cheap pass that forms the
accelerations and the next stage's headways, and the update and the blow-up check ride
on the fourth stage's cheap pass. Against ``rhs`` plus separate stage updates that
is about half the loads and stores. The arithmetic is the textbook scheme's, operation
for operation up to fused multiply-adds (``tests/test_runtime.py`` compares it with RK4 on
``rhs_reference``).
"""

from __future__ import annotations

import hashlib
import os
import sys
import tempfile
from dataclasses import dataclass
from pathlib import Path
from types import ModuleType

import numpy as np

from .loader import load_generated, module_name

STATUS_OK, STATUS_NONFINITE, STATUS_COLLISION = 0, 1, 2
WORK_ROWS = 5  # rows of the scratch array: headways y, products g, slopes k1, k2, k3

STEPPER_TEMPLATE = '''"""RK4 stepper for {generated} (written by runtime.integrate; do not edit)."""
import math

from numba import njit

from {module} import site

# the generated modules' flags: multiply-adds may be fused, nothing is reassociated, and
# NaN and infinity keep their meaning (the blow-up check relies on them)
FAST = {{"nsz", "arcp", "contract", "afn"}}


@njit(cache=True, fastmath=FAST, error_model="numpy")
def products(y, g):
    """g[i] = U(y_i) V(y_(i-1)) on the ring of headways y, so that dv_i/dt = a [g_(i+1) - g_i - v_i].

    The one pass per stage that evaluates the model. It is a function of its own, not
    inlined into advance: the loop is bound by the arithmetic of site (its tanh), and
    anything more inside it, or live across it, costs registers (LLVM then reloads the
    tanh's constants every iteration). V of the car behind is carried from the previous
    iteration, a first-order recurrence that LLVM vectorises.
    """
    n = y.shape[0]
    _, v_behind = site(y[n - 1])
    for i in range(n):
        u, v_here = site(y[i])
        g[i] = u * v_behind
        v_behind = v_here


@njit(fastmath=FAST, error_model="numpy", inline="always")
def _stage(r, v, g, k_prev, c_prev, k, c_next, y, a, h, i, ahead):
    """Car i at an RK4 stage: its velocity v + c_prev k_prev, its slope k = dv/dt from g,
    and its headway at the next stage, h + r + c_next (velocity), into y."""
    tv = v[i] + c_prev * k_prev[i]
    k[i] = a * (g[ahead] - g[i] - tv)
    y[i] = h + (r[i] + c_next * tv)


@njit(fastmath=FAST, error_model="numpy", inline="always")
def _stage_pass(r, v, g, k_prev, c_prev, k, c_next, y, a, h):
    n = r.shape[0]
    for i in range(n - 1):
        _stage(r, v, g, k_prev, c_prev, k, c_next, y, a, h, i, i + 1)
    _stage(r, v, g, k_prev, c_prev, k, c_next, y, a, h, n - 1, 0)


@njit(fastmath=FAST, error_model="numpy", inline="always")
def _finish(r, v, g, k1, k2, k3, y, a, h, dt, half, sixth, i, ahead):
    """Car i after the fourth stage: the RK4 update of r_i, v_i, and its next headway into y.

    The position slopes are the stage velocities v, v + dt/2 k1, v + dt/2 k2, v + dt k3.
    Returns False if r_i or v_i is no longer finite or the headway h + r_i is not positive.
    """
    v2 = v[i] + half * k1[i]
    v3 = v[i] + half * k2[i]
    v4 = v[i] + dt * k3[i]
    k4 = a * (g[ahead] - g[i] - v4)
    r_new = r[i] + sixth * (v[i] + 2.0 * (v2 + v3) + v4)
    v_new = v[i] + sixth * (k1[i] + 2.0 * (k2[i] + k3[i]) + k4)
    r[i] = r_new
    v[i] = v_new
    y[i] = h + r_new
    return (h + r_new > 0.0) & (abs(r_new) < math.inf) & (abs(v_new) < math.inf)


@njit(cache=True, fastmath=FAST, error_model="numpy")
def advance(r, v, a, h, dt, n_samples, steps_per_sample, work, h_max, h_min):
    """RK4 for n_samples * steps_per_sample steps in place; returns (status, step, car).

    work is a (5, N) scratch array; h_max[k], h_min[k] receive the headway extremes after
    sample k. status: 0 ok, 1 a non-finite value, 2 a headway <= 0 (collision). r and v
    must be finite on entry (stage 1 reads its velocity as v + 0 v).
    """
    n = r.shape[0]
    y, g, k1, k2, k3 = work[0], work[1], work[2], work[3], work[4]
    half, sixth = 0.5 * dt, dt / 6.0
    for i in range(n):
        y[i] = h + r[i]
    step = 0
    for sample in range(n_samples):
        for _ in range(steps_per_sample):
            products(y, g)
            _stage_pass(r, v, g, v, 0.0, k1, half, y, a, h)  # stage 1, velocity v
            products(y, g)
            _stage_pass(r, v, g, k1, half, k2, half, y, a, h)  # stage 2, velocity v + dt/2 k1
            products(y, g)
            _stage_pass(r, v, g, k2, half, k3, dt, y, a, h)  # stage 3, velocity v + dt/2 k2
            products(y, g)
            ok = True  # an and-reduction, so the pass stays vectorised
            for i in range(n - 1):
                ok = ok & _finish(r, v, g, k1, k2, k3, y, a, h, dt, half, sixth, i, i + 1)
            ok = ok & _finish(r, v, g, k1, k2, k3, y, a, h, dt, half, sixth, n - 1, 0)
            step += 1
            if not ok:
                for i in range(n):
                    if not (math.isfinite(r[i]) and math.isfinite(v[i])):
                        return 1, step, i
                for i in range(n):
                    if h + r[i] <= 0.0:
                        return 2, step, i
                return 1, step, -1
        hi = -math.inf
        lo = math.inf
        for i in range(n):
            hi = max(hi, r[i])
            lo = min(lo, r[i])
        h_max[sample] = h + hi
        h_min[sample] = h + lo
    return 0, step, -1
'''


def _cache_dir() -> Path:
    setting = os.environ.get("HN_RUNTIME_CACHE")
    if setting:
        return Path(setting)
    return Path(os.environ.get("XDG_CACHE_HOME", Path.home() / ".cache")) / "hn-runtime"


@dataclass(frozen=True)
class Stepper:
    """A model's generated module and its compiled RK4 stepper."""

    model: ModuleType
    advance: object  # the numba dispatcher of STEPPER_TEMPLATE's advance


def stepper_for(model: str | Path | ModuleType) -> Stepper:
    """The RK4 stepper of a generated module (written and imported once per process)."""
    mod = model if isinstance(model, ModuleType) else load_generated(model)
    return Stepper(mod, compiled_template(STEPPER_TEMPLATE, mod, "hn_rk4").advance)


def compiled_template(template: str, mod: ModuleType, prefix: str) -> ModuleType:
    """Write ``template`` (formatted with the generated module's file and import names) once
    to the cache folder and import it; the name hashes the generated file and the template."""
    source_path = Path(mod.__file__)
    digest = hashlib.sha256(source_path.read_bytes() + template.encode()).hexdigest()[:16]
    name = f"{prefix}_{source_path.stem}_{digest}"
    if name in sys.modules:
        return sys.modules[name]
    folder = _cache_dir()
    folder.mkdir(parents=True, exist_ok=True)
    path = folder / f"{name}.py"
    if not path.exists():
        text = template.format(generated=source_path.name, module=module_name(source_path))
        fd, tmp = tempfile.mkstemp(dir=folder, prefix=f".{name}.")
        with os.fdopen(fd, "w", encoding="utf-8") as fh:
            fh.write(text)
        os.replace(tmp, path)
    return load_generated(path, name=name)


def new_workspace(n: int) -> np.ndarray:
    """Scratch space for :func:`advance` (allocated once per run, never inside the loop)."""
    return np.empty((WORK_ROWS, n))
