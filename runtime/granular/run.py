"""One noisy run of the granular family (eq. 1d_powder): its setup and the compiled RK4 loop that runs it.

How the noise enters. f_n(t) is a fresh random number per particle per time step, held
constant during the step: the four RK4 stages of a step see the same f_n (the forcing is
piecewise constant, which RK4 then integrates like any other smooth-in-the-step term). This
is what the paper's "uniform random number between -X and X for f_n(t)" with the classical
Runge-Kutta method amounts to. Its intensity as a white noise is therefore
Gamma = Var(f) dt (<int f dt int f dt> over a step = Var(f) dt^2): X^2 dt / 3 for the uniform
noise, and the Gaussian option draws N(0, X^2/3), the same variance. At fixed X the
intensity scales with dt (halving dt halves Gamma): the paper's dt = 1/16 is part of the
setup. ``conserve=True`` removes the mean of f over the particles at each step (a noise
that conserves sum h_n, the ring length), an experiment beside the paper's setup.

The random numbers come from a numpy Generator (PCG64) passed into the compiled loop (numba
draws the same stream as numpy's own methods); one Generator per run, from
``SeedSequence.spawn``, so a run does not depend on which worker ran it.

Observables, sampled every ``steps_per_sample`` steps (the paper: interval 1):
* ``rho``: the paper's rho(t) = (1/N) sum_n 1/h_n, exactly as printed (docs/paper_notes.md, item 10);
* ``mean_h``: (1/N) sum h_n = L(t)/N (the ring length is not conserved by this noise);
* ``modes``: rho_m(t) = sum_n exp(2 pi i m x_n / L(t)) for the requested m, i.e. k = 2 pi m / L;
* ``detector``: the number of particles in a window [0, w) fixed on the ring, divided by w;
* ``x_cm``: the centre of mass.
Positions are x_n = X_cm + y_n with y_0 = 0, y_{n+1} = y_n + h_n and the mean of y removed;
the centre of mass moves as V_cm' = zeta (mean_n U~(m_n) - V_cm), X_cm' = V_cm (the sum over
particles of x_n'' = zeta [U~((h_n + h_{n-1})/2) - x_n'] + T [phi'(h_n) - phi'(h_{n-1})], the
model of eq. (powder) whose differences give eq. (1d_powder)), integrated with the same
RK4 stages.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass
from pathlib import Path
from types import ModuleType

import numpy as np

from ..core import inputs
from ..core.bound import kernel
from ..core.compile import STATUS_COLLISION, STATUS_NONFINITE
from ..core.errors import UsageError
from ..core.pcg_lanes import pcg64_lanes, restore_pcg64
from ..core.results import Result
from ..core.runs import Run, checkpoint_module, result_metadata, run_meta
from ..core.runs import advance as advance_run
from .stepper import check_family, stepper_for

NOISE_KINDS = ("uniform", "gaussian")
#: The sampled observables of a run, one value per sample (modes: one per requested mode).
SERIES = ("rho", "mean_h", "modes", "detector", "x_cm")
#: A run's arrays in its checkpoints: the particles, the centre of mass [X_cm, V_cm] and the series.
STATE_ARRAYS = ("h", "v", "state", *SERIES)


class NoisyRunError(UsageError):
    """A noisy run met a collision or a non-finite value (the message names time and particle)."""


@dataclass(frozen=True)
class NoisySetup:
    """One noisy run of eq. (1d_powder): the paper's section-4 setup by default (N = 256,
    mu = 1/64, X = 9/1024, uniform noise, dt = 1/16, t_max = 2^11, sampled at interval 1).

    Parameters
    ----------
    N : int
        Particles on the ring (>= 3).
    mu : float
        T = T_c (1 - mu), mu < 1.
    X : float
        Noise amplitude: uniform in [-X, X), or Gaussian of the same variance X^2/3.
    noise : str
        "uniform" (the paper's) or "gaussian".
    conserve : bool
        Remove the particle mean of the noise at each step (conserves sum h_n).
    dt, t_max, sample_interval : float
        Time step, run length (a whole number of sample intervals), sampling interval (a multiple of dt).
    modes : tuple of int
        The density modes m of rho_m (ascending positive integers).
    detector_width : float
        The width w of the fixed detector window [0, w).
    """

    N: int = 256
    mu: float = 1 / 64
    X: float = 9 / 1024
    noise: str = "uniform"
    conserve: bool = False
    dt: float = 1 / 16
    t_max: float = 2.0**11
    sample_interval: float = 1.0
    modes: tuple[int, ...] = (1, 2, 4, 8, 16, 32)
    detector_width: float = 8.0

    def check(self, model: str) -> None:
        """Raise a UsageError (a ValueError) naming the parameter when the setup is unusable, before any run.

        Besides the ranges: t_max must be a whole number of sample intervals (refused, not shortened),
        and the series of one run must fit in the memory available."""
        def bad(name, why):
            raise UsageError(f"{model}: {name} = {_plain(getattr(self, name))}: {why}")

        inputs.integer(model, "N", self.N, 3, " particles")
        if not (np.isfinite(self.mu) and self.mu < 1):
            bad("mu", "need T = T_c (1 - mu) > 0, i.e. a finite mu < 1")
        if not (np.isfinite(self.X) and self.X >= 0):
            bad("X", "the noise amplitude must be finite and >= 0")
        if self.noise not in NOISE_KINDS:
            bad("noise", f"expected one of {NOISE_KINDS}")
        inputs.number(model, "dt", self.dt, why=" (the time step)")
        inputs.whole_multiple(model, "sample_interval", self.sample_interval, "dt", self.dt)
        if not (np.isfinite(self.t_max) and self.t_max >= self.sample_interval):
            bad("t_max", "need at least one sample interval")
        inputs.whole_multiple(model, "t_max", self.t_max, "the sample interval", self.sample_interval)
        if any(int(m) != m or m < 1 for m in self.modes) or list(self.modes) != sorted(set(self.modes)):
            bad("modes", "need distinct ascending positive integers")
        inputs.number(model, "detector_width", self.detector_width)
        inputs.memory(model, self.run_bytes, f"N = {self.N}, {self.n_samples:g} samples per run")

    def as_dict(self) -> dict:
        """The setup as JSON (what results and checkpoints record); :meth:`from_dict` reads it back."""
        return {**asdict(self), "modes": list(self.modes)}

    @classmethod
    def from_dict(cls, values: dict) -> NoisySetup:
        """The setup a result or checkpoint recorded (:meth:`as_dict`)."""
        return cls(**{**values, "modes": tuple(values["modes"])})

    @property
    def run_bytes(self) -> float:
        """Bytes one run holds: its sampled series and the particles' state and scratch."""
        return 8.0 * self.n_samples * (4 + 2 * len(self.modes)) + 8.0 * 15 * self.N

    @property
    def steps_per_sample(self) -> int:
        return round(self.sample_interval / self.dt)

    @property
    def n_samples(self) -> int:
        return round(self.t_max / self.sample_interval)  # a whole number (check)

    @property
    def noise_intensity(self) -> float:
        """Gamma = Var(f) dt: the white-noise intensity of the piecewise-constant forcing."""
        return self.X**2 / 3 * self.dt


def _plain(x) -> str:
    """A value as the user typed it: plain floats and ints, not numpy's np.float64(...) repr."""
    if isinstance(x, np.floating | float) and not isinstance(x, bool):
        return repr(float(x))
    if isinstance(x, np.integer):
        return str(int(x))
    return repr(x)


def seed_record(seq: np.random.SeedSequence) -> dict:
    """A SeedSequence as JSON: its entropy and spawn key (run i of an ensemble: SeedSequence(s).spawn(runs)[i])."""
    return {"entropy": int(seq.entropy), "spawn_key": [int(k) for k in seq.spawn_key]}


def run_noisy(model: str | Path | ModuleType, setup: NoisySetup, seed: np.random.SeedSequence | int,
              checkpoint: str | Path | None = None, checkpoint_interval: float | None = None,
              progress: bool = False) -> Result:
    """One noisy run of eq. (1d_powder) from the uniform state h_n = h_c, h_n' = 0 (the paper's start).

    The centre of mass starts at X_cm = 0 moving at V_cm = U~(h_c), the uniform flow's speed. The
    compiled loop is called for chunks of at most :data:`runtime.core.runs.WORK` particle-steps (the
    same numbers as one call: the generator, the state and the scratch carry over), so a signal is
    noticed within a chunk; with a checkpoint path the run is saved there every checkpoint_interval
    time units and on an interrupt, the generator's state included, and :func:`resume` continues it
    to bitwise the numbers of an uninterrupted run.

    Parameters
    ----------
    model : module, str or Path
        A generated granular module (plain or bound to parameter values), its path or its name.
    setup : NoisySetup
        The run (checked before anything is allocated).
    seed : SeedSequence or int
        The run's seed (an integer >= 0, or a SeedSequence such as one of ``SeedSequence(s).spawn(k)``).
    checkpoint : str or Path, optional
        Where to save the run as it goes.
    checkpoint_interval : float, optional
        Time between checkpoints, a whole number of sample intervals (needed with checkpoint).
    progress : bool
        A progress bar on stderr.

    Returns
    -------
    Result
        Arrays ``t`` (sample times), ``rho``, ``mean_h``, ``modes`` (samples x modes, complex),
        ``detector``, ``x_cm`` and the final ``h_final``, ``v_final``; metadata: the model, its hashes
        and parameter values, the setup, the seed, T, the noise intensity, the code version.
    """
    stepper = stepper_for(model)
    mod = stepper.model
    name = mod.MODEL["name"]
    setup.check(name)
    if not isinstance(seed, np.random.SeedSequence):
        seed = np.random.SeedSequence(inputs.seed_value(name, seed, allow_none=False))
    if checkpoint is not None:
        inputs.whole_multiple(name, "checkpoint_interval", checkpoint_interval, "the sample interval", setup.sample_interval)
    n, ns = setup.N, setup.n_samples
    arrays = {"h": np.full(n, mod.H_C), "v": np.zeros(n), "state": np.array([0.0, kernel(mod, "U")(mod.H_C)]),
              "rho": np.empty(ns), "mean_h": np.empty(ns), "modes": np.empty((ns, len(setup.modes)), dtype=complex),
              "detector": np.empty(ns), "x_cm": np.empty(ns)}
    run = Run("granular", setup.as_dict(), run_meta(mod, checkpoint_interval), arrays, ns, setup.steps_per_sample,
              extra={"seed": seed_record(seed)}, rng=np.random.Generator(np.random.PCG64(seed)))
    return _run(stepper, run, None if checkpoint is None else Path(checkpoint), progress)


def resume(checkpoint: str | Path, progress: bool = False) -> Result:
    """Continue a checkpointed noisy run to its end: bitwise the result of the run without interruption.

    Parameters
    ----------
    checkpoint : str or Path
        A checkpoint written by :func:`run_noisy` (its generated module unchanged since).
    progress : bool
        A progress bar on stderr.

    Returns
    -------
    Result
        As :func:`run_noisy` returns it.
    """
    run = Run.load(checkpoint, STATE_ARRAYS, "granular")
    if run.rng is None:
        raise UsageError(f"{checkpoint}: not a usable checkpoint (no generator state)")
    mod = checkpoint_module(checkpoint, run, check_family)
    setup = NoisySetup.from_dict(run.problem)
    setup.check(mod.MODEL["name"])
    if len(run.arrays["h"]) != setup.N or len(run.arrays["rho"]) != setup.n_samples:
        raise UsageError(f"{checkpoint}: not a usable checkpoint (inconsistent sizes)")
    return _run(stepper_for(mod), run, Path(checkpoint), progress)


def _run(stepper, run: Run, checkpoint: Path | None, progress: bool) -> Result:
    """Advance a noisy run to its end (shared by run_noisy and resume) and make its result."""
    mod = stepper.model
    name = mod.MODEL["name"]
    setup = NoisySetup.from_dict(run.problem)
    arrays = run.arrays
    h, v, state = arrays["h"], arrays["v"], arrays["state"]
    temperature = mod.T_C * (1.0 - setup.mu)
    work, modes = stepper.workspace(setup.N), np.asarray(setup.modes, dtype=np.int64)
    series = tuple(arrays[key] for key in SERIES)
    uniform = setup.noise == "uniform"

    def chunk(first: int, steps: int) -> None:
        lanes = pcg64_lanes(run.rng) if uniform else np.empty(0, dtype=np.uint64)
        status, step, where = stepper.advance_steps(h, v, state, mod.ZETA, temperature, setup.dt, steps, first,
                                                    run.steps_per_sample, run.rng, lanes, setup.X, not uniform,
                                                    setup.conserve, work, modes, setup.detector_width, *series)
        restore_pcg64(run.rng, lanes)
        if status != 0:
            what = {STATUS_NONFINITE: "a non-finite value", STATUS_COLLISION: "a collision (headway <= 0)"}[status]
            step += first
            value = _plain(h[where]) if where >= 0 else "nan"
            raise NoisyRunError(f"{name}: {what} at t = {step * setup.dt:g} (step {step}), particle {where}, "
                                f"value h = {value} (the noise X = {_plain(setup.X)} or the step dt = {_plain(setup.dt)} "
                                "may be too large)")

    per_checkpoint = 0
    if checkpoint is not None:
        per_checkpoint = round(run.meta["checkpoint_interval"] / setup.sample_interval)
    advance_run(run, chunk, setup.N, checkpoint, per_checkpoint, progress=progress)
    metadata = {**result_metadata(mod, "noisy run"), "setup": setup.as_dict(), "T": float(temperature),
                "noise_intensity": setup.noise_intensity, "seed": run.extra["seed"], "wall_seconds": run.wall}
    return Result({"t": setup.sample_interval * np.arange(1, setup.n_samples + 1),
                   **{key: arrays[key] for key in SERIES}, "h_final": h, "v_final": v}, metadata)


def describe(result: Result, path: Path) -> str:
    """The command line's line about a finished noisy run (a :mod:`runtime.families` hook)."""
    meta, s = result.metadata, result.metadata["setup"]
    return f"{path}: {meta['model']} noisy run, N = {s['N']}, mu = {s['mu']:g}, t = {s['t_max']:g} ({meta['wall_seconds']:.2f} s)"
