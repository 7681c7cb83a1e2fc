"""Sweeps of a traffic model over its parameters, eps and N: ``python -m runtime sweep``.

Every point of the grid (the Cartesian product of the parameter values, the eps values and the
ring sizes) is one task of :mod:`runtime.core.engine` (in-process, a local Dask cluster or a
remote one; the results do not depend on which): the model bound at the point's parameter
values (:func:`runtime.core.bound.bind`), its constants (``constants(**values)``), the exact
lattice travelling wave of the ring at a = a_c (1 - eps^2), h = h_c (amplitude
(h_max - h_min) / (2 eps) and velocity, beside the theory's A and c0 (1 - eps^2 gamma*)), and
with ``simulate`` an RK4 run from the model-scaled kink pair to its steady state. A point that
fails (no critical point at that parameter value, a wave that does not converge) is recorded with
its error message and the sweep goes on; a point whose RK4 run fails keeps its constants and
wave, with the run's error under "simulation".

``DIR/sweep.json``: ``{"points": [{"parameters", "eps", "N", "constants", "travelling_wave",
"simulation" (with --simulate), "error" (a failed point)}, ...], "metadata": {...}}``, and for
a grid over one parameter ``DIR/sweep.png`` (gamma*, A and the lattice amplitudes against it).
"""

from __future__ import annotations

import itertools
import json
import math
import time
from functools import partial
from pathlib import Path

import numpy as np

from .. import __version__
from ..core.bound import bind, parse_settings
from ..core.engine import Engine
from ..core.errors import UsageError
from ..core.inputs import engine_backend
from ..core.loader import generated_sha256, load_generated
from ..core.outputs import check_output_folder, record_files, staged_folder
from ..families import require

RECORD = "sweep.json"


def parse_grid(mod, settings: list[str]) -> dict[str, list[float]]:
    """``--set`` values as lists per parameter: ``f0=0.3,0.6`` (a list) or ``f0=0.1:0.9:33`` (33 evenly spaced
    values from 0.1 to 0.9, to 12 digits); several --set of one parameter add their new values, in order."""
    grid: dict[str, list[float]] = {}
    for item in settings:
        name, sep, text = item.partition("=")
        if not sep:
            raise UsageError(f"--set {item!r}: expected NAME=V1,V2,... or NAME=LOW:HIGH:COUNT")
        if text.count(":") == 2:
            lo, hi, count = text.split(":")
            try:
                # to 12 digits, so 0.1:0.9:5 gives 0.3, not 0.30000000000000004 (and lists of decimals match it)
                values = [float(f"{v:.12g}") for v in np.linspace(float(lo), float(hi), int(count))]
            except ValueError:
                raise UsageError(f"--set {item!r}: LOW:HIGH:COUNT needs two numbers and an integer") from None
            if int(count) < 1:
                raise UsageError(f"--set {item!r}: COUNT must be at least 1")
        else:
            values = [v for v in text.split(",") if v.strip()]
        checked = [parse_settings(mod, {name.strip(): v})[name.strip()] for v in values]
        grid.setdefault(name.strip(), [])
        grid[name.strip()] += [v for v in checked if v not in grid[name.strip()]]
    return grid


def grid_points(grid: dict[str, list[float]], eps_values, n_values) -> list[dict]:
    """The tasks of a sweep: every combination of parameter values, eps and N (N = 16/eps when not given)."""
    names = list(grid)
    combos = list(itertools.product(*(grid[k] for k in names))) if names else [()]
    tasks = []
    for combo in combos:
        for eps in eps_values:
            for n_cars in (n_values or [round(16 / eps)]):
                tasks.append({"parameters": dict(zip(names, combo, strict=True)), "eps": float(eps), "N": int(n_cars)})
    return tasks


def sweep_point(model_path: str, simulate: bool, task: dict) -> dict:
    """One point of a sweep (an engine task: the worker loads the generated module from its path)."""
    from .travelling import travelling_wave

    mod = bind(load_generated(model_path), task["parameters"])
    out = dict(task)
    out["constants"] = {k: float(getattr(mod, k)) for k in getattr(mod, "CONSTANT_NAMES", _constant_names(mod))}
    eps, n_cars = task["eps"], task["N"]
    wave = travelling_wave(mod, eps, n_cars)
    out["travelling_wave"] = {"amplitude": float((wave.f.max() - wave.f.min()) / (2 * eps)), "velocity": float(wave.v),
                              "gamma": float(wave.gamma(mod.C0)), "theory_amplitude": float(mod.AMPLITUDE),
                              "theory_velocity": float(mod.jam_velocity(eps))}
    if simulate:
        try:
            out["simulation"] = _simulate_point(mod, wave, eps, n_cars)
        except Exception as exc:  # the point keeps its constants and wave; the run's failure is recorded beside them
            out["simulation"] = {"error": _message(exc)}
    return out


def _simulate_point(mod, wave, eps: float, n_cars: int) -> dict:
    """RK4 from the model-scaled kink pair until the co-moving distance to the exact wave settles."""
    from .simulate import simulate as run
    from .steady import Aligner

    t_max = float(max(1, math.floor(1.2e4 / mod.C0)))
    res = run(mod, n_cars, eps=eps, t_max=t_max, init="paper", steady=Aligner(wave),
              snapshot_interval=float(max(1, round(t_max / 200))))
    k = max(1, int(np.searchsorted(res.t, res.t[-1] - 100.0)))
    h_max, h_min = float(res.h_max[k - 1:].max()), float(res.h_min[k - 1:].min())
    return {"converged": bool(res.metadata["converged"]), "t": float(res.t[-1]),
            "distance": float(res.distance[-1]) if len(res.distance) else None,
            "amplitude": (h_max - h_min) / (2 * eps)}


def _constant_names(mod) -> list[str]:
    return [k for k, v in vars(mod).items() if k.isupper() and isinstance(v, float) and not k.startswith("_")]


def run_sweep(model, settings: list[str] | None = None, eps_values=(0.125,), n_values=None, simulate: bool = False,
              workers: int | None = None, scheduler: str | None = None, out: str | Path = "sweep",
              progress: bool | None = None, force: bool = False, engine: Engine | None = None) -> Path:
    """Run a sweep and write ``out/sweep.json`` (and the figure); returns the record's path.

    Parameters
    ----------
    model : a generated traffic module, its path or name (parametric or not).
    settings : ``["f0=0.3,0.6", "f0=0.1:0.9:33"]`` (see :func:`parse_grid`); none for a model without parameters.
    eps_values : the distances below the critical point, a = a_c (1 - eps^2).
    n_values : ring sizes (default 16/eps for each eps, the paper's geometry).
    simulate : also run RK4 to the steady state at every point.
    workers, scheduler : the engine's backend (:class:`runtime.core.engine.Engine`), or
    engine : an open Engine (several sweeps on one cluster).
    out : the record folder (empty, or holding a sweep of the same model, unless force).

    Returns
    -------
    Path
        ``out/sweep.json``.
    """
    mod = load_generated(model)
    require(mod, "sweep", "a sweep (travelling waves)")
    name = mod.MODEL["name"]
    grid = parse_grid(mod, settings or [])
    eps_values = [float(e) for e in eps_values]
    if not eps_values or any(not (0 < e < 1) for e in eps_values):
        raise UsageError(f"{name}: --eps values must lie in (0, 1), got {eps_values}")
    if n_values is not None and any(int(n) != n or n < 8 for n in n_values):
        raise UsageError(f"{name}: --N values must be integers >= 8, got {list(n_values)}")
    engine_backend(name, workers, scheduler)  # the one check of the engine's arguments (as phase and ensembles)
    tasks = grid_points(grid, eps_values, [int(n) for n in n_values] if n_values else None)
    folder = check_output_folder(Path(out), name, False, force, record=RECORD, kind="sweep")
    start = time.perf_counter()
    task = partial(sweep_point, str(Path(mod.__file__).resolve()), simulate)
    own = engine is None
    engine = Engine(workers=workers, scheduler=scheduler) if own else engine
    try:
        results = engine.run(task, tasks, progress=progress, desc=f"{name} sweep", unit="point", on_error="return")
        backend = engine.backend
    finally:
        if own:
            engine.close()
    points = [r if isinstance(r, dict) else {**t, "error": _message(r)} for t, r in zip(tasks, results, strict=True)]
    record = {"points": points,
              "metadata": {"model": name, "model_sha256": mod.MODEL["sha256"], "generated_sha256": generated_sha256(mod),
                           "grid": grid, "eps": eps_values, "N": n_values, "simulate": simulate, "backend": backend,
                           "runtime_version": __version__, "wall_seconds": time.perf_counter() - start}}
    with staged_folder(folder, record=RECORD) as staging:
        if len(grid) == 1:
            _figure(name, next(iter(grid)), points, staging / "sweep.png")
        record["metadata"]["files"] = record_files(staging, RECORD)
        (staging / RECORD).write_text(json.dumps(record, indent=1, allow_nan=False, default=_plain), encoding="utf-8")
    return folder / RECORD


def _message(exc: BaseException) -> str:
    return " ".join(str(exc).split()) or type(exc).__name__


def _plain(value):
    if isinstance(value, np.floating | np.integer):
        return value.item()
    raise TypeError(f"{type(value).__name__} is not JSON")


def _figure(name: str, parameter: str, points: list[dict], path: Path) -> None:
    """gamma* and A (theory) and the lattice's amplitude and gamma against the parameter, one line per (eps, N)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    good = [p for p in points if "error" not in p]
    fig, (ax_a, ax_g) = plt.subplots(1, 2, figsize=(11, 4.2))
    if good:
        xs = sorted({p["parameters"][parameter] for p in good})
        theory = {p["parameters"][parameter]: p["constants"] for p in good}
        ax_a.plot(xs, [theory[x]["AMPLITUDE"] for x in xs], "k-", lw=2, label="A (theory)")
        ax_g.plot(xs, [theory[x]["GAMMA_STAR"] for x in xs], "k-", lw=2, label="gamma* (theory)")
        for eps, n_cars in sorted({(p["eps"], p["N"]) for p in good}):
            row = sorted((p["parameters"][parameter], p) for p in good if p["eps"] == eps and p["N"] == n_cars)
            label = f"lattice, eps = {eps:g}, N = {n_cars}"
            ax_a.plot([x for x, _ in row], [p["travelling_wave"]["amplitude"] for _, p in row], "o", ms=4, label=label)
            ax_g.plot([x for x, _ in row], [p["travelling_wave"]["gamma"] for _, p in row], "o", ms=4, label=label)
            ran = [(x, p["simulation"]["amplitude"]) for x, p in row if "amplitude" in p.get("simulation", {})]
            if ran:
                ax_a.plot(*zip(*ran, strict=True), "x", label=f"RK4, {label[9:]}")
    failed = [p["parameters"][parameter] for p in points if "error" in p]
    for ax in (ax_a, ax_g):
        for x in failed:
            ax.axvline(x, color="r", lw=0.5, alpha=0.5)
        ax.set_xlabel(parameter)
        if ax.get_legend_handles_labels()[0]:
            ax.legend(fontsize=7)
    ax_a.set_ylabel("(h_max - h_min) / (2 eps)")
    ax_g.set_ylabel("gamma = (c0 - v) / (c0 eps^2)")
    fig.suptitle(f"{name}: sweep over {parameter}" + (f" (red: {len(failed)} points without a critical point or wave)"
                                                       if failed else ""))
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
