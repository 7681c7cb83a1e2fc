"""Plain data in, plain data out: how the phase diagram's work travels to engine tasks.

A task of :mod:`runtime.core.engine` gets the generated module's path and its bound parameter
values (:func:`model_ref`) and a wave as plain arrays (:func:`wave_data`), and rebuilds the rest
in its worker (:func:`load_ref`, :func:`wave_from_data`), so the results are bitwise the same on
every backend.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from ..core.bound import bind
from ..core.engine import Engine
from ..core.loader import load_generated
from .continuation import RingWave
from .phase_theory import check_model


def bound_module(model):
    """The generated module (a plain parametric one bound at its defaults: its kernels take the parameters);
    a law that the phase diagram cannot take is refused (:func:`runtime.traffic.phase_theory.check_model`)."""
    mod = bind(model if hasattr(model, "MODEL") else load_generated(model))
    check_model(mod)
    return mod


def model_ref(mod) -> tuple[str, dict]:
    """What a task needs to load the model in a worker: the generated file's path and the parameter
    values it is bound at (runtime.core.bound; none for a model without parameters)."""
    return str(Path(mod.__file__).resolve()), dict(mod.MODEL.get("bound_parameters") or {})


def load_ref(ref: tuple[str, dict]):
    """The generated module of :func:`model_ref` (imported once per process by runtime.core.loader)."""
    path, values = ref
    return bind(load_generated(path), values)


def wave_data(wave: RingWave) -> dict:
    """A RingWave as plain data (everything but its module), for an engine task."""
    data = {"n_cars": wave.n_cars, "p": wave.p, "f": np.array(wave.f), "v": wave.v, "h": wave.h, "a": wave.a,
            "residual": wave.residual}
    if wave.X is not None:  # a law's wave: its positions and the cars' mean speed
        data.update(X=np.array(wave.X), u=wave.u)
    return data


def wave_from_data(mod, data: dict) -> RingWave:
    """The RingWave of :func:`wave_data` (bit for bit the same numbers)."""
    f = np.array(data["f"], dtype=float)
    f.flags.writeable = False
    X = None
    if data.get("X") is not None:
        X = np.array(data["X"], dtype=float)
        X.flags.writeable = False
    return RingWave(mod, int(data["n_cars"]), int(data["p"]), f, float(data["v"]), float(data["h"]), float(data["a"]),
                    float(data["residual"]), X=X, u=float(data.get("u", math.nan)))


def run_tasks(engine: Engine | None, fn, tasks: list, desc: str) -> list:
    """[fn(t) for t in tasks] on the engine (None: in this process)."""
    if engine is None:
        with Engine(workers=0) as local:
            return local.run(fn, tasks, progress=False, desc=desc)
    return engine.run(fn, tasks, desc=desc, unit="task")

