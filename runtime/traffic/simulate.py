"""A simulation of the traffic lattice (eq. rOV2) for a generated model: problem, run, result.

:func:`simulate` takes the problem (model, drag a or eps, mean headway h, N cars, initial
condition), integrates it with fixed-step RK4 (:mod:`runtime.traffic.stepper`) in compiled chunks
(:func:`runtime.core.runs.advance`: work-bounded calls, checkpoints, a clean stop on a signal) and
returns a :class:`~runtime.core.results.Result` whose arrays are the observation times ``t``, the
headway extremes ``h_max``, ``h_min``, the final state ``r``, ``v`` and the snapshots
(``snap_t``, ``snapshots``, ``distance``, ``shift``), with metadata (model, its SHA-256 and
parameter values, the run's parameters, seed, code version). Results are saved as ``.npz`` with
the metadata as a JSON string, loadable with ``allow_pickle=False``. The model may be a plain
generated module (a parametric one at its defaults) or one bound to other parameter values
(:func:`runtime.core.bound.bind`); the compiled stepper is the same for all values.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from ..core import inputs
from ..core.compile import STATUS_COLLISION, STATUS_NONFINITE
from ..core.errors import UsageError
from ..core.loader import load_generated
from ..core.results import Result
from ..core.runs import Run, checkpoint_module, result_metadata, run_meta
from ..core.runs import advance as advance_run
from .initial import kink_pair_profile, paper_profile, rescaled_profile, uniform_profile
from .steady import Aligner
from .stepper import WORK_ROWS, check_family, new_workspace, stepper_for

INITS = ("paper", "paper-exact", "uniform", "file", "continue", "travelling", "state")
#: The initial conditions a command line can ask for ("state" needs arrays from Python).
CLI_INITS = tuple(i for i in INITS if i != "state")
#: The arrays of a traffic result (and of its checkpoints: the state and the records).
RESULT_ARRAYS = ("t", "h_max", "h_min", "r", "v", "snap_t", "snapshots", "distance", "shift")
STATE_ARRAYS = ("r", "v", "h_max", "h_min")
SNAPSHOT_LISTS = ("snap_t", "snapshots", "distance", "shift")


class SimulationError(UsageError):
    """Bad parameters, an unusable input file, or a run that blew up (named time, car and value)."""


def check_problem(mod, problem: dict, checkpoint=None, checkpoint_interval: float | None = None,
                  memory: bool = True) -> dict:
    """Every check of a run's parameters, before anything is compiled or allocated; returns the run's
    integer sizes (steps per sample, samples, samples per snapshot and per checkpoint).

    Refused (SimulationError, one line): N not an integer >= 3 (>= 8 for the travelling start), a
    non-finite or non-positive dt, a, h, t_max or interval, an interval that is not a whole multiple
    of the one below it (dt, then sample_interval; t_max = 10.5 is refused, not shortened), a
    negative seed, a step beyond RK4's stability limit (a dt <= 2.785), and a run whose arrays would
    not fit in the memory available."""
    name, err = mod.MODEL["name"], SimulationError
    n_cars = inputs.integer(name, "N", problem["N"], 3, " (a ring needs a car ahead and behind)", error=err)
    dt = inputs.number(name, "dt", problem["dt"], error=err)
    inputs.number(name, "the drag a", problem["a"], why=" (a = a_c (1 - eps^2) needs 0 <= eps < 1)", error=err)
    inputs.number(name, "the mean headway h", problem["h"], error=err)
    t_max = inputs.number(name, "t_max", problem["t_max"], error=err)
    interval = inputs.number(name, "sample_interval", problem["sample_interval"], error=err)
    sizes = {"steps_per_sample": inputs.whole_multiple(name, "sample_interval", interval, "dt", dt, error=err),
             "n_samples": inputs.whole_multiple(name, "t_max", t_max, "the sample interval", interval, error=err),
             "per_snapshot": 0, "per_checkpoint": 0}
    if problem.get("snapshot_interval") is not None:
        sizes["per_snapshot"] = inputs.whole_multiple(name, "snapshot_interval", problem["snapshot_interval"],
                                                      "the sample interval", interval, error=err)
    if checkpoint is not None:
        sizes["per_checkpoint"] = inputs.whole_multiple(name, "checkpoint_interval", checkpoint_interval,
                                                        "the sample interval", interval, error=err)
    if problem["init"] == "travelling" and n_cars < 8:
        raise SimulationError(f"{name}: init 'travelling' needs N >= 8 cars (the Newton travelling wave), got N = {n_cars}")
    inputs.seed_value(name, problem.get("seed"), error=err)
    inputs.rk4_step(name, problem["a"], "a", dt, error=err)
    n_snap = sizes["n_samples"] // sizes["per_snapshot"] if sizes["per_snapshot"] else 0
    needed = 8.0 * ((WORK_ROWS + 7) * n_cars + 2 * sizes["n_samples"] + n_snap * n_cars)
    what = f"N = {n_cars} cars, {sizes['n_samples']} samples, {n_snap} snapshots"
    if problem["init"] == "travelling" and problem.get("eps"):
        from .travelling import points_per_car

        m = points_per_car(mod, problem["eps"]) * n_cars
        needed += 64.0 * (m + 1) ** 2  # the dense spectral matrices and Jacobian of the Newton solve
        what += f", a travelling wave on {m} points"
    if memory:
        inputs.memory(name, needed, what, error=err)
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
    """Integrate eq. (rOV2) for a generated traffic model with fixed-step RK4.

    Parameters
    ----------
    model : module, str or Path
        A generated traffic module (plain, a parametric one at its defaults, or bound to other
        parameter values by :func:`runtime.core.bound.bind`), its path or its name.
    n_cars : int
        Cars on the ring (>= 3; >= 8 for the travelling start).
    eps, a : float
        Exactly one: eps (then a = a_c (1 - eps^2), 0 <= eps < 1) or the drag a > 0.
    h : float, optional
        Mean headway (default h_c).
    dt, t_max, sample_interval : float
        Time step, run length and sampling interval (t_max a whole number of sample intervals,
        the sample interval a whole number of steps).
    init : str
        "paper" (a kink pair in the model's own scales, :func:`~runtime.traffic.initial.kink_pair_profile`),
        "paper-exact" (the paper's profile of section 3.3 in its units, 18.7/N), "uniform" (seeded
        perturbation), "file" (r and v from a result .npz of the same N, init_file), "continue" (a
        result at another eps rescaled to this eps and N, init_file), "travelling" (the exact travelling
        wave of :mod:`runtime.traffic.travelling`) or "state" (the arrays (r, v) given as state, mean removed).
    seed : int, optional
        Seed (>= 0) of the uniform start; recorded (drawn from entropy when None).
    init_file : str or Path, optional
        A result .npz for init "file" and "continue".
    progress : bool
        A progress bar on stderr.
    snapshot_interval : float, optional
        Store r every so often (a multiple of sample_interval).
    steady : Aligner, optional
        An :class:`~runtime.traffic.steady.Aligner` of the travelling wave: each snapshot is compared with
        the wave, and the run stops as steady once the distance is below steady_tol at two consecutive
        snapshots (see :mod:`runtime.traffic.steady`).
    steady_tol : float
        That distance.
    checkpoint : str or Path, optional
        Save the run there (atomically) every checkpoint_interval time units and on an interrupt;
        :func:`resume` (or :func:`runtime.resume`) continues it to the same result as an uninterrupted run.
    checkpoint_interval : float
        Time between checkpoints, a whole number of sample intervals.
    state : (numpy.ndarray, numpy.ndarray), optional
        (r, v) for init "state".

    Returns
    -------
    Result
        Arrays ``t``, ``h_max``, ``h_min`` (the headway extremes at each sample), the final ``r`` and
        ``v``, and ``snap_t``, ``snapshots``, ``distance``, ``shift`` (snapshots; distance and co-moving
        shift with steady); metadata: the model, its hashes and parameter values, the run's parameters,
        the seed, how it stopped, the code version, the wall time.

    Raises
    ------
    SimulationError
        Bad parameters (before anything is compiled or allocated), an unusable input file, or a run
        that blew up (the message names the time, the car and its values).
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
        a = inputs.number(name, "the drag a", a, minimum=None, error=SimulationError)  # its range is checked with the others
        if 0 < a < mod.A_C:
            eps = math.sqrt(1.0 - a / mod.A_C)
    h = mod.H_C if h is None else inputs.number(name, "the mean headway h", h, minimum=None, error=SimulationError)
    if init not in INITS:
        raise SimulationError(f"{name}: unknown init {init!r}; choose one of {', '.join(INITS)}")
    if snapshot_interval is None and steady is not None:
        interval = inputs.number(name, "sample_interval", sample_interval, error=SimulationError)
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
    sizes = check_problem(mod, {**problem, "seed": None}, checkpoint, checkpoint_interval, memory=False)
    n_samples = sizes["n_samples"]
    run = Run("traffic", problem, run_meta(mod, checkpoint_interval),
              {"r": r, "v": v, "h_max": np.empty(n_samples), "h_min": np.empty(n_samples)}, n_samples,
              sizes["steps_per_sample"], {k: [] for k in SNAPSHOT_LISTS}, {"snapshots": n_cars}, extra={"seed": seed})
    return _run(stepper, run, steady, checkpoint, progress)


def resume(checkpoint: str | Path, progress: bool = False) -> Result:
    """Continue a checkpointed simulation to its end: bitwise the result of the run without interruption.

    Parameters
    ----------
    checkpoint : str or Path
        A checkpoint written by :func:`simulate` (its generated module unchanged since).
    progress : bool
        A progress bar on stderr.

    Returns
    -------
    Result
        As :func:`simulate` returns it.
    """
    run = Run.load(checkpoint, STATE_ARRAYS, "traffic", error=SimulationError)
    if len(run.arrays["r"]) != run.problem["N"] or len(run.arrays["h_max"]) != run.n_samples:
        raise SimulationError(f"{checkpoint}: not a usable checkpoint (inconsistent sizes)")
    mod = checkpoint_module(checkpoint, run, check_family, SimulationError)
    check_problem(mod, {**run.problem, "seed": None}, checkpoint, run.meta["checkpoint_interval"])
    stepper = stepper_for(mod)
    steady = None
    if run.problem["steady"]:
        from .travelling import travelling_wave

        steady = Aligner(travelling_wave(stepper.model, run.problem["eps"], run.problem["N"]))
    return _run(stepper, run, steady, Path(checkpoint), progress)


def _run(stepper, run: Run, steady: Aligner | None, checkpoint, progress: bool) -> Result:
    """Advance a run to its time limit or its steady state (shared by simulate and resume) and make its result.

    The compiled calls are bounded by work and by the next snapshot or checkpoint (:func:`runtime.core.runs.advance`);
    after a snapshot the run stops as steady once the distance to the travelling wave is below steady_tol twice."""
    mod, problem = stepper.model, run.problem
    name = mod.MODEL["name"]
    dt, interval, a, h = problem["dt"], problem["sample_interval"], problem["a"], problem["h"]
    sizes = check_problem(mod, {**problem, "seed": None}, checkpoint, run.meta["checkpoint_interval"], memory=False)
    arrays, lists = run.arrays, run.lists
    r, v = arrays["r"], arrays["v"]
    work = new_workspace(problem["N"])

    def chunk(first: int, steps: int) -> None:
        status, step, car = stepper.advance_steps(r, v, a, h, dt, steps, first, run.steps_per_sample, work,
                                                  arrays["h_max"], arrays["h_min"])
        if status != 0:
            raise SimulationError(_blow_up(name, status, first + step, dt, car, h, r, v))

    def at_snapshot(done: int) -> bool:
        lists["snap_t"].append(done * interval)
        lists["snapshots"].append(r.copy())
        if steady is None:
            return False
        shift, distance = steady.align(r)
        lists["shift"].append(shift)
        lists["distance"].append(distance)
        return len(lists["distance"]) >= 2 and max(lists["distance"][-2:]) < problem["steady_tol"]

    converged = advance_run(run, chunk, problem["N"], checkpoint, sizes["per_checkpoint"], sizes["per_snapshot"],
                            at_snapshot, progress)
    done = run.done
    metadata = {
        **result_metadata(mod, "simulation"),
        "parameters": {**problem, "t_max": done * interval},
        "seed": run.extra.get("seed"),
        "stopped_by": "steady state" if converged else "time limit",
        "converged": converged if steady is not None else None,
        "wall_seconds": run.wall,
    }
    return Result({"t": np.arange(1, done + 1) * interval, "h_max": arrays["h_max"][:done].copy(),
                   "h_min": arrays["h_min"][:done].copy(), "r": r, "v": v, **run.list_arrays()}, metadata)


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
    prev = Result.load(init_file, ("r", "v"), what="readable simulation result", error=SimulationError)
    if init == "file":
        if len(prev.r) != n_cars:
            raise SimulationError(f"{init_file}: holds N = {len(prev.r)} cars, the run asks for N = {n_cars}")
        return prev.r - prev.r.mean(), prev.v - prev.v.mean(), seed
    eps_from = prev.metadata.get("parameters", {}).get("eps")
    if not eps_from or eps is None:
        raise SimulationError(f"{init_file}: continuation needs eps for both runs (the file has eps = {eps_from!r})")
    r, v = rescaled_profile(prev.r, prev.v, eps_from, eps, n_cars)
    return r, v, seed


def describe(result: Result, path: Path) -> str:
    """The command line's line about a finished simulation (a :mod:`runtime.families` hook)."""
    meta, p = result.metadata, result.metadata["parameters"]
    return (f"{path}: {meta['model']} N = {p['N']}, a = {p['a']:.6g}, h = {p['h']:.6g}, t = {p['t_max']:g}; "
            f"final h_max = {result.h_max[-1]:.6f}, h_min = {result.h_min[-1]:.6f} ({meta['wall_seconds']:.2f} s)")
