"""One way to run a simulation in compiled chunks, checkpoint it, stop it and resume it (both families).

A run (:class:`Run`) is its problem, the arrays that change (the state and the whole run's
records), its position (samples done and steps into the next one), and, for a noisy run, its
random generator. :func:`advance` drives it with the family's compiled calls: each call is
bounded by work (:data:`WORK` site-steps, ~0.1 s, so Python and a signal handler run between
calls) and by the next sample at which the family wants control (a snapshot) or a checkpoint
is due; a call may begin and end inside a sample, because the steppers take the run's step
number (:mod:`runtime.core.rk4`), so the chunking changes no number. Each call runs with its
bookkeeping inside :func:`~runtime.core.signals.deferred`: a signal stops the run between calls in
a consistent state, which is saved to the checkpoint path (unless the last checkpoint already
holds it) before :class:`~runtime.core.errors.Interrupted` (or KeyboardInterrupt, from the Python
API) goes on with a note naming the checkpoint. A checkpoint is the run itself in one ``.npz``
(:func:`~runtime.core.results.save_npz`), the generator's state included
(``bit_generator.state``, a JSON dict), so that ``resume`` continues it to bitwise the numbers of
an uninterrupted run; it records the generated module's paths and hashes, and
:func:`checkpoint_module` refuses to resume with a module that changed since.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from types import ModuleType

import numpy as np

from .. import __version__
from ..families import checkpoint_family
from . import signals
from .bound import bind, parameter_values
from .errors import Interrupted, UsageError
from .loader import generated_sha256, load_generated
from .progress import progress_bar
from .provenance import code_version
from .results import load_npz, save_npz

#: At most this many site-steps per compiled call (~0.1 s): Python, and so a signal handler, runs between calls.
WORK = 1 << 22
CHUNK_STEPS = 1 << 14  # and at most this many steps
CHECKPOINT_FORMAT = "hn-runtime checkpoint 2"  # 1: traffic only, before noisy runs had checkpoints


@dataclass
class Run:
    """A run in progress: what a checkpoint saves and :func:`advance` changes.

    ``arrays`` hold the state and the records of the whole run (filled up to sample ``done``),
    ``lists`` the records that grow (snapshots; ``widths`` gives each one's row length, 0 for
    scalars); ``problem`` and ``meta`` are JSON (what was asked; the generated module's path,
    hashes and parameter values), ``extra`` JSON the family keeps besides (a seed)."""

    family: str
    problem: dict
    meta: dict
    arrays: dict[str, np.ndarray]
    n_samples: int
    steps_per_sample: int
    lists: dict[str, list] = field(default_factory=dict)
    widths: dict[str, int] = field(default_factory=dict)
    done: int = 0  # samples done
    substeps: int = 0  # steps into the next sample (an interrupted run may stop inside a sample)
    wall: float = 0.0  # seconds spent before this process
    extra: dict = field(default_factory=dict)
    rng: np.random.Generator | None = None

    @property
    def step(self) -> int:
        """Steps done."""
        return self.done * self.steps_per_sample + self.substeps

    def list_arrays(self) -> dict[str, np.ndarray]:
        """The growing records as arrays (rows stacked)."""
        out = {}
        for name, values in self.lists.items():
            width = self.widths.get(name, 0)
            out[name] = np.array(values, dtype=float).reshape((len(values), width) if width else (len(values),))
        return out

    def save(self, path: Path) -> None:
        """Write the run as a checkpoint (atomically: an interrupted save leaves the last one intact)."""
        info = {"format": CHECKPOINT_FORMAT, "runtime_version": __version__, "family": self.family,
                "problem": self.problem, "meta": self.meta, "n_samples": self.n_samples,
                "steps_per_sample": self.steps_per_sample, "lists": sorted(self.lists), "widths": self.widths,
                "done": self.done, "substeps": self.substeps, "wall": self.wall, "extra": self.extra,
                "bit_generator": None if self.rng is None else self.rng.bit_generator.state}
        save_npz(Path(path), {**self.arrays, **self.list_arrays()}, info)

    @classmethod
    def load(cls, path: str | Path, names: tuple[str, ...], family: str | None = None, error: type = UsageError,
             optional: tuple[str, ...] = ()) -> Run:
        """A checkpoint written by :meth:`save` (of ``family``, when given) with the arrays ``names`` (and its
        lists, and those of ``optional`` that it holds: records added since), or ``error`` (one line)."""
        _, info = load_npz(path, (), what="usable checkpoint", error=error)
        try:
            if family is not None and str(info.get("format", "")).startswith("hn-runtime checkpoint") \
                    and checkpoint_family(info) != family:
                raise error(f"{path}: a checkpoint of a {info.get('family')} run, not of a {family} run "
                            "(`python -m runtime resume` continues either)")
            found = str(info.get("format", ""))
            if found != CHECKPOINT_FORMAT:
                if found.startswith("hn-runtime checkpoint"):
                    raise ValueError(f"written by an older runtime ({found!r}); start the run again")
                raise ValueError("not a checkpoint of this runtime: resume continues files written with a checkpoint path")
            lists = tuple(info.get("lists", ()))
            arrays, _ = load_npz(path, None if optional else (*names, *lists), what="usable checkpoint", error=error)
            missing = [k for k in (*names, *lists) if k not in arrays]
            if missing:
                raise error(f"{path}: not a usable checkpoint (no {', '.join(missing)} array)")
            kept = (*names, *(k for k in optional if k in arrays))
            run = cls(checkpoint_family(info), info["problem"], info["meta"], {k: arrays[k] for k in kept},
                      int(info["n_samples"]), int(info["steps_per_sample"]), {k: list(arrays[k]) for k in lists},
                      {k: int(w) for k, w in info.get("widths", {}).items()}, int(info["done"]),
                      int(info.get("substeps", 0)), float(info["wall"]), dict(info.get("extra", {})))
            if info.get("bit_generator") is not None:
                state = info["bit_generator"]
                generator = getattr(np.random, state["bit_generator"])()
                generator.state = state
                run.rng = np.random.Generator(generator)
            if not (0 <= run.done <= run.n_samples and 0 <= run.substeps < run.steps_per_sample):
                raise ValueError("inconsistent position")
            missing = [k for k in ("generated_path", "model_sha256", "checkpoint_interval") if k not in run.meta]
            if missing:
                raise KeyError(", ".join(missing))
        except error:
            raise
        except (ValueError, KeyError, TypeError, AttributeError) as exc:
            raise error(f"{path}: not a usable checkpoint ({exc})") from None
        return run


def run_meta(mod: ModuleType, checkpoint_interval: float | None) -> dict:
    """What a checkpoint records of the generated module: its path, hashes and the parameter values it runs at."""
    return {"generated_path": str(Path(mod.__file__).resolve()), "model_sha256": mod.MODEL["sha256"],
            "generated_sha256": generated_sha256(mod), "checkpoint_interval": checkpoint_interval,
            "model_parameters": model_parameters(mod)}


def model_parameters(mod: ModuleType) -> dict[str, float]:
    """{name: value} of the parameters a (plain or bound) generated module runs at ({} without parameters)."""
    return dict(zip(getattr(mod, "PARAMETERS", {}), parameter_values(mod), strict=True))


def result_metadata(mod: ModuleType, kind: str) -> dict:
    """The metadata every result records: the model, its family, hashes and parameter values, the code version."""
    return {"kind": kind, "family": mod.MODEL.get("family"), "model": mod.MODEL["name"],
            "model_sha256": mod.MODEL["sha256"], "generated_file": Path(mod.__file__).name,
            "generated_sha256": generated_sha256(mod), "model_parameters": model_parameters(mod),
            "runtime_version": __version__, "code_version": code_version()}


def checkpoint_module(path: str | Path, run: Run, check_family: Callable[[ModuleType], None],
                      error: type = UsageError) -> ModuleType:
    """The generated module a checkpoint was written with, checked unchanged, at the run's parameter values.

    Refused (``error``, one line): a module that is gone, regenerated from another model, or changed since
    (``generated_sha256``): the run could not be resumed to the same numbers."""
    generated = Path(run.meta["generated_path"])
    if not generated.is_file():
        raise error(f"{path}: its generated module {generated} is gone; the run cannot be resumed")
    mod = load_generated(generated)  # refuses a module edited since derive wrote it
    check_family(mod)
    if mod.MODEL["sha256"] != run.meta["model_sha256"]:
        raise error(f"{path}: {generated} was regenerated from another model since the checkpoint "
                    "(model sha256 differs); the run cannot be resumed")
    if run.meta.get("generated_sha256", generated_sha256(mod)) != generated_sha256(mod):
        raise error(f"{path}: {generated} changed since the checkpoint was written (generated_sha256 "
                    "differs); the run cannot be resumed to the same result: start it again")
    values = run.meta.get("model_parameters") or {}
    if values and tuple(values.values()) != parameter_values(mod):
        mod = bind(mod, values)
    return mod


def advance(run: Run, chunk: Callable[[int, int], None], n_sites: int, checkpoint: Path | None = None,
            per_checkpoint: int = 0, per_stop: int = 0, at_stop: Callable[[int], bool] | None = None,
            progress: bool = False, unit: str = "t") -> bool:
    """Advance ``run`` to its last sample in compiled chunks (see the module docstring).

    Parameters
    ----------
    run : Run
        The run, from its current position.
    chunk : callable
        ``chunk(first_step, steps)`` advances run's arrays in place by ``steps`` steps from the run's step
        ``first_step`` (one compiled call); it raises the family's error on a blow-up.
    n_sites : int
        Sites of the ring (the work of a step).
    checkpoint : Path, optional
        Where to save the run every ``per_checkpoint`` samples and on an interrupt.
    per_stop, at_stop
        Every ``per_stop`` samples ``at_stop(done)`` runs (snapshots); True ends the run there.
    progress : bool
        A progress bar on stderr.
    unit : str
        The bar's unit.

    Returns
    -------
    bool
        True when ``at_stop`` ended the run before its last sample.
    """
    sps, n_samples = run.steps_per_sample, run.n_samples
    limit = max(1, min(CHUNK_STEPS, WORK // n_sites))
    if limit >= sps:
        limit -= limit % sps  # whole samples when a sample is cheap
    bar = progress_bar(n_samples, progress, unit=unit, leave=False)
    if bar is not None:
        bar.update(run.done)
    start = time.perf_counter()
    # the position the checkpoint file holds (a resumed run starts from it; a new run has none yet)
    saved = (run.done, run.substeps) if checkpoint and run.step > 0 else None
    consistent = True  # False while a chunk's bookkeeping is half done (only a KeyboardInterrupt of the API sees that)
    stopped = False
    try:
        while run.done < n_samples:
            with signals.deferred():
                consistent = False
                first = run.step
                boundary = n_samples
                for every in (per_stop, per_checkpoint):
                    if every:
                        boundary = min(boundary, (run.done // every + 1) * every)
                steps = min(limit, boundary * sps - first)
                chunk(first, steps)
                run.done, run.substeps = divmod(first + steps, sps)
                if bar is not None:
                    bar.update(run.done - first // sps)
                done = run.done
                if run.substeps == 0 and per_stop and done % per_stop == 0 and at_stop is not None and at_stop(done):
                    stopped = consistent = True
                    break
                if run.substeps == 0 and per_checkpoint and done % per_checkpoint == 0 and done < n_samples:
                    run.wall += time.perf_counter() - start
                    start = time.perf_counter()
                    run.save(Path(checkpoint))
                    saved = (run.done, run.substeps)
                consistent = True
    except (Interrupted, KeyboardInterrupt) as exc:
        if bar is not None:
            bar.close()
        dt = run.problem["dt"]
        note = f"at t = {run.step * dt:g}"
        if checkpoint:
            if consistent and saved != (run.done, run.substeps):
                run.wall += time.perf_counter() - start
                run.save(Path(checkpoint))
                saved = (run.done, run.substeps)
            if saved is None:
                note += "; no checkpoint written yet"
            else:
                note += (f"; checkpoint {checkpoint} at t = {(saved[0] * sps + saved[1]) * dt:g} kept (continue with "
                         f"`python -m runtime resume {checkpoint} --out FILE.npz`)")
        else:
            note += "; nothing saved (a checkpoint path saves the run as it goes)"
        if isinstance(exc, Interrupted):
            exc.detail = note
        else:
            exc.add_note(note)
        raise
    if bar is not None:
        bar.close()
    run.wall += time.perf_counter() - start
    return stopped
