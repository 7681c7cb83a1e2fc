"""Classical RK4 with a fixed step, the whole time loop compiled (one call per chunk).

numba cannot cache a function that takes another jitted function as an argument, nor a
closure (numba issues 2065, 2956, 6251). So, as JiTCODE does, the stepping scheme is kept
here as source text (:data:`STEPPER_TEMPLATE`) and, for each generated module, written
once to a small module in a cache folder that imports that model's ``rhs`` as a global;
numba then caches it like any other function. The file name carries a hash of both the
generated module and the template, so a regenerated model or a changed scheme gets new
code, and compile time does not depend on N.

The loop advances ``r`` (headway deviations from the mean h) and ``v = dr/dt`` in place,
records the headway extremes h + max r and h + min r every ``steps_per_sample`` steps, and
after every step stops at the first non-finite value or non-positive headway (a
collision), reporting the step and the car.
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

STEPPER_TEMPLATE = '''"""RK4 stepper for {generated} (written by runtime.integrate; do not edit)."""
import math

from numba import njit

from {module} import rhs


@njit(cache=True)
def advance(r, v, a, h, dt, n_samples, steps_per_sample, work, h_max, h_min):
    """RK4 for n_samples * steps_per_sample steps in place; returns (status, step, car).

    work is a (10, N) scratch array; h_max[k], h_min[k] receive the headway extremes after
    sample k. status: 0 ok, 1 a non-finite value, 2 a headway <= 0 (collision).
    """
    n = r.shape[0]
    k1r, k1v, k2r, k2v = work[0], work[1], work[2], work[3]
    k3r, k3v, k4r, k4v = work[4], work[5], work[6], work[7]
    tr, tv = work[8], work[9]
    half, sixth = 0.5 * dt, dt / 6.0
    step = 0
    for sample in range(n_samples):
        for _ in range(steps_per_sample):
            rhs(r, v, k1r, k1v, a, h)
            for i in range(n):
                tr[i] = r[i] + half * k1r[i]
                tv[i] = v[i] + half * k1v[i]
            rhs(tr, tv, k2r, k2v, a, h)
            for i in range(n):
                tr[i] = r[i] + half * k2r[i]
                tv[i] = v[i] + half * k2v[i]
            rhs(tr, tv, k3r, k3v, a, h)
            for i in range(n):
                tr[i] = r[i] + dt * k3r[i]
                tv[i] = v[i] + dt * k3v[i]
            rhs(tr, tv, k4r, k4v, a, h)
            lo = math.inf
            total = 0.0
            for i in range(n):
                r[i] += sixth * (k1r[i] + 2.0 * (k2r[i] + k3r[i]) + k4r[i])
                v[i] += sixth * (k1v[i] + 2.0 * (k2v[i] + k3v[i]) + k4v[i])
                lo = min(lo, r[i])
                total += r[i] + v[i]
            step += 1
            if not (math.isfinite(total) and h + lo > 0.0):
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
    return np.empty((10, n))
