"""Where the uniform flow of a law is string unstable, over a grid of its parameters: ``python -m runtime stability-map``.

For every point of the parameter grid (``--set a=0.5:3:26 --set T=0.5:3:26``: the product of evenly spaced
values) and every headway of a grid spanning the model's headway range, the uniform flow of headway h
(speed ``equilibrium_speed``) is linearised through the generated ``acceleration_slopes`` at
(h, 0, V_e, h) (:mod:`runtime.law.dispersion`). Per point the record gives

* the headway intervals where it is string unstable (the long-wave rate -lambda_2 > 0; for a law without
  h_back Wilson & Ward's F_h > F_v^2/2 - F_dv F_v), their ends refined by brentq on that rate, and the
  same as density intervals (rho = 1/h per unit length);
* the split of the linearly unstable headways (max over real wavenumbers of the exact ring dispersion,
  the generated ``growth_rate``, > 0) into absolute, convective upstream and convective downstream
  instability in the frame of the road (Ward & Wilson 2011; the saddle-point criterion of
  :func:`runtime.law.dispersion.ray_growth`), each boundary refined by brentq on its own function;
* the largest growth rate, where the generated ``string_unstable`` disagrees with the long-wave rate on
  the grid (a failed consistency check: it should never), and where there is no equilibrium speed.

Each parameter point is one task of :mod:`runtime.core.engine` (in-process for small grids, else a local
Dask cluster or an existing one; the record is the same on every backend). ``DIR/stability_map.json``
holds the model, the grid, the headways, the code version and the points (no random numbers are drawn:
the map is seed-free); ``DIR/stability_map.png`` the unstable headway band over the parameter plane
(or against the one parameter). Both are written atomically (:func:`runtime.core.outputs.staged_folder`).
"""

from __future__ import annotations

import json
import math
import time
from functools import partial
from pathlib import Path

import numpy as np
from scipy.optimize import brentq

from ..core.bound import sign_violation
from ..core.engine import Engine
from ..core.errors import UsageError
from ..core.loader import generated_sha256, load_generated
from ..core.outputs import check_output_folder, record_files, staged_folder
from ..core.provenance import code_version
from ..families import LAW_ANALYSIS
from . import dispersion
from .stepper import check_family

RECORD = "stability_map.json"
FIGURE = "stability_map.png"
#: Headways of the scan per point (their spacing only resolves the structure: every boundary is refined).
N_HEADWAYS = 161
#: Grids of at most this many points run in this process (no Dask cluster is started for them).
IN_PROCESS_POINTS = 8
#: Wavenumbers at which the generated growth_rate is read per headway.
_GROWTH_THETAS = np.linspace(0.0, np.pi, 33)[1:]
CLASSES = ("stable", "convective_upstream", "absolute", "convective_downstream")


# --- the command's input -------------------------------------------------------------------------


def parse_ranges(mod, settings: list[str]) -> dict[str, list[float]]:
    """``--set NAME=LOW:HIGH:COUNT`` items as {name: COUNT evenly spaced values from LOW to HIGH}.

    Refused (UsageError, one line naming the model, the item and what was expected): an item without
    ``=`` or not of the form LOW:HIGH:COUNT, a name that is not a parameter of the model or is given
    twice, LOW or HIGH not finite numbers, COUNT not an integer >= 1, LOW >= HIGH with COUNT > 1 (or
    LOW != HIGH with COUNT 1), no item at all, and more than two parameters (the map's plane).
    """
    name = mod.MODEL.get("name")
    known = dict(getattr(mod, "PARAMETERS", {}))
    where = f"{name}: stability-map --set"
    if not settings:
        raise UsageError(f"{where}: give one or two parameter ranges NAME=LOW:HIGH:COUNT "
                         f"(the model's parameters: {', '.join(known) or 'none'})")
    grid: dict[str, list[float]] = {}
    for item in settings:
        key, sep, text = str(item).partition("=")
        key = key.strip()
        if not sep or text.count(":") != 2:
            raise UsageError(f"{where} {item!r}: expected NAME=LOW:HIGH:COUNT (e.g. a=0.5:3:26)")
        if key not in known:
            raise UsageError(f"{where} {item!r}: {key!r} is not a parameter of the model "
                             f"(its parameters: {', '.join(known) or 'none'})")
        if key in grid:
            raise UsageError(f"{where} {item!r}: {key} is given twice; give each parameter one range")
        lo_text, hi_text, count_text = text.split(":")
        try:
            lo, hi = float(lo_text), float(hi_text)
        except ValueError:
            raise UsageError(f"{where} {item!r}: LOW and HIGH must be numbers") from None
        if not (math.isfinite(lo) and math.isfinite(hi)):
            raise UsageError(f"{where} {item!r}: LOW and HIGH must be finite")
        try:
            count = int(count_text)
        except ValueError:
            raise UsageError(f"{where} {item!r}: COUNT must be an integer, got {count_text!r}") from None
        if count < 1:
            raise UsageError(f"{where} {item!r}: COUNT must be at least 1, got {count}")
        if count > 1 and not lo < hi:
            raise UsageError(f"{where} {item!r}: LOW must be below HIGH for COUNT > 1")
        if count == 1 and lo != hi:
            raise UsageError(f"{where} {item!r}: COUNT 1 needs LOW == HIGH (one value)")
        for end in (lo, hi):
            why = sign_violation(mod, key, end)
            if why:
                raise UsageError(f"{where} {item!r}: {why}")
        # to 12 digits, so 0.5:3:26 gives 0.6, not 0.6000000000000001
        grid[key] = [float(f"{x:.12g}") for x in np.linspace(lo, hi, count)]
    if len(grid) > 2:
        raise UsageError(f"{where}: a map spans one or two parameters, got {len(grid)} ({', '.join(grid)})")
    return grid


def headway_range(mod, h_range=None) -> tuple[float, float]:
    """The headways scanned: ``h_range`` (LOW, HIGH), else the model's ``MODEL['h_range']``, else from the
    law's minimum headway H_MIN to 6 (H_C - H_MIN) above it; refused when none applies or LOW >= HIGH."""
    name = mod.MODEL.get("name")
    floor = float(getattr(mod, "H_MIN", 0.0) or 0.0)
    if h_range is None:
        h_range = mod.MODEL.get("h_range") or getattr(mod, "H_RANGE", None)
    if h_range is None:
        h_c = float(getattr(mod, "H_C", math.nan))
        if not math.isfinite(h_c):
            raise UsageError(f"{name}: stability-map: the model has no headway range and no critical point; give --h LOW:HIGH")
        h_range = (floor + 0.05 * (h_c - floor), floor + 6.0 * (h_c - floor))
    lo, hi = (float(x) for x in h_range)
    if not (math.isfinite(lo) and math.isfinite(hi) and lo < hi):
        raise UsageError(f"{name}: stability-map: the headway range needs LOW < HIGH, got {lo:g}:{hi:g}")
    if lo <= floor:
        raise UsageError(f"{name}: stability-map: the headway range must lie above the law's minimum headway {floor:g}, "
                         f"got LOW = {lo:g}")
    return lo, hi


def grid_tasks(mod, grid: dict[str, list[float]]) -> list[tuple[float, ...]]:
    """The parameter tuples (PARAMETERS order, the others at their bound or default values) of every point,
    the first parameter of the grid varying slowest."""
    from ..core.bound import parameter_values

    names = list(mod.PARAMETERS)
    base = dict(zip(names, parameter_values(mod), strict=True))
    keys = list(grid)
    mesh = np.meshgrid(*(grid[k] for k in keys), indexing="ij")
    out = []
    for idx in np.ndindex(mesh[0].shape):
        values = {**base, **{k: float(mesh[i][idx]) for i, k in enumerate(keys)}}
        out.append(tuple(values[n] for n in names))
    return out


# --- one parameter point (an engine task) -----------------------------------------------------------


class _Point:
    """The generated kernels at one parameter tuple (the plain module's, parameters as trailing arguments)."""

    def __init__(self, mod, values: tuple[float, ...]) -> None:
        plain = getattr(mod, "__plain_module__", mod)
        self.values = values
        self._ve, self._slopes = plain.equilibrium_speed, plain.acceleration_slopes
        self._unstable, self._growth = plain.string_unstable, plain.growth_rate

    def speed(self, h: float) -> float:
        u = float(self._ve(h, *self.values))
        return u if math.isfinite(u) and u >= 0 else math.nan

    def has_speed(self, h: float) -> float:
        """+1 where the uniform flow of headway h has an equilibrium speed, -1 where not (brentq bisects it)."""
        return 1.0 if math.isfinite(self.speed(h)) else -1.0

    def slopes(self, h: float) -> tuple[float, float, float, float]:
        u = self.speed(h)
        return tuple(float(s) for s in self._slopes(h, 0.0, u, h, *self.values))

    def rate(self, h: float) -> float:
        return dispersion.long_wave_rate(self.slopes(h))

    def road(self, h: float) -> float:
        """sigma(c_road): growth at a fixed point of the road."""
        return dispersion.ray_growth(self.slopes(h), -self.speed(h) / h)

    def drift(self, h: float) -> float:
        """c_g - c_road of the most unstable mode (< 0: it drifts upstream relative to the road)."""
        return dispersion.most_unstable(self.slopes(h))[2] + self.speed(h) / h

    def growth(self, h: float) -> float:
        return max(float(np.real(self._growth(t, h, *self.values))) for t in _GROWTH_THETAS)

    def flagged_unstable(self, h: float) -> bool:
        return bool(self._unstable(h, *self.values))


def classify(pt: _Point, h: float, tol: float = 1e-12) -> str:
    """stable, absolute, convective_upstream or convective_downstream at headway h."""
    if not (pt.rate(h) > 0 or pt.growth(h) > tol):
        return "stable"
    if pt.road(h) > 0:
        return "absolute"
    return "convective_upstream" if pt.drift(h) < 0 else "convective_downstream"


def _boundary(fn, lo: float, hi: float) -> float:
    """Where fn changes sign between lo and hi (brentq), or the midpoint when it does not."""
    try:
        f_lo, f_hi = fn(lo), fn(hi)
        if math.isfinite(f_lo) and math.isfinite(f_hi) and f_lo * f_hi < 0:
            return float(brentq(fn, lo, hi, xtol=1e-12 * max(1.0, abs(hi)), rtol=1e-13))
    except (ValueError, ZeroDivisionError):
        pass
    return 0.5 * (lo + hi)


def _edge(pt: _Point, bad: float, good: float) -> float:
    """The headway nearest ``bad`` on ``good``'s side that still has an equilibrium speed (bisection)."""
    for _ in range(80):
        mid = 0.5 * (bad + good)
        if mid in (bad, good):
            break
        if math.isfinite(pt.speed(mid)):
            good = mid
        else:
            bad = mid
    return good


def _equilibrium_grid(pt: _Point, hs: np.ndarray, ok: np.ndarray) -> np.ndarray:
    """The scan's headways (ok: where they have an equilibrium speed) moved inside the headways that have one: where
    the range begins (or ends) without one (e.g. the IDM below s0 + l), the grid is spread anew from the edge of that
    domain, so no interval end hides between the edge and the next grid point. Holes inside stay (classified
    no_equilibrium)."""
    if ok.all() or not ok.any():
        return hs
    first, last = int(np.argmax(ok)), len(ok) - 1 - int(np.argmax(ok[::-1]))
    lo = hs[0] if first == 0 else _edge(pt, hs[first - 1], hs[first])
    hi = hs[-1] if last == len(hs) - 1 else _edge(pt, hs[last + 1], hs[last])
    return np.linspace(lo, hi, len(hs)) if hi > lo else hs


def _split_function(pt: _Point, pair: set[str], lo: float, hi: float):
    """The function whose sign change is the boundary between the two classes of ``pair``: the long-wave
    rate (or, where it keeps its sign, the growth at any wavenumber) from stable, sigma(c_road) from
    absolute, c_g - c_road between the two convective classes, the speed from no equilibrium."""
    if "no_equilibrium" in pair:
        return pt.has_speed
    if "stable" in pair:
        return pt.rate if pt.rate(lo) * pt.rate(hi) < 0 else pt.growth
    return pt.road if "absolute" in pair else pt.drift


def _intervals(hs: np.ndarray, inside: np.ndarray, ends: dict[int, float]) -> list[list[float]]:
    """[[lo, hi], ...] of the runs of ``inside`` on the grid hs, their ends at ends[i] (between hs[i], hs[i+1]); a run
    of zero width is none (a rate of rounding size at the equilibrium domain's end: the IDM at a = 2, T = 1 had its
    grid's first point, h = s0 + l where S = 0, as the interval [7, 7])."""
    out, start = [], None
    for i, flag in enumerate(inside):
        if flag and start is None:
            start = hs[0] if i == 0 else ends[i - 1]
        if not flag and start is not None:
            out.append([float(start), float(ends[i - 1])])
            start = None
    if start is not None:
        out.append([float(start), float(hs[-1])])
    return [pair for pair in out if pair[1] > pair[0]]


def point_map(path: str, bound: dict, hs: list[float], values: tuple[float, ...]) -> dict:
    """The stability map of one parameter point (an engine task; the worker loads the module by path)."""
    from ..core.bound import bind

    mod = bind(load_generated(path), bound) if bound else load_generated(path)
    pt = _Point(mod, tuple(values))
    scan = np.asarray(hs, dtype=float)
    on_scan = np.isfinite([pt.speed(h) for h in scan])
    hs_arr = _equilibrium_grid(pt, scan, on_scan)
    ok = on_scan if hs_arr is scan else np.isfinite([pt.speed(h) for h in hs_arr])
    # the scan's own headways without an equilibrium too: the grid moved inside the domain no longer holds them
    without = sorted({float(h) for h, good in zip(scan, on_scan, strict=True) if not good}
                     | {float(h) for h, good in zip(hs_arr, ok, strict=True) if not good})
    rates = np.array([pt.rate(h) if good else math.nan for h, good in zip(hs_arr, ok, strict=True)])
    unstable = ok & (rates > 0)
    flagged = np.array([pt.flagged_unstable(h) if good else False for h, good in zip(hs_arr, ok, strict=True)])
    ends = {i: _boundary(pt.rate if ok[i] == ok[i + 1] else pt.has_speed, hs_arr[i], hs_arr[i + 1])
            for i in range(len(hs_arr) - 1) if unstable[i] != unstable[i + 1]}
    string_h = _intervals(hs_arr, unstable, ends)
    labels = [classify(pt, h) if good else "no_equilibrium" for h, good in zip(hs_arr, ok, strict=True)]
    split_ends: dict[str, dict[int, float]] = {c: {} for c in CLASSES}
    for i in range(len(hs_arr) - 1):
        pair = {labels[i], labels[i + 1]}
        if len(pair) == 1:
            continue
        x = _boundary(_split_function(pt, pair, hs_arr[i], hs_arr[i + 1]), hs_arr[i], hs_arr[i + 1])
        for c in pair:
            if c in split_ends:
                split_ends[c][i] = x
    split = {c: _intervals(hs_arr, np.array([lab == c for lab in labels]), split_ends[c]) for c in CLASSES[1:]}
    growth = [pt.growth(h) for h, good in zip(hs_arr, ok, strict=True) if good]
    return {
        "parameters": dict(zip(_names(mod), values, strict=True)),
        "string_unstable_h": string_h,
        "string_unstable_density": [[1.0 / hi, 1.0 / lo] for lo, hi in string_h][::-1],
        "unstable_width_h": float(sum(hi - lo for lo, hi in string_h)),
        # an interval reaching the scan's (or the equilibrium domain's) end may go on beyond it
        "open_ends": [bool(string_h and string_h[0][0] == hs_arr[0]), bool(string_h and string_h[-1][1] == hs_arr[-1])],
        **{f"{c}_h": split[c] for c in CLASSES[1:]},
        "max_growth": float(max(growth)) if growth else math.nan,
        "criterion_disagreements": [float(h) for h, a, b in zip(hs_arr, unstable, flagged, strict=True) if a != b],
        # the headways of the scan that have an equilibrium speed, [] where none has (a minimum headway above the scan)
        "equilibrium_h": [float(hs_arr[ok][0]), float(hs_arr[ok][-1])] if ok.any() else [],
        "no_equilibrium_h": without,
    }


def _names(mod) -> list[str]:
    return list(getattr(mod, "__plain_module__", mod).PARAMETERS)


# --- the map ---------------------------------------------------------------------------------------


def stability_map(model, settings: list[str], out: str | Path = "stability_map", h_range=None,
                  n_headways: int = N_HEADWAYS, workers: int | None = None, scheduler: str | None = None,
                  engine: Engine | None = None, progress: bool | None = None, force: bool = False) -> Path:
    """Compute the stability map of a generated law and write ``out/stability_map.json`` and the figure.

    Parameters
    ----------
    model : module, str or Path
        A generated law module (plain or bound: the parameters not in the grid keep its values), its path
        or its name.
    settings : list of str
        ``["a=0.5:3:26", "T=0.5:3:26"]``: one or two ranges (:func:`parse_ranges`).
    out : str or Path
        The record's folder: empty, missing, or holding a stability map of the same model (unless force).
    h_range : (float, float), optional
        The headways scanned (default :func:`headway_range`).
    n_headways : int
        Headways of the scan per point (>= 8).
    workers, scheduler, engine
        The engine's backend (:class:`runtime.core.engine.Engine`); without any of them, grids of at
        most IN_PROCESS_POINTS points run in this process, larger ones on a local cluster of every core.

    Returns
    -------
    Path
        ``out/stability_map.json``.
    """
    t0 = time.perf_counter()
    mod = load_generated(model) if not hasattr(model, "MODEL") else model
    name = mod.MODEL.get("name")
    check_family(mod, "stability-map", LAW_ANALYSIS)
    grid = parse_ranges(mod, settings)
    lo, hi = headway_range(mod, h_range)
    if isinstance(n_headways, bool) or not isinstance(n_headways, int) or n_headways < 8:
        raise UsageError(f"{name}: stability-map: n_headways must be an integer >= 8, got {n_headways!r}")
    if workers is not None and (isinstance(workers, bool) or not isinstance(workers, int) or workers < 0):
        raise UsageError(f"{name}: stability-map: workers = {workers!r}: need an integer >= 0 (0 or 1: in this process)")
    if workers is not None and scheduler is not None:
        raise UsageError(f"{name}: stability-map: give workers (a local cluster) or scheduler (an existing one), not both")
    folder = check_output_folder(Path(out), name, False, force, record=RECORD, kind="stability map")
    hs = [float(x) for x in np.linspace(lo, hi, n_headways)]
    tasks = grid_tasks(mod, grid)
    bound = dict(mod.MODEL.get("bound_parameters") or {})
    fn = partial(point_map, str(Path(mod.__file__).resolve()), bound, hs)
    own = engine is None
    if own:
        small = len(tasks) <= IN_PROCESS_POINTS and scheduler is None and workers is None
        engine = Engine(workers=0 if small else workers, scheduler=scheduler)
    try:
        results = engine.run(fn, tasks, progress=progress, desc=f"{name} stability map", unit="point", on_error="return")
        backend = {"backend": engine.backend, "workers": engine.n_workers}
    finally:
        if own:
            engine.close()
    names = _names(mod)
    # a point whose kernels fail (a parameter value outside the law's domain) keeps its error; the map goes on
    points = [r if isinstance(r, dict) else {"parameters": dict(zip(names, t, strict=True)), "error": _message(r)}
              for t, r in zip(tasks, results, strict=True)]
    record = {
        "model": name,
        "grid": grid,
        "headways": {"low": lo, "high": hi, "count": n_headways},
        "points": points,
        "metadata": {"model": name, "model_sha256": mod.MODEL.get("sha256"), "generated_sha256": generated_sha256(mod),
                     "control": getattr(mod, "CONTROL", None), "fixed_parameters": dict(zip(_names(mod), tasks[0], strict=True)),
                     "seed": None, "seed_free": True, "classes": list(CLASSES),
                     "code_version": code_version(), "engine": backend,
                     "wall_seconds": time.perf_counter() - t0},
    }
    for key in grid:
        record["metadata"]["fixed_parameters"].pop(key, None)
    with staged_folder(folder, record=RECORD) as staging:
        from .stability_plot import plot_map

        plot_map(record, staging / FIGURE)
        record["metadata"]["files"] = record_files(staging, RECORD)
        (staging / RECORD).write_text(json.dumps(record, indent=1, allow_nan=True), encoding="utf-8")
    return folder / RECORD


def _message(exc: BaseException) -> str:
    inner = getattr(exc, "exception", exc)
    return f"{type(inner).__name__}: {' '.join(str(inner).split())}"


def run_cli(args) -> str:
    """Run the ``stability-map`` subcommand; returns a one-line summary."""
    path = stability_map(args.model, args.set, out=args.out, h_range=args.h, n_headways=args.n_headways,
                         workers=args.workers, scheduler=args.scheduler, progress=True, force=args.force)
    data = json.loads(path.read_text(encoding="utf-8"))
    n_unstable = sum(bool(p.get("string_unstable_h")) for p in data["points"])
    failed = sum("error" in p for p in data["points"])
    empty = sum(p.get("equilibrium_h") == [] for p in data["points"])
    meta = data["metadata"]
    scan = data["headways"]
    return (f"{path}: {data['model']}, {len(data['points'])} points over {', '.join(data['grid'])}; string unstable "
            f"at {n_unstable} of them" + (f", {failed} failed (errors recorded)" if failed else "")
            + (f"; at {empty} no headway of the scan [{scan['low']:.6g}, {scan['high']:.6g}] has an equilibrium "
               "(give --h LOW:HIGH)" if empty else "")
            + f" ({meta['wall_seconds']:.1f} s, {meta['engine']['backend']})")
