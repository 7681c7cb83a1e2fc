"""The runtime's input checks, each in one place: numbers, counts, whole ratios of times, seeds, RK4's
step, memory (the engine's arguments: :func:`runtime.core.engine.check_backend`).

Each raises a one-line :class:`~runtime.core.errors.UsageError` that names the model, the
parameter and what would work, or the subclass a family passes as ``error`` (its own
``SimulationError``, ``NoisyRunError``...: still a UsageError, exit 2). The families call them before
they compile or allocate (:func:`runtime.traffic.simulate.check_problem`,
:meth:`runtime.granular.run.NoisySetup.check`, :func:`runtime.granular.ensemble.check_ensemble`,
the sweep and the phase diagram). The derivation's checks of a model are :mod:`derive.core.checks`.
"""

from __future__ import annotations

import math
import os
import resource

import numpy as np

from .errors import UsageError

#: RK4's stability limit on the negative real axis: |1 + z + z^2/2 + z^3/6 + z^4/24| <= 1 for -2.785 <= z <= 0.
RK4_REAL_LIMIT = 2.785


def as_float(value) -> float | None:
    """value as a float, or None where it is no number: a string or a bool (numpy's too) is none here (the command line
    parses its own; float("25") was taken, and the caller's own "25" then failed further on with Python's TypeError)."""
    if isinstance(value, (str, bytes, bool, np.bool_)):
        return None
    try:
        return float(value)
    except (TypeError, ValueError):
        return None


def number(model: str, name: str, value, *, minimum: str | None = "> 0", why: str = "",
           error: type[UsageError] = UsageError) -> float:
    """value as a finite float, refused (``error``, one line) unless it is one and satisfies ``minimum``
    ("> 0", ">= 0", or None: any finite number); ``why`` is added to the message (what the value means)."""
    x = as_float(value)
    if x is None:
        raise error(f"{model}: {name} must be a number, got {value!r}{why}")
    allowed = {"> 0": x > 0, ">= 0": x >= 0, None: True}[minimum]
    if not (math.isfinite(x) and allowed):
        kind = {"> 0": "a positive finite number", ">= 0": "a finite number >= 0", None: "a finite number"}[minimum]
        raise error(f"{model}: {name} must be {kind}, got {value!r}{why}")
    return x


def integer(model: str, name: str, value, minimum: int, why: str = "", error: type[UsageError] = UsageError) -> int:
    """value as an int, refused unless an integer (a numpy one too, never a bool) >= minimum; ``why``
    says what the bound is for (" (a ring needs a car ahead and behind)")."""
    if isinstance(value, bool) or not (isinstance(value, int | np.integer) and value >= minimum):
        raise error(f"{model}: {name} = {value!r}: need an integer >= {minimum}{why}")
    return int(value)


def whole_multiple(model: str, name: str, value: float, unit_name: str, unit: float,
                   error: type[UsageError] = UsageError) -> int:
    """value / unit as a positive integer; refused (not rounded) otherwise, with the nearest choices."""
    value = number(model, name, value, error=error)
    ratio = value / unit
    nearest = round(ratio)
    if nearest < 1 or abs(ratio - nearest) > 1e-9 * max(1.0, ratio):
        low, high = max(1, math.floor(ratio)) * unit, max(1, math.ceil(ratio)) * unit
        choices = f"{low:g}" if low == high else f"{low:g} or {high:g}"
        raise error(f"{model}: {name} = {value:g} is not a whole multiple of {unit_name} ({unit:g}): use {choices}")
    return int(nearest)


def seed_value(model: str, seed, allow_none: bool = True, error: type[UsageError] = UsageError) -> int | None:
    """A seed of numpy's SeedSequence: None (fresh entropy, recorded) or an integer >= 0."""
    if seed is None and allow_none:
        return None
    if isinstance(seed, bool) or not isinstance(seed, int | np.integer) or seed < 0:
        raise error(f"{model}: seed = {seed!r}: need an integer >= 0 (the root of numpy's SeedSequence)")
    return int(seed)


def rk4_step(model: str, rate: float, rate_name: str, dt: float, error: type[UsageError] = UsageError) -> None:
    """Refuse a step beyond RK4's real-axis stability limit for a relaxation rate (the drag's eigenvalue -rate)."""
    if not math.isfinite(rate):  # "use dt <= 0" was the advice (the IDM at a = 1e300)
        raise error(f"{model}: {rate_name} is not finite ({rate!r}) at these parameter values: no time step is stable; "
                    "check the parameters' magnitudes")
    if rate * dt > RK4_REAL_LIMIT:
        raise error(f"{model}: dt = {dt:g} is beyond RK4's stability limit for {rate_name} = {rate:.6g} "
                         f"({rate_name} dt = {rate * dt:.3g} > {RK4_REAL_LIMIT}): use dt <= {RK4_REAL_LIMIT / rate:.3g}")


def format_bytes(n: float) -> str:
    """A byte count as '89 GiB'."""
    for unit in ("bytes", "KiB", "MiB", "GiB", "TiB", "PiB"):
        if n < 1024 or unit == "PiB":
            return f"{n:.0f} {unit}" if unit == "bytes" else f"{n:.3g} {unit}"
        n /= 1024
    raise AssertionError


def available_memory() -> float:
    """Bytes this process can still allocate: MemAvailable (Linux), within the address-space limit if one is set."""
    avail = math.inf
    try:
        with open("/proc/meminfo") as fh:
            for line in fh:
                if line.startswith("MemAvailable:"):
                    avail = int(line.split()[1]) * 1024
                    break
    except OSError:
        try:
            avail = os.sysconf("SC_AVPHYS_PAGES") * os.sysconf("SC_PAGE_SIZE")
        except (ValueError, OSError):
            pass
    soft, _ = resource.getrlimit(resource.RLIMIT_AS)
    if soft != resource.RLIM_INFINITY:
        try:
            with open("/proc/self/statm") as fh:
                used = int(fh.read().split()[0]) * os.sysconf("SC_PAGE_SIZE")
        except (OSError, ValueError):
            used = 0
        avail = min(avail, max(0, soft - used))
    return avail


def memory(model: str, needed: float, what: str, error: type[UsageError] = UsageError) -> None:
    """Refuse a run whose arrays would not fit in the memory available now (what: the sizes that ask for it)."""
    avail = available_memory()
    if needed > avail:
        raise error(f"{model}: this run needs about {format_bytes(needed)} of memory ({what}), "
                         f"{format_bytes(avail)} available: choose a smaller size")
