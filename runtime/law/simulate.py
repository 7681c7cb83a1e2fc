"""A simulation of any car-following law on the ring: problem, run, result (issue 19, item 5).

:func:`simulate` takes the problem (a generated law module, plain or bound to parameter values by
:func:`runtime.core.bound.bind`; N cars; the mean headway h, or eps for the critical-point
experiments: h = H_C and the control parameter at CONTROL_C (1 - CONTROL_SIDE eps^2); the initial condition;
optional noise), integrates x_n'' = F(h_n, dv_n, v_n, h_(n-1)) with fixed-step RK4
(:mod:`runtime.law.stepper`) in compiled chunks (:func:`runtime.core.runs.advance`: work-bounded
calls, checkpoints, a clean stop on a signal) and returns a :class:`~runtime.core.results.Result`:
the sample times ``t``, the headway extremes ``h_max``, ``h_min``, the mean speed ``v_mean`` and the
lowest speed ``v_min`` at each sample, the final ``headway``, ``v`` (speeds) and ``x`` (displacements from the uniform motion
n h + V_e(h) t), with metadata (model, hashes, parameter values, the run's parameters, seed, code
version). A headway at or below the law's minimum stops the run with a SimulationError naming the
car and the time (exit 2 at the command line; nothing is written). A law may let cars reverse (the IDM
does, far from equilibrium: a known artefact of it): the run goes on, and its metadata's ``reversing``
(and the command line's line) say when a car's speed went below zero.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from ..core import inputs
from ..core.bound import bind, kernel
from ..core.compile import STATUS_COLLISION, STATUS_NONFINITE
from ..core.loader import load_generated
from ..core.results import Result
from ..core.runs import Run, checkpoint_module, result_metadata, run_meta
from ..core.runs import advance as advance_run
from ..traffic.simulate import SimulationError
from .frame import control_at, headways, law_floor, linear_rate, to_frame
from .stepper import WORK_ROWS, check_family, new_workspace, stepper_for

INITS = ("perturbed", "uniform", "state")
#: The initial conditions a command line can ask for ("state" needs arrays from Python).
CLI_INITS = ("perturbed", "uniform")
NOISE_KINDS = ("uniform", "gaussian")
STATE_ARRAYS = ("x", "v", "h_max", "h_min", "v_mean")
#: Records of the run a checkpoint written before them lacks (nan for its samples so far).
LATER_ARRAYS = ("v_min",)
RECORDS = ("h_max", "h_min", "v_mean", "v_min")
#: The default perturbation of init "perturbed": this fraction of h, the standard deviation of the displacements.
PERTURBATION = 1e-3
#: The uniform flow's speed error |F(h, 0, V_e, h) / F_v| accepted, relative to 1 + V_e.
EQUILIBRIUM_TOL = 1e-8


def critical_point(mod, eps: float):
    """The module at the control value CONTROL_C (1 - CONTROL_SIDE eps^2) (other parameters as bound) and its H_C."""
    name = mod.MODEL["name"]
    missing = [k for k in ("CONTROL", "CONTROL_C", "H_C") if not hasattr(mod, k)]
    if missing:
        raise SimulationError(f"{name}: eps needs the law's critical point ({', '.join(missing)} not in the generated "
                              "module: the law has no critical point); give the mean headway h instead")
    if not (math.isfinite(mod.CONTROL_C) and math.isfinite(mod.H_C)):
        reason = getattr(mod, "CRITICAL_REASON", "CONTROL_C and H_C are nan")
        raise SimulationError(f"{name}: eps needs the law's critical point, and the law has none ({reason}); give the "
                              "mean headway h instead")
    if not (isinstance(eps, int | float) and 0 <= eps < 1):
        raise SimulationError(f"{name}: eps must lie in [0, 1) (control = CONTROL_C (1 - CONTROL_SIDE eps^2)), got {eps!r}")
    plain = getattr(mod, "__plain_module__", mod)
    chosen = mod.MODEL.get("bound_parameters", {}).get(mod.CONTROL)
    if chosen is not None and chosen != float(plain.PARAMETERS[mod.CONTROL]):  # eps replaced it without a word
        raise SimulationError(f"{name}: eps sets the control {mod.CONTROL} (to CONTROL_C (1 - CONTROL_SIDE eps^2)), and "
                              f"the model is bound at {mod.CONTROL} = {chosen:g}: give one of eps and --set {mod.CONTROL}")
    return bind(mod, {mod.CONTROL: control_at(mod, eps)}), float(mod.H_C)


def check_problem(mod, problem: dict, checkpoint=None, checkpoint_interval: float | None = None,
                  memory: bool = True) -> dict:
    """Every check of a run's parameters before anything is compiled or allocated; the run's integer sizes.

    Refused (SimulationError, one line): N not an integer >= 3, a non-finite or non-positive dt, h,
    t_max or interval, an interval that is not a whole multiple of the one below it, a negative seed,
    negative or non-finite noise, an unknown noise kind, a mean headway at or below the law's minimum or
    without a finite, non-negative equilibrium speed (V_e, or a V_e that is not a rest point of F), a step
    beyond RK4's stability limit for the fastest linear rate of the uniform flow, and a run whose arrays
    would not fit in memory."""
    name, err = mod.MODEL["name"], SimulationError
    n_cars = inputs.integer(name, "N", problem["N"], 3, " (a ring needs a car ahead and behind)", error=err)
    dt = inputs.number(name, "dt", problem["dt"], error=err)
    h = inputs.number(name, "the mean headway h", problem["h"], error=err)
    interval = inputs.number(name, "sample_interval", problem["sample_interval"], error=err)
    steps_per_sample = inputs.whole_multiple(name, "sample_interval", interval, "dt", dt, error=err)
    n_samples = inputs.whole_multiple(name, "t_max", problem["t_max"], "the sample interval", interval, error=err)
    per_checkpoint = 0
    if checkpoint is not None:
        per_checkpoint = inputs.whole_multiple(name, "checkpoint_interval", checkpoint_interval, "the sample interval",
                                               interval, error=err)
    inputs.seed_value(name, problem.get("seed"), error=err)
    inputs.number(name, "the noise amplitude", problem["noise"], minimum=">= 0", error=err)
    if problem["noise_kind"] not in NOISE_KINDS:
        raise SimulationError(f"{name}: unknown noise kind {problem['noise_kind']!r}; choose one of {', '.join(NOISE_KINDS)}")
    floor = law_floor(mod)
    if not h > floor:
        raise SimulationError(f"{name}: the mean headway h = {h:g} must exceed the law's minimum headway {floor:g}")
    u0 = float(kernel(mod, "equilibrium_speed")(h))
    if not (math.isfinite(u0) and u0 >= 0):
        raise SimulationError(f"{name}: no equilibrium speed at h = {h:g} (V_e = {u0!r}); choose another mean headway")
    # the uniform flow must be a rest point of the law (the frame of the stepper assumes it): F(h, 0, u0, h) = 0,
    # as a speed error F / F_v, to rounding of V_e
    slope_v = float(kernel(mod, "acceleration_slopes")(h, 0.0, u0, h)[2])
    residual = abs(float(kernel(mod, "acceleration")(h, 0.0, u0, h)) / slope_v) if slope_v else math.inf
    if not residual <= EQUILIBRIUM_TOL * (1.0 + u0):
        raise SimulationError(f"{name}: V_e(h = {h:g}) = {u0:.6g} is not an equilibrium of the law (F(h, 0, V_e, h) / "
                              f"F_v = {residual:.3g}); choose another mean headway")
    rate = linear_rate(mod, h, u0)
    inputs.rk4_step(name, rate, "the uniform flow's fastest linear rate |lambda|", dt, error=err)
    if memory:
        inputs.memory(name, 8.0 * ((WORK_ROWS + 8) * n_cars + 3 * n_samples), f"N = {n_cars} cars, {n_samples} samples",
                      error=err)
    return {"steps_per_sample": steps_per_sample, "n_samples": n_samples, "per_checkpoint": per_checkpoint,
            "u0": u0, "floor": floor}


def simulate(
    model,
    n_cars: int,
    eps: float | None = None,
    a: float | None = None,
    h: float | None = None,
    dt: float = 2.0**-4,
    t_max: float = 1000.0,
    init: str = "perturbed",
    seed: int | None = None,
    sample_interval: float = 1.0,
    progress: bool = False,
    checkpoint: str | Path | None = None,
    checkpoint_interval: float = 1.0e5,
    state: tuple[np.ndarray, np.ndarray] | None = None,
    perturbation: float | None = None,
    noise: float = 0.0,
    noise_kind: str = "uniform",
    **unused,
) -> Result:
    """Integrate x_n'' = F(h_n, dv_n, v_n, h_(n-1)) for a generated law with fixed-step RK4 on a ring.

    Parameters
    ----------
    model : module, str or Path
        A generated law module (plain at its defaults, or bound by :func:`runtime.core.bound.bind`), its
        path or its name.
    n_cars : int
        Cars on the ring (>= 3); the ring's length is N h.
    eps : float, optional
        The critical-point experiment: h = H_C (unless h is given) and the control parameter at
        CONTROL_C (1 - CONTROL_SIDE eps^2), 0 <= eps < 1.
    a : None
        The drag of the U, V family; refused for a law (set its parameters with bind or ``--set``).
    h : float, optional
        Mean headway (required without eps).
    dt, t_max, sample_interval : float
        Time step, run length, sampling interval (t_max a whole number of sample intervals, the sample
        interval a whole number of steps).
    init : str
        "perturbed" (the uniform flow with seeded Gaussian displacements of standard deviation
        ``perturbation``, default 1e-3 h, mean removed, speeds V_e(h)), "uniform" (the uniform flow
        exactly: nothing moves but the noise) or "state" (``state = (headways, speeds)``, N values each;
        their mean headway must be h).
    seed : int, optional
        Seed (>= 0) of the perturbation and the noise (numpy SeedSequence; drawn from entropy when None,
        and recorded).
    progress : bool
        A progress bar on stderr.
    checkpoint, checkpoint_interval
        Save the run there every checkpoint_interval time units and on an interrupt (continue with
        :func:`runtime.resume`).
    state : (numpy.ndarray, numpy.ndarray), optional
        (headways, speeds) for init "state".
    perturbation : float, optional
        The standard deviation of the displacements of init "perturbed".
    noise, noise_kind
        An acceleration noise per car and step, held for its four stages: uniform on [-noise, noise)
        ("uniform") or Gaussian of variance noise^2 / 3 ("gaussian"); 0: none.

    Returns
    -------
    Result
        Arrays ``t``, ``h_max``, ``h_min``, ``v_mean`` (per sample), the final ``headway``, ``v``, ``x``;
        metadata: model, hashes and parameter values, the run's parameters, seed, how it stopped, code
        version, wall time.

    Raises
    ------
    SimulationError
        Bad parameters (before anything is compiled or allocated), or a run that stopped at a collision
        or a non-finite value (the message names the car and the time).
    """
    mod = load_generated(model)
    check_family(mod)
    name = mod.MODEL["name"]
    _refuse_foreign_options(name, unused)
    if a is not None:
        control = getattr(mod, "CONTROL", "the control parameter")
        raise SimulationError(f"{name}: a law takes no drag a; set its parameters with bind(mod, {{...}}) or "
                              f"--set NAME=VALUE (its control parameter is {control})")
    if eps is not None:
        mod, h_c = critical_point(mod, eps)
        h = h_c if h is None else h
    if h is None:
        raise SimulationError(f"{name}: give the mean headway h (or eps for the critical point)")
    if init not in INITS:
        raise SimulationError(f"{name}: unknown init {init!r}; choose one of {', '.join(INITS)}")
    problem = {"N": n_cars, "eps": eps, "h": h, "dt": dt, "t_max": t_max, "sample_interval": sample_interval,
               "init": init, "seed": seed, "noise": noise, "noise_kind": noise_kind,
               "perturbation": perturbation}
    sizes = check_problem(mod, problem, checkpoint, checkpoint_interval)
    problem.pop("seed")
    problem.update(N=int(n_cars), h=float(h), dt=float(dt), t_max=float(t_max), sample_interval=float(sample_interval),
                   noise=float(noise), u0=sizes["u0"], floor=sizes["floor"])
    sequence = np.random.SeedSequence(seed)
    init_seq, noise_seq = sequence.spawn(2)
    x, v = _initial_state(mod, problem, state, np.random.default_rng(init_seq))
    problem["perturbation"] = perturbation if init != "perturbed" else float(perturbation or PERTURBATION * problem["h"])
    stepper = stepper_for(mod)
    n_samples = sizes["n_samples"]
    arrays = {"x": x, "v": v, **{k: np.empty(n_samples) for k in RECORDS}}
    run = Run("law", problem, run_meta(mod, checkpoint_interval), arrays, n_samples, sizes["steps_per_sample"],
              extra={"seed": int(sequence.entropy)}, rng=np.random.Generator(np.random.PCG64(noise_seq)))
    return _run(stepper, run, checkpoint, progress)


def resume(checkpoint: str | Path, progress: bool = False) -> Result:
    """Continue a checkpointed law simulation to its end: bitwise the result of the run without interruption.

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
    run = Run.load(checkpoint, STATE_ARRAYS, "law", error=SimulationError, optional=LATER_ARRAYS)
    for name in LATER_ARRAYS:
        run.arrays.setdefault(name, np.full(run.n_samples, np.nan))
    if len(run.arrays["x"]) != run.problem["N"] or len(run.arrays["h_max"]) != run.n_samples:
        raise SimulationError(f"{checkpoint}: not a usable checkpoint (inconsistent sizes)")
    mod = checkpoint_module(checkpoint, run, check_family, SimulationError)
    check_problem(mod, {**run.problem, "seed": None}, checkpoint, run.meta["checkpoint_interval"], memory=False)
    return _run(stepper_for(mod), run, Path(checkpoint), progress)


#: Options of the traffic family's simulate that a law's has not (the command line passes them as None).
TRAFFIC_ONLY = ("init_file", "snapshot_interval", "steady", "steady_tol")


def _refuse_foreign_options(name: str, options: dict) -> None:
    """A keyword simulate of a law does not take: the traffic family's own options named as such, any other (a typo:
    sede=1 was called a traffic option) with the nearest of this simulate's names."""
    import difflib
    import inspect

    given = sorted(k for k, v in options.items() if v is not None)
    traffic = [k for k in given if k in TRAFFIC_ONLY]
    if traffic:
        raise SimulationError(f"{name}: simulate of a law takes no {', '.join(traffic)} (options of the traffic "
                              "family's simulate)")
    if given:
        own = [p for p in inspect.signature(simulate).parameters if p not in ("model", "n_cars", "a", "unused")]
        hints = [f"{k} (did you mean {near[0]}?)" if (near := difflib.get_close_matches(k, own, n=1, cutoff=0.6)) else k
                 for k in given]
        raise SimulationError(f"{name}: simulate of a law takes no option {', '.join(hints)}; its options: "
                              f"{', '.join(own)}")


def _initial_state(mod, problem: dict, state, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    """(x, w) in the frame of the uniform motion (runtime.law.frame) for the problem's init."""
    name, n_cars, h, u0 = mod.MODEL["name"], problem["N"], problem["h"], problem["u0"]
    if problem["init"] == "uniform":
        return np.zeros(n_cars), np.zeros(n_cars)
    if problem["init"] == "perturbed":
        amplitude = PERTURBATION * h if problem["perturbation"] is None else problem["perturbation"]
        amplitude = inputs.number(name, "perturbation", amplitude, error=SimulationError)
        x = amplitude * rng.standard_normal(n_cars)
        gaps = headways(x, h)
        bad = int(np.argmin(gaps))
        if gaps[bad] <= problem["floor"]:  # else reported as a collision at the first step
            raise SimulationError(f"{name}: init 'perturbed': displacements of standard deviation {amplitude:g} put car "
                                  f"{bad} at headway {gaps[bad]:.6g} from car {(bad + 1) % n_cars} ahead, at or below the "
                                  f"law's minimum {problem['floor']:g}, before the first step; give a larger mean headway h, "
                                  f"another seed, init 'uniform' or (Python) a smaller perturbation (the default is "
                                  f"{PERTURBATION:g} h)")
        return x - x.mean(), np.zeros(n_cars)
    if state is None or len(state) != 2 or any(np.shape(s) != (n_cars,) for s in state):
        raise SimulationError(f"{name}: init 'state' needs state = (headways, speeds), two arrays of N = {n_cars} values")
    gaps, speeds = (np.asarray(s, dtype=float) for s in state)
    if not (np.all(np.isfinite(gaps)) and np.all(np.isfinite(speeds))):
        raise SimulationError(f"{name}: init 'state' has non-finite headways or speeds")
    if abs(gaps.mean() - h) > 1e-9 * h:
        raise SimulationError(f"{name}: init 'state' has mean headway {gaps.mean():.12g}, the run's h is {h:.12g} "
                              "(the ring's length is N h)")
    bad = int(np.argmin(gaps))
    if gaps[bad] <= problem["floor"]:
        raise SimulationError(f"{name}: init 'state': car {bad} has headway {gaps[bad]:.6g}, at or below the law's "
                              f"minimum {problem['floor']:g}")
    return to_frame(gaps, speeds, h, u0)


def _run(stepper, run: Run, checkpoint, progress: bool) -> Result:
    """Advance a run to its time limit (shared by simulate and resume) and make its result."""
    mod, problem = stepper.model, run.problem
    name = mod.MODEL["name"]
    h, u0, floor, dt = problem["h"], problem["u0"], problem["floor"], problem["dt"]
    sizes = check_problem(mod, {**problem, "seed": None}, checkpoint, run.meta["checkpoint_interval"], memory=False)
    arrays = run.arrays
    x, v = arrays["x"], arrays["v"]
    work = new_workspace(problem["N"])
    gaussian = problem["noise_kind"] == "gaussian"

    def chunk(first: int, steps: int) -> None:
        status, step, car = stepper.advance_steps(x, v, h, u0, floor, dt, steps, first, run.steps_per_sample, work,
                                                  arrays["h_max"], arrays["h_min"], arrays["v_mean"], run.rng,
                                                  problem["noise"], gaussian, arrays["v_min"])
        if status != 0:
            raise SimulationError(_stopped(name, status, first + step, dt, car, x, v, h, u0, floor))

    advance_run(run, chunk, problem["N"], checkpoint, sizes["per_checkpoint"], 0, None, progress)
    done = run.done
    metadata = {**result_metadata(mod, "simulation"), "parameters": {**problem, "t_max": done * problem["sample_interval"]},
                "seed": run.extra.get("seed"), "stopped_by": "time limit", "wall_seconds": run.wall,
                "reversing": _reversing(arrays["v_min"][:done], problem["sample_interval"])}
    return Result({"t": np.arange(1, done + 1) * problem["sample_interval"],
                   **{k: arrays[k][:done].copy() for k in RECORDS},
                   "headway": headways(x, h), "v": u0 + v, "x": x.copy()}, metadata)


def _reversing(v_min: np.ndarray, interval: float) -> dict | None:
    """When a car drove backwards: the first sample time with a speed below zero, the lowest speed and the share of
    samples with one; None where none did (a checkpoint of an older runtime has no record for its first samples)."""
    below = np.flatnonzero(v_min < 0.0)
    if below.size == 0:
        return None
    recorded = int(np.count_nonzero(np.isfinite(v_min)))
    return {"first_t": float((below[0] + 1) * interval), "v_min": float(np.nanmin(v_min)),
            "fraction_of_samples": float(below.size / recorded), "samples_recorded": recorded,
            "samples": int(v_min.size)}


def _stopped(name: str, status: int, step: int, dt: float, car: int, x: np.ndarray, w: np.ndarray, h: float, u0: float,
             floor: float) -> str:
    """The message of a run that stopped at a collision or a non-finite value: the car, the time, its values."""
    assert status in (STATUS_COLLISION, STATUS_NONFINITE)
    n = len(x)
    if status == STATUS_COLLISION:
        gap = h + x[(car + 1) % n] - x[car]
        return (f"{name}: collision at t = {step * dt:.6g} (step {step}): car {car} is at headway {gap:.6g} from car "
                f"{(car + 1) % n} ahead, at or below the law's minimum {floor:g} (speed {u0 + w[car]:.6g}); a collision "
                "of the model, or a numerical instability: a smaller dt tells them apart")
    gaps = headways(x, h)
    finite = gaps[np.isfinite(gaps)]
    closest = (f"; the ring's smallest finite headway then is {finite.min():.6g} (car {int(np.nanargmin(gaps))})"
               if finite.size else "")
    # the same stop at a quarter of the step is the law, not RK4 (Gipps' safe speed takes the square root of a
    # negative number once cars overlap: that was called a numerical instability)
    return (f"{name}: run stopped at t = {step * dt:.6g} (step {step}): car {car} has a non-finite value{closest}: F is "
            "not finite there (outside the law's domain, e.g. cars closer than it allows) or RK4 is unstable (a "
            "smaller dt tells them apart)")


def describe(result: Result, path: Path) -> str:
    """The command line's line about a finished law simulation: model, parameters, ring, final headway extremes."""
    meta, p = result.metadata, result.metadata["parameters"]
    values = ", ".join(f"{k} = {v:.6g}" for k, v in meta["model_parameters"].items())
    line = (f"{path}: {meta['model']} ({values}) N = {p['N']}, h = {p['h']:.6g}, t = {p['t_max']:g}; final h_max = "
            f"{result.h_max[-1]:.6f}, h_min = {result.h_min[-1]:.6f} ({meta['wall_seconds']:.2f} s)")
    back = meta.get("reversing")
    if back:
        unrecorded = back.get("samples", 0) - back.get("samples_recorded", 0)
        of = (f"of the {back['samples_recorded']} samples recorded ({unrecorded} before a resumed checkpoint of an "
              "older runtime are not)" if unrecorded else "of the samples")
        line += (f"; note: cars drove backwards (speed down to {back['v_min']:.4g} from t = {back['first_t']:g}, in "
                 f"{100 * back['fraction_of_samples']:.3g} % {of}): the law allows v < 0 there")
    return line
