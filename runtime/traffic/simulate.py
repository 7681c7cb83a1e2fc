"""A simulation of the traffic lattice (eq. rOV2) for a generated model: problem, run, result.

:func:`simulate` takes the problem (model, drag a or eps, mean headway h, N cars, initial
condition), integrates it with fixed-step RK4 (:mod:`runtime.traffic.stepper`) in compiled chunks
and returns a :class:`Result`: observation times, the headway extremes, the final state and
metadata (model, its SHA-256, parameters, seed, code version). Results are saved as
``.npz`` with the metadata as a JSON string, loadable with ``allow_pickle=False``.
"""

from __future__ import annotations

import json
import math
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .. import __version__
from ..core.compile import STATUS_COLLISION, STATUS_NONFINITE
from ..core.progress import progress_bar
from ..core.results import load_npz, save_npz
from .initial import kink_pair_profile, paper_profile, rescaled_profile, uniform_profile
from .steady import Aligner
from .stepper import new_workspace, stepper_for

INITS = ("paper", "paper-exact", "uniform", "file", "continue", "travelling", "state")
CHUNK_STEPS = 1 << 14  # steps per compiled call: Python is entered once per ~16k steps


class SimulationError(Exception):
    """Bad parameters, an unusable input file, or a run that blew up (named time, car and value)."""


@dataclass
class Result:
    """Observations of one run; ``t[k]`` is the time of ``h_max[k]``, ``h_min[k]``."""

    t: np.ndarray
    h_max: np.ndarray
    h_min: np.ndarray
    r: np.ndarray  # final headway deviations
    v: np.ndarray  # final dr/dt
    metadata: dict = field(default_factory=dict)
    snap_t: np.ndarray = field(default_factory=lambda: np.empty(0))  # times of the snapshots
    snapshots: np.ndarray = field(default_factory=lambda: np.empty((0, 0)))  # r at snap_t
    distance: np.ndarray = field(default_factory=lambda: np.empty(0))  # to the travelling wave, at snap_t
    shift: np.ndarray = field(default_factory=lambda: np.empty(0))  # co-moving shift (cars), at snap_t

    _ARRAYS = ("t", "h_max", "h_min", "r", "v", "snap_t", "snapshots", "distance", "shift")

    def save(self, path: str | Path) -> Path:
        """Write atomically to ``path`` (.npz): an interrupted save leaves any old file intact."""
        save_npz(Path(path), {k: getattr(self, k) for k in self._ARRAYS}, self.metadata)
        return Path(path)

    @classmethod
    def load(cls, path: str | Path) -> Result:
        try:
            arrays, metadata = load_npz(path, cls._ARRAYS)
        except (OSError, ValueError, KeyError, json.JSONDecodeError) as exc:
            raise SimulationError(f"{path}: not a readable simulation result ({exc})") from None
        return cls(metadata=metadata, **arrays)


def _check_parameters(mod, n_cars: int, dt: float, a: float, h: float, t_max: float, sample_interval: float) -> None:
    name = mod.MODEL["name"]
    if not (isinstance(n_cars, int | np.integer) and n_cars >= 3):
        raise SimulationError(f"{name}: N must be an integer >= 3 (a ring needs a car ahead and behind), got {n_cars!r}")
    if not (math.isfinite(dt) and dt > 0):
        raise SimulationError(f"{name}: dt must be a positive finite time step, got {dt!r}")
    if not (math.isfinite(a) and a > 0):
        raise SimulationError(f"{name}: the drag a must be positive, got {a!r} (a = a_c (1 - eps^2) needs 0 <= eps < 1)")
    if not (math.isfinite(h) and h > 0):
        raise SimulationError(f"{name}: the mean headway h must be positive, got {h!r}")
    if not (math.isfinite(t_max) and t_max > 0):
        raise SimulationError(f"{name}: t_max must be positive, got {t_max!r}")
    steps = sample_interval / dt
    if not (sample_interval > 0 and abs(steps - round(steps)) < 1e-9 and round(steps) >= 1):
        raise SimulationError(f"{name}: sample_interval ({sample_interval}) must be a positive multiple of dt ({dt})")


def simulate(
    model,
    n_cars: int,
    eps: float | None = None,
    a: float | None = None,
    h: float | None = None,
    dt: float = 2.0**-4,
    t_max: float = 1000.0,
    init: str = "paper",
    seed: int | None = None,
    init_file: str | Path | None = None,
    sample_interval: float = 1.0,
    progress: bool = False,
    snapshot_interval: float | None = None,
    steady: Aligner | None = None,
    steady_tol: float = 1e-5,
    checkpoint: str | Path | None = None,
    checkpoint_interval: float = 1.0e5,
    state: tuple[np.ndarray, np.ndarray] | None = None,
) -> Result:
    """Integrate eq. (rOV2) for a generated model (a module, a path or a model name).

    Give either eps (then a = a_c (1 - eps^2)) or a. h defaults to h_c. init is "paper"
    (a kink pair in the model's own scales, :func:`~runtime.traffic.initial.kink_pair_profile`),
    "paper-exact" (the paper's profile of section 3.3 in its units, 18.7/N), "uniform" (seeded perturbation),
    "file" (r and v from a result .npz of
    the same N), "continue" (a result at another eps rescaled to this eps and N) or
    "travelling" (the exact travelling wave of :mod:`runtime.traffic.travelling`) or "state" (the
    arrays (r, v) given as state, mean removed).

    snapshot_interval (a multiple of sample_interval) stores r every so often. With steady
    (an :class:`~runtime.traffic.steady.Aligner` of the travelling wave), each snapshot is also
    compared with the wave, and the run stops as steady once the distance is below
    steady_tol at two consecutive snapshots (see :mod:`runtime.traffic.steady`). With checkpoint,
    the run state is saved there (atomically) every checkpoint_interval time units;
    :func:`resume` continues it to the same result as an uninterrupted run.
    """
    stepper = stepper_for(model)
    mod = stepper.model
    name = mod.MODEL["name"]
    if (eps is None) == (a is None):
        raise SimulationError(f"{name}: give exactly one of eps and a")
    if eps is not None:
        if not (0 <= eps < 1):
            raise SimulationError(f"{name}: eps must lie in [0, 1) (a = a_c (1 - eps^2) > 0), got {eps!r}")
        a = mod.A_C * (1.0 - eps * eps)
    elif a < mod.A_C:
        eps = math.sqrt(1.0 - a / mod.A_C)
    h = mod.H_C if h is None else float(h)
    _check_parameters(mod, n_cars, dt, float(a), h, t_max, sample_interval)
    if init not in INITS:
        raise SimulationError(f"{name}: unknown init {init!r}; choose one of {', '.join(INITS)}")
    if init == "state":
        if state is None or len(state[0]) != n_cars or len(state[1]) != n_cars:
            raise SimulationError(f"{name}: init 'state' needs state = (r, v), two arrays of N = {n_cars} values")
        r, v = (np.array(x, dtype=float) - np.mean(x) for x in state)
    else:
        r, v, seed = _initial_state(mod, init, n_cars, eps, seed, init_file)
    if not (np.all(np.isfinite(r)) and np.all(np.isfinite(v)) and np.all(h + r > 0)):
        bad = int(np.argmin(np.where(np.isfinite(r), h + r, -np.inf)))
        raise SimulationError(f"{name}: the initial state is unusable: car {bad} has headway {float(h + r[bad]):.6g} "
                              "(headways must be finite and positive)")
    if snapshot_interval is None and steady is not None:
        snapshot_interval = max(sample_interval, 50.0)
    problem = {"N": int(n_cars), "eps": eps, "a": float(a), "h": h, "dt": dt, "t_max": float(t_max),
               "sample_interval": sample_interval, "init": init, "init_file": str(init_file) if init_file else None,
               "snapshot_interval": snapshot_interval, "steady": steady is not None, "steady_tol": steady_tol}
    state = _State.start(problem, r, v, seed)
    return _run(stepper, problem, state, steady, checkpoint, checkpoint_interval, progress)


def resume(checkpoint: str | Path, progress: bool = False) -> Result:
    """Continue a checkpointed run (same model file, unchanged) to its end."""
    problem, state, meta = _State.load(checkpoint)
    path = Path(meta["generated_path"])
    try:
        stepper = stepper_for(path)
    except FileNotFoundError:
        raise SimulationError(f"{checkpoint}: its generated module {path} is gone") from None
    if stepper.model.MODEL["sha256"] != meta["model_sha256"]:
        raise SimulationError(f"{checkpoint}: {path} was regenerated from another model since the checkpoint "
                              "(sha256 differs); the run cannot be resumed")
    steady = None
    if problem["steady"]:
        from .travelling import travelling_wave

        steady = Aligner(travelling_wave(stepper.model, problem["eps"], problem["N"]))
    return _run(stepper, problem, state, steady, Path(checkpoint), meta["checkpoint_interval"], progress)


@dataclass
class _State:
    """Everything that changes during a run; saved in checkpoints."""

    r: np.ndarray
    v: np.ndarray
    h_max: np.ndarray  # full length; filled up to `done`
    h_min: np.ndarray
    done: int
    seed: int | None
    wall: float  # seconds spent before this process
    snap_t: list
    snapshots: list
    distance: list
    shift: list

    @classmethod
    def start(cls, problem: dict, r: np.ndarray, v: np.ndarray, seed) -> _State:
        n_samples = math.floor(problem["t_max"] / problem["sample_interval"] + 1e-9)
        return cls(r, v, np.empty(n_samples), np.empty(n_samples), 0, seed, 0.0, [], [], [], [])

    def save(self, path: Path, problem: dict, meta: dict) -> None:
        arrays = {"r": self.r, "v": self.v, "h_max": self.h_max, "h_min": self.h_min, "snap_t": np.array(self.snap_t),
                  "snapshots": np.array(self.snapshots).reshape(len(self.snapshots), len(self.r)),
                  "distance": np.array(self.distance), "shift": np.array(self.shift)}
        info = {"problem": problem, "meta": meta, "done": self.done, "seed": self.seed, "wall": self.wall,
                "format": "hn-runtime checkpoint 1"}
        save_npz(path, arrays, info)

    @classmethod
    def load(cls, path: str | Path) -> tuple[dict, _State, dict]:
        try:
            arrays, info = load_npz(path, ("r", "v", "h_max", "h_min", "snap_t", "snapshots", "distance", "shift"))
            if info.get("format") != "hn-runtime checkpoint 1":
                raise ValueError("not a checkpoint of this runtime")
            state = cls(arrays["r"], arrays["v"], arrays["h_max"], arrays["h_min"], int(info["done"]), info["seed"],
                        float(info["wall"]), list(arrays["snap_t"]), list(arrays["snapshots"]),
                        list(arrays["distance"]), list(arrays["shift"]))
            if not (len(state.r) == info["problem"]["N"] and 0 <= state.done <= len(state.h_max)):
                raise ValueError("inconsistent sizes")
        except (OSError, ValueError, KeyError, TypeError, json.JSONDecodeError) as exc:
            raise SimulationError(f"{path}: not a usable checkpoint ({exc})") from None
        return info["problem"], state, info["meta"]


def _run(stepper, problem: dict, state: _State, steady: Aligner | None, checkpoint, checkpoint_interval: float,
         progress: bool) -> Result:
    """Advance a run from its state to the time limit or the steady state (shared by simulate and resume)."""
    mod = stepper.model
    name = mod.MODEL["name"]
    dt, interval, a, h = problem["dt"], problem["sample_interval"], problem["a"], problem["h"]
    steps_per_sample = round(interval / dt)
    n_samples = len(state.h_max)
    samples_per_snapshot = round(problem["snapshot_interval"] / interval) if problem["snapshot_interval"] else 0
    samples_per_checkpoint = max(1, round(checkpoint_interval / interval)) if checkpoint else 0
    limit = max(1, CHUNK_STEPS // steps_per_sample)
    meta = {"generated_path": str(Path(mod.__file__).resolve()), "model_sha256": mod.MODEL["sha256"],
            "checkpoint_interval": checkpoint_interval}
    work = new_workspace(problem["N"])
    r, v = state.r, state.v
    converged = None if steady is None else False
    bar = progress_bar(n_samples, progress, unit="t", leave=False)
    if bar is not None:
        bar.update(state.done)
    start = time.perf_counter()
    while state.done < n_samples:
        done = state.done
        chunk = min(limit, n_samples - done)
        for every in (samples_per_snapshot, samples_per_checkpoint):
            if every:
                chunk = min(chunk, every - done % every)
        status, step, car = stepper.advance(r, v, a, h, dt, chunk, steps_per_sample, work,
                                            state.h_max[done:done + chunk], state.h_min[done:done + chunk])
        if status != 0:
            when = (done * steps_per_sample + step) * dt
            what = "a headway <= 0 (collision)" if status == STATUS_COLLISION else "a non-finite value"
            assert status in (STATUS_COLLISION, STATUS_NONFINITE)
            raise SimulationError(f"{name}: run stopped at t = {when:.6g} (step {done * steps_per_sample + step}): "
                                  f"car {car} has {what}: headway {float(h + r[car]):.6g}, velocity {float(v[car]):.6g}")
        state.done = done = done + chunk
        if bar is not None:
            bar.update(chunk)
        if samples_per_snapshot and done % samples_per_snapshot == 0:
            state.snap_t.append(done * interval)
            state.snapshots.append(r.copy())
            if steady is not None:
                s, dist = steady.align(r)
                state.shift.append(s)
                state.distance.append(dist)
                if len(state.distance) >= 2 and max(state.distance[-2:]) < problem["steady_tol"]:
                    converged = True
                    break
        if samples_per_checkpoint and done % samples_per_checkpoint == 0 and done < n_samples:
            state.wall += time.perf_counter() - start
            start = time.perf_counter()
            state.save(Path(checkpoint), problem, meta)
    if bar is not None:
        bar.close()
    done = state.done
    metadata = {
        "model": name,
        "model_sha256": mod.MODEL["sha256"],
        "generated_file": Path(mod.__file__).name,
        "parameters": {**problem, "t_max": done * interval},
        "seed": state.seed,
        "runtime_version": __version__,
        "stopped_by": "steady state" if converged else "time limit",
        "converged": converged,
        "wall_seconds": state.wall + time.perf_counter() - start,
    }
    n_snap = len(state.snapshots)
    return Result(np.arange(1, done + 1) * interval, state.h_max[:done].copy(), state.h_min[:done].copy(), r, v, metadata,
                  np.array(state.snap_t), np.array(state.snapshots).reshape(n_snap, problem["N"]),
                  np.array(state.distance), np.array(state.shift))


def _initial_state(mod, init: str, n_cars: int, eps, seed, init_file):
    name = mod.MODEL["name"]
    if init == "paper":
        if eps is None or eps <= 0:
            raise SimulationError(f"{name}: init 'paper' (a kink pair of amplitude eps A) needs eps > 0, i.e. a below a_c "
                                  f"= {mod.A_C:.6g}; use --init uniform above the critical point")
        return kink_pair_profile(mod, eps, n_cars), np.zeros(n_cars), seed
    if init == "paper-exact":
        return paper_profile(n_cars), np.zeros(n_cars), seed
    if init == "uniform":
        seq = np.random.SeedSequence(seed)
        rng = np.random.default_rng(seq)
        return uniform_profile(n_cars, rng), np.zeros(n_cars), int(seq.entropy)
    if init == "travelling":
        if eps is None or eps <= 0:
            raise SimulationError(f"{name}: init 'travelling' needs eps > 0 (the Newton solution at a = a_c (1 - eps^2))")
        from .travelling import lattice_state, travelling_wave

        r, v = lattice_state(travelling_wave(mod, eps, n_cars))
        return r, v, seed
    if init_file is None:
        raise SimulationError(f"{name}: init {init!r} needs init_file (a result .npz)")
    prev = Result.load(init_file)
    if init == "file":
        if len(prev.r) != n_cars:
            raise SimulationError(f"{init_file}: holds N = {len(prev.r)} cars, the run asks for N = {n_cars}")
        return prev.r - prev.r.mean(), prev.v - prev.v.mean(), seed
    eps_from = prev.metadata.get("parameters", {}).get("eps")
    if not eps_from or eps is None:
        raise SimulationError(f"{init_file}: continuation needs eps for both runs (the file has eps = {eps_from!r})")
    r, v = rescaled_profile(prev.r, prev.v, eps_from, eps, n_cars)
    return r, v, seed
