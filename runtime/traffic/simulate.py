"""A simulation of the traffic lattice (eq. rOV2) for a generated model: problem, run, result.

:func:`simulate` takes the problem (model, drag a or eps, mean headway h, N cars, initial
condition), integrates it with fixed-step RK4 (:mod:`runtime.traffic.stepper`) in compiled chunks
and returns a :class:`Result`: observation times, the headway extremes, the final state and
metadata (model, its SHA-256, parameters, seed, code version). Results are saved as
``.npz`` with the metadata as a JSON string, loadable with ``allow_pickle=False``.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .. import __version__
from ..core import checks, signals
from ..core.compile import STATUS_COLLISION, STATUS_NONFINITE
from ..core.errors import Interrupted, UsageError
from ..core.loader import generated_sha256, load_generated
from ..core.progress import progress_bar
from ..core.results import load_npz, save_npz
from .initial import kink_pair_profile, paper_profile, rescaled_profile, uniform_profile
from .steady import Aligner
from .stepper import WORK_ROWS, check_family, new_workspace, stepper_for

INITS = ("paper", "paper-exact", "uniform", "file", "continue", "travelling", "state")
#: The initial conditions a command line can ask for ("state" needs arrays from Python).
CLI_INITS = tuple(i for i in INITS if i != "state")
CHUNK_STEPS = 1 << 14  # at most this many steps per compiled call
#: At most this many car-steps per compiled call (~0.1 s): Python, and so a signal handler, runs between calls.
WORK = 1 << 22
CHECKPOINT_FORMAT = "hn-runtime checkpoint 1"


class SimulationError(UsageError):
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
        arrays, metadata = load_npz(path, cls._ARRAYS, what="readable simulation result", error=SimulationError)
        return cls(metadata=metadata, **arrays)


def _number(name: str, what: str, value, *, positive: bool = True) -> float:
    """A finite float (> 0 when positive), or a SimulationError naming it."""
    try:
        x = float(value)
    except (TypeError, ValueError):
        raise SimulationError(f"{name}: {what} must be a number, got {value!r}") from None
    if not math.isfinite(x) or (positive and x <= 0):
        raise SimulationError(f"{name}: {what} must be a {'positive ' if positive else ''}finite number, got {value!r}")
    return x


def _whole(name: str, what: str, value: float, unit_name: str, unit: float) -> int:
    try:
        return checks.whole_multiple(name, what, value, unit_name, unit)
    except UsageError as exc:
        raise SimulationError(str(exc)) from None


def check_problem(mod, problem: dict, checkpoint=None, checkpoint_interval: float | None = None,
                  memory: bool = True) -> dict:
    """Every check of a run's parameters, before anything is compiled or allocated; returns the run's
    integer sizes (steps per sample, samples, samples per snapshot and per checkpoint).

    Refused (SimulationError, one line): N not an integer >= 3 (>= 8 for the travelling start), a
    non-finite or non-positive dt, a, h, t_max or interval, an interval that is not a whole multiple
    of the one below it (dt, then sample_interval; t_max = 10.5 is refused, not shortened), a
    negative seed, a step beyond RK4's stability limit (a dt <= 2.785), and a run whose arrays would
    not fit in the memory available."""
    name = mod.MODEL["name"]
    n_cars = problem["N"]
    if isinstance(n_cars, bool) or not (isinstance(n_cars, int | np.integer) and n_cars >= 3):
        raise SimulationError(f"{name}: N must be an integer >= 3 (a ring needs a car ahead and behind), got {n_cars!r}")
    dt = _number(name, "dt", problem["dt"])
    if not (math.isfinite(problem["a"]) and problem["a"] > 0):
        raise SimulationError(f"{name}: the drag a must be positive, got {problem['a']!r} "
                              "(a = a_c (1 - eps^2) needs 0 <= eps < 1)")
    if not (math.isfinite(problem["h"]) and problem["h"] > 0):
        raise SimulationError(f"{name}: the mean headway h must be positive, got {problem['h']!r}")
    t_max = _number(name, "t_max", problem["t_max"])
    interval = _number(name, "sample_interval", problem["sample_interval"])
    sizes = {"steps_per_sample": 0, "n_samples": 0, "per_snapshot": 0, "per_checkpoint": 0}
    ratio = interval / dt
    if abs(ratio - round(ratio)) > 1e-9 * max(1.0, ratio) or round(ratio) < 1:
        raise SimulationError(f"{name}: sample_interval ({interval}) must be a positive multiple of dt ({dt})")
    sizes["steps_per_sample"] = round(ratio)
    sizes["n_samples"] = _whole(name, "t_max", t_max, "sample interval", interval)
    if problem.get("snapshot_interval") is not None:
        sizes["per_snapshot"] = _whole(name, "snapshot_interval", problem["snapshot_interval"], "sample interval", interval)
    if checkpoint is not None:
        sizes["per_checkpoint"] = _whole(name, "checkpoint_interval", checkpoint_interval, "sample interval", interval)
    if problem["init"] == "travelling" and n_cars < 8:
        raise SimulationError(f"{name}: init 'travelling' needs N >= 8 cars (the Newton travelling wave), got N = {n_cars}")
    try:
        checks.seed_value(name, problem.get("seed"))
        checks.rk4_step(name, problem["a"], "a", dt)
    except UsageError as exc:
        raise SimulationError(str(exc)) from None
    n_snap = sizes["n_samples"] // sizes["per_snapshot"] if sizes["per_snapshot"] else 0
    needed = 8.0 * ((WORK_ROWS + 7) * n_cars + 2 * sizes["n_samples"] + n_snap * n_cars)
    what = f"N = {n_cars} cars, {sizes['n_samples']} samples, {n_snap} snapshots"
    if problem["init"] == "travelling" and problem.get("eps"):
        from .travelling import points_per_car

        m = points_per_car(mod, problem["eps"]) * n_cars
        needed += 64.0 * (m + 1) ** 2  # the dense spectral matrices and Jacobian of the Newton solve
        what += f", a travelling wave on {m} points"
    if memory:
        try:
            checks.memory(name, needed, what)
        except UsageError as exc:
            raise SimulationError(str(exc)) from None
    return sizes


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
    mod = load_generated(model)
    check_family(mod)
    name = mod.MODEL["name"]
    if (eps is None) == (a is None):
        raise SimulationError(f"{name}: give exactly one of eps and a")
    if eps is not None:
        if not (0 <= eps < 1):
            raise SimulationError(f"{name}: eps must lie in [0, 1) (a = a_c (1 - eps^2) > 0), got {eps!r}")
        a = mod.A_C * (1.0 - eps * eps)
    else:
        a = _number(name, "the drag a", a, positive=False)  # its range is checked with the others
        if 0 < a < mod.A_C:
            eps = math.sqrt(1.0 - a / mod.A_C)
    h = mod.H_C if h is None else _number(name, "the mean headway h", h, positive=False)
    if init not in INITS:
        raise SimulationError(f"{name}: unknown init {init!r}; choose one of {', '.join(INITS)}")
    if snapshot_interval is None and steady is not None:
        interval = _number(name, "sample_interval", sample_interval)
        snapshot_interval = interval * max(1, round(50.0 / interval))
    problem = {"N": n_cars, "eps": eps, "a": float(a), "h": h, "dt": dt, "t_max": t_max,
               "sample_interval": sample_interval, "init": init, "init_file": str(init_file) if init_file else None,
               "snapshot_interval": snapshot_interval, "steady": steady is not None, "steady_tol": steady_tol,
               "seed": seed}
    check_problem(mod, problem, checkpoint, checkpoint_interval)
    problem.pop("seed")
    problem.update(N=int(n_cars), dt=float(dt), t_max=float(t_max), sample_interval=float(sample_interval))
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
    stepper = stepper_for(mod)
    state = _State.start(problem, r, v, seed)
    return _run(stepper, problem, state, steady, checkpoint, checkpoint_interval, progress)


def resume(checkpoint: str | Path, progress: bool = False) -> Result:
    """Continue a checkpointed run (same model file, unchanged) to its end."""
    problem, state, meta = _State.load(checkpoint)
    path = Path(meta["generated_path"])
    if not path.is_file():
        raise SimulationError(f"{checkpoint}: its generated module {path} is gone; the run cannot be resumed")
    mod = load_generated(path)  # refuses a module edited since derive wrote it
    check_family(mod)
    if mod.MODEL["sha256"] != meta["model_sha256"]:
        raise SimulationError(f"{checkpoint}: {path} was regenerated from another model since the checkpoint "
                              "(model sha256 differs); the run cannot be resumed")
    if meta.get("generated_sha256", generated_sha256(mod)) != generated_sha256(mod):
        raise SimulationError(f"{checkpoint}: {path} changed since the checkpoint was written (generated_sha256 "
                              "differs); the run cannot be resumed to the same result: start it again with simulate")
    check_problem(mod, {**problem, "seed": None}, checkpoint, meta["checkpoint_interval"])
    stepper = stepper_for(mod)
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
    substeps: int = 0  # steps into the next sample (an interrupted run may stop inside a sample)

    @classmethod
    def start(cls, problem: dict, r: np.ndarray, v: np.ndarray, seed) -> _State:
        n_samples = round(problem["t_max"] / problem["sample_interval"])  # a whole number (check_problem)
        return cls(r, v, np.empty(n_samples), np.empty(n_samples), 0, seed, 0.0, [], [], [], [])

    def save(self, path: Path, problem: dict, meta: dict) -> None:
        arrays = {"r": self.r, "v": self.v, "h_max": self.h_max, "h_min": self.h_min, "snap_t": np.array(self.snap_t),
                  "snapshots": np.array(self.snapshots).reshape(len(self.snapshots), len(self.r)),
                  "distance": np.array(self.distance), "shift": np.array(self.shift)}
        info = {"problem": problem, "meta": meta, "done": self.done, "substeps": self.substeps, "seed": self.seed,
                "wall": self.wall, "format": CHECKPOINT_FORMAT, "runtime_version": __version__}
        save_npz(path, arrays, info)

    @classmethod
    def load(cls, path: str | Path) -> tuple[dict, _State, dict]:
        arrays, info = load_npz(path, ("r", "v", "h_max", "h_min", "snap_t", "snapshots", "distance", "shift"),
                                what="usable checkpoint", error=SimulationError)
        try:
            if info.get("format") != CHECKPOINT_FORMAT:
                raise ValueError("not a checkpoint of this runtime: resume continues files written by simulate --checkpoint")
            state = cls(arrays["r"], arrays["v"], arrays["h_max"], arrays["h_min"], int(info["done"]), info["seed"],
                        float(info["wall"]), list(arrays["snap_t"]), list(arrays["snapshots"]),
                        list(arrays["distance"]), list(arrays["shift"]), int(info.get("substeps", 0)))
            if not (len(state.r) == info["problem"]["N"] and 0 <= state.done <= len(state.h_max)):
                raise ValueError("inconsistent sizes")
            missing = [k for k in ("generated_path", "model_sha256", "checkpoint_interval") if k not in info["meta"]]
            if missing:
                raise KeyError(", ".join(missing))
        except (ValueError, KeyError, TypeError, AttributeError) as exc:
            raise SimulationError(f"{path}: not a usable checkpoint ({exc})") from None
        return info["problem"], state, info["meta"]


def _run(stepper, problem: dict, state: _State, steady: Aligner | None, checkpoint, checkpoint_interval: float,
         progress: bool) -> Result:
    """Advance a run from its state to the time limit or the steady state (shared by simulate and resume).

    Each compiled call is bounded by work (WORK car-steps) and by the next snapshot or checkpoint,
    and runs with its bookkeeping inside :func:`~runtime.core.signals.deferred`, so a signal stops
    the run between calls in a consistent state: with a checkpoint path, that state is saved
    (unless the last checkpoint already holds it) before Interrupted is raised again."""
    mod = stepper.model
    name = mod.MODEL["name"]
    dt, interval, a, h = problem["dt"], problem["sample_interval"], problem["a"], problem["h"]
    sizes = check_problem(mod, {**problem, "seed": None}, checkpoint, checkpoint_interval, memory=False)
    sps, n_samples = sizes["steps_per_sample"], len(state.h_max)
    per_snapshot, per_checkpoint = sizes["per_snapshot"], sizes["per_checkpoint"]
    limit = max(1, min(CHUNK_STEPS, WORK // problem["N"]))
    if limit >= sps:
        limit -= limit % sps  # whole samples when a sample is cheap
    meta = {"generated_path": str(Path(mod.__file__).resolve()), "model_sha256": mod.MODEL["sha256"],
            "generated_sha256": generated_sha256(mod), "checkpoint_interval": checkpoint_interval}
    work = new_workspace(problem["N"])
    r, v = state.r, state.v
    converged = None if steady is None else False
    bar = progress_bar(n_samples, progress, unit="t", leave=False)
    if bar is not None:
        bar.update(state.done)
    start = time.perf_counter()
    # the state the checkpoint file holds (a resumed run starts from it; a new run has none yet)
    saved = (state.done, state.substeps) if checkpoint and state.done * sps + state.substeps > 0 else None
    consistent = True  # False while a chunk's bookkeeping is half done (only a KeyboardInterrupt of the API sees that)
    try:
        while state.done < n_samples:
            with signals.deferred():
                consistent = False
                first = state.done * sps + state.substeps
                boundary = n_samples
                for every in (per_snapshot, per_checkpoint):
                    if every:
                        boundary = min(boundary, (state.done // every + 1) * every)
                steps = min(limit, boundary * sps - first)
                status, step, car = stepper.advance_steps(r, v, a, h, dt, steps, first, sps, work, state.h_max, state.h_min)
                if status != 0:
                    raise SimulationError(_blow_up(name, status, first + step, dt, car, h, r, v))
                state.done, state.substeps = divmod(first + steps, sps)
                if bar is not None:
                    bar.update(state.done - first // sps)
                done = state.done
                if state.substeps == 0 and per_snapshot and done % per_snapshot == 0:
                    state.snap_t.append(done * interval)
                    state.snapshots.append(r.copy())
                    if steady is not None:
                        s, dist = steady.align(r)
                        state.shift.append(s)
                        state.distance.append(dist)
                        if len(state.distance) >= 2 and max(state.distance[-2:]) < problem["steady_tol"]:
                            converged = consistent = True
                            break
                if state.substeps == 0 and per_checkpoint and done % per_checkpoint == 0 and done < n_samples:
                    state.wall += time.perf_counter() - start
                    start = time.perf_counter()
                    state.save(Path(checkpoint), problem, meta)
                    saved = (state.done, state.substeps)
                consistent = True
    except (Interrupted, KeyboardInterrupt) as exc:
        if bar is not None:
            bar.close()
        note = f"at t = {(state.done * sps + state.substeps) * dt:g}"
        if checkpoint:
            if consistent and saved != (state.done, state.substeps):
                state.wall += time.perf_counter() - start
                state.save(Path(checkpoint), problem, meta)
                saved = (state.done, state.substeps)
            if saved is None:
                note += "; no checkpoint written yet"
            else:
                note += (f"; checkpoint {checkpoint} at t = {(saved[0] * sps + saved[1]) * dt:g} kept (continue with "
                         f"`python -m runtime resume {checkpoint} --out FILE.npz`)")
        else:
            note += "; nothing saved (--checkpoint saves the run as it goes)"
        if isinstance(exc, Interrupted):
            exc.detail = note
        else:
            exc.add_note(note)
        raise
    if bar is not None:
        bar.close()
    done = state.done
    metadata = {
        "model": name,
        "model_sha256": mod.MODEL["sha256"],
        "generated_file": Path(mod.__file__).name,
        "generated_sha256": generated_sha256(mod),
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


def _blow_up(name: str, status: int, step: int, dt: float, car: int, h: float, r: np.ndarray, v: np.ndarray) -> str:
    """The message of a run that stopped at a collision or a non-finite value."""
    assert status in (STATUS_COLLISION, STATUS_NONFINITE)
    what = "a headway <= 0 (collision)" if status == STATUS_COLLISION else "a non-finite value"
    return (f"{name}: run stopped at t = {step * dt:.6g} (step {step}): car {car} has {what}: headway "
            f"{float(h + r[car]):.6g}, velocity {float(v[car]):.6g} (a collision of the model, or a numerical "
            "instability: a smaller dt tells them apart)")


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
