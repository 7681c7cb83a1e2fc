"""The exact phase diagram of a generated traffic model: binodal, spinodal, fundamental diagram.

:func:`phase_diagram` puts the parts together and writes DIR/phase_diagram.json and the figures
(staged: an error or an interrupt leaves the previous record as it was):

* the binodal (coexistence curve), converged in N, and its checks: :mod:`runtime.traffic.binodal`;
* the spinodal (neutral curve, eq. neutral) and where it meets the binodal: :mod:`runtime.traffic.spinodal`;
* the fundamental diagram at one drag with adiabatic density sweeps up and down: :mod:`runtime.traffic.fundamental`;
* plain data for the engine's tasks: :mod:`runtime.traffic.phase_tasks`;
* what each part reads of the model's theory, a traffic module's or a law's (runtime.law, any
  x_n'' = F(h, dv, v, h_back); its waves through runtime.law.continuation): :mod:`runtime.traffic.phase_theory`;
* the record, its Markdown summary and figures: :mod:`runtime.traffic.phase_record` (and ``phase_plots``).

Its independent work runs as tasks of :mod:`runtime.core.engine` (in-process, a local Dask cluster
or a remote one; the results are bitwise the same on each): the convergence in N of every binodal
point, the rows of :func:`~runtime.traffic.binodal.near_critical` and the mean-headway check, and
the two density sweeps. The command line is ``python -m runtime phase-diagram`` (:mod:`runtime.cli`).
The names of the parts are importable from here as before.
"""

from __future__ import annotations

import math
import numbers
import time
from functools import partial
from pathlib import Path

import numpy as np

from ..core.engine import Engine, check_backend
from ..core.errors import UsageError
from ..core.inputs import integer, number, seed_value
from ..core.loader import generated_sha256
from ..core.outputs import check_output_folder
from ..core.provenance import code_version
from ..families import require
from .binodal import (
    Binodal,
    BinodalPoint,
    binodal,
    check_task,
    converge_in_n,
    converge_task,
    eps_of,
    first_ring,
    flow_speed,
    independence_task,
    mean_headway_independence,
    near_critical,
    near_critical_fits,
    near_critical_row,
    theory_plateaus,
)
from .continuation import is_law
from .fundamental import (
    count_jams,
    density_sweep,
    fundamental_diagram,
    hysteresis,
    independent_sweeps,
    lattice_plateaus,
    sweep_task,
)
from .phase_defaults import (
    A_FUNDAMENTAL_OVER_AC,
    BRANCH_EPS,
    BRANCH_N,
    DEFAULT_A_OVER_AC,
    NEAR_CRITICAL_EPS,
    SWEEP_N_CARS,
    SWEEP_SEED,
    SWEEP_T_RUN,
    TOL,
)
from .phase_record import RECORD, summary_markdown, write_record
from .phase_tasks import bound_module, load_ref, model_ref, run_tasks, wave_data, wave_from_data
from .phase_theory import (
    check_eps,
    check_unstable_side,
    control_name,
    control_side,
    critical_drag,
    has_kink_theory,
    headway_floor,
    headway_scale,
    relative_drag,
    unstable_first,
)
from .spinodal import spinodal_crossings, spinodal_curve, spinodal_headways

__all__ = [
    "A_FUNDAMENTAL_OVER_AC", "BRANCH_EPS", "BRANCH_N", "DEFAULT_A_OVER_AC", "NEAR_CRITICAL_EPS", "PHASE_VERSION", "RECORD", "SWEEP_N_CARS",
    "SWEEP_SEED", "SWEEP_T_RUN", "TOL", "Binodal", "BinodalPoint", "binodal", "check_task", "converge_in_n", "converge_task", "count_jams",
    "density_sweep", "eps_of", "first_ring", "flow_speed", "fundamental_diagram", "hysteresis", "independence_task",
    "independent_sweeps", "lattice_plateaus", "load_ref", "mean_headway_independence", "model_ref", "near_critical",
    "near_critical_fits", "near_critical_row", "phase_diagram", "spinodal_crossings", "spinodal_curve",
    "spinodal_headways", "summary_markdown", "sweep_task", "theory_plateaus", "wave_data", "wave_from_data",
]

PHASE_VERSION = "phase 0.3"  # 0.3: constants.control_side; the branch's stop messages name the control


def _check_inputs(mod, workers, scheduler, sweep, a_values, a_fundamental, near_critical_eps=(), tol=TOL,
                  m_max=8192) -> None:
    """One-line errors for the engine's and the sweeps' arguments (their ring size, run length and seed), the
    convergence tolerance and grid limit, the control values and the near-critical eps, before anything is computed
    (a sweep of 2 cars was refused by its first task, after the binodal's 100 s; --tol 0 ran as if met)."""
    name, control = mod.MODEL["name"], control_name(mod)
    check_backend(workers, scheduler, name)
    seed_value(name, sweep["seed"], allow_none=False)
    integer(name, "the sweeps' ring size (--sweep-n)", sweep["n_cars"], 3, " (a ring needs a car ahead and behind)")
    number(name, "the sweeps' run length (--sweep-t)", sweep["t_run"])
    number(name, "the convergence tolerance (--tol)", tol)
    integer(name, "m_max", m_max, 16, " (the largest grid of a resized wave)")
    given = [*(a_values or []), *([] if a_fundamental is None else [a_fundamental])]
    bad = [a for a in given if isinstance(a, bool) or not (isinstance(a, numbers.Real) and math.isfinite(a) and a > 0)]
    if bad:  # a drag, or a law's control: the jams are followed to it from the critical point
        raise UsageError(f"{name}: phase-diagram needs positive finite values of {control} (--a, --a-fundamental), "
                         f"got {', '.join(repr(a) for a in bad)}")
    check_unstable_side(mod, given, "--a, --a-fundamental")
    check_eps(mod, near_critical_eps)


def phase_diagram(model, a_values=None, out: str | Path = "phase", a_fundamental: float | None = None,
                  sweep: dict | None = None, checks: bool = True, near_critical_eps=NEAR_CRITICAL_EPS,
                  tol: float = TOL, m_max: int = 8192, a_stop: float | None = None, progress=None,
                  workers: int | None = None, scheduler: str | None = None, engine: Engine | None = None,
                  force: bool = False) -> Path:
    """Compute the phase diagram of a generated model and write DIR/phase_diagram.json and figures.

    a_values: drags of the binodal table (default DEFAULT_A_OVER_AC a_c); a_fundamental: the
    drag of the fundamental diagram (default A_FUNDAMENTAL_OVER_AC a_c); for a law whose jams lie above its
    critical control (CONTROL_SIDE = -1, e.g. a relaxation time) the defaults are a_c / DEFAULT_A_OVER_AC,
    a_c / A_FUNDAMENTAL_OVER_AC and a_stop a_c / 0.05, and the branch is followed upwards; sweep: keyword arguments of
    :func:`fundamental_diagram` (default n_cars SWEEP_N_CARS, t_run SWEEP_T_RUN, seed SWEEP_SEED, of
    :mod:`runtime.traffic.phase_defaults`); checks: also run
    :func:`near_critical` at near_critical_eps and :func:`mean_headway_independence`; tol, m_max: see :func:`converge_in_n`; a_stop:
    where the branch stops at the latest (default: 0.05 a_c without a_values, so the branch
    goes as far as it goes, else just beyond the farthest of them from a_c); progress: called with each
    point of the branch.

    workers, scheduler: the backend of the independent tasks (:class:`runtime.core.engine.Engine`:
    None every core, 0 or 1 in this process, K local workers; or an existing cluster's address),
    or engine: an open Engine. The record is the same, bit for bit, on every backend.

    out: the record's folder, checked before anything is computed: empty, missing, or holding a
    phase diagram of the same model and mode (checks or quick), unless force. The files are
    written into a staging folder and moved in only when all are complete, so an error or an
    interrupt leaves the previous record as it was.
    """
    t0 = time.perf_counter()
    mod = bound_module(model)
    require(mod, "phase-diagram", "a phase diagram (travelling waves)")
    name = mod.MODEL["name"]
    sweep = {"n_cars": SWEEP_N_CARS, "t_run": SWEEP_T_RUN, "seed": SWEEP_SEED, **(sweep or {})}
    _check_inputs(mod, workers, scheduler, sweep, a_values, a_fundamental, near_critical_eps if checks else (), tol, m_max)
    folder = check_output_folder(Path(out), name, not checks, force, record=RECORD, kind="phase diagram")
    a_fd = float(a_fundamental if a_fundamental is not None else relative_drag(mod, A_FUNDAMENTAL_OVER_AC))
    a_list = unstable_first(mod, {*(float(a) for a in (a_values or [relative_drag(mod, x) for x in DEFAULT_A_OVER_AC])), a_fd})
    if a_stop is None:  # just beyond the farthest value (below it for the drag), or as far as the branch goes
        a_stop = relative_drag(mod, 0.05) if a_values is None else a_list[-1] * (1 - 0.02 * control_side(mod))
    # eq. (coex) and its eps -> 0 check need the kink theory (a law: only where its reduction is mKdV)
    near_critical_eps = tuple(near_critical_eps) if has_kink_theory(mod) else ()
    ref = model_ref(mod)
    own = engine is None
    engine = Engine(workers=workers, scheduler=scheduler) if own else engine
    jobs_before = len(engine.history)  # an open engine may have served other jobs
    try:
        if is_law(mod) and getattr(mod, "REDUCTION", None) == "KdV":  # no kink pair to converge: runtime.law.jam_diagram
            from ..law.jam_diagram import kdv_phase_diagram

            meta = _metadata(mod, ref, {"a_values": a_list, "a_fundamental": a_fd, "sweep": sweep, "checks": checks,
                                        "ring": "the sweeps' cars at h = H_C"}, sweep)
            return kdv_phase_diagram(mod, folder, a_list, a_fd, sweep, engine, meta, lambda: {
                "backend": engine.backend, "workers": engine.n_workers, "jobs": engine.history[jobs_before:]}, t0)
        bn = binodal(mod, a_list, tol=tol, m_max=m_max, a_stop=a_stop, progress=progress, engine=engine)
        fd_point = next((p for p in bn.points if p.a == a_fd), None)
        if fd_point is None:
            raise UsageError(f"{name}: no jam at {control_name(mod)} = {a_fd:.6g} (the branch stopped: {bn.branch.stopped_by})")
        fd = fundamental_diagram(mod, a_fd, fd_point, **sweep, engine=engine)
        t1 = time.perf_counter()
        crossings = spinodal_crossings(mod, bn.branch)
        independence, nc = None, None
        if checks:
            at_fd = bn.branch.at.get(a_fd)
            items = [{"kind": "independence", "a": a_fd, "wave": None if at_fd is None else wave_data(at_fd)}]
            items += [{"kind": "near_critical", "eps": float(e)} for e in near_critical_eps]
            independence, *rows = run_tasks(engine, partial(check_task, ref, tol, m_max), items, f"{name} checks")
            nc = near_critical_fits(rows) if rows else None
        t2 = time.perf_counter()
        backend = {"backend": engine.backend, "workers": engine.n_workers, "jobs": engine.history[jobs_before:]}  # each job: engine, why
    finally:
        if own:
            engine.close()
    scale = headway_scale(mod)
    h_grid = np.linspace(max(0.02 * scale, headway_floor(mod), min(p.h_jam for p in bn.points) - 0.3 * scale),
                         max(p.h_free for p in bn.points) + 0.5 * scale, 300)
    data = {
        # the cars' speed in the jam plateau (its uniform flow's; nan where a law has no positive one): not positive,
        # the jam's cars drive backwards (the FVDM's Helbing-Tilch V < 0 at small headways), which the record says
        "binodal": [{**p.row(), "speed_jam": float(flow_speed(mod, p.h_jam, p.a))} for p in bn.points],
        "spinodal": spinodal_curve(mod, h_grid),
        "fundamental": fd,
        "branch": {"stopped_by": bn.branch.stopped_by, "folds": bn.branch.folds, "collision": bn.collision,
                   "points": [{"a": w.a, "h": w.h, "v": w.v, "p": w.p, "N": w.n_cars, "h_jam": w.plateaus().h_jam,
                               "h_free": w.plateaus().h_free} for w in bn.branch.points]},
        "spinodal_crossings": crossings,
        "mean_headway_independence": independence,
        "near_critical": nc,
        "quick": not checks,
        "metadata": {**_metadata(mod, ref, {"a_values": a_list, "a_fundamental": a_fd, "tol": tol, "m_max": m_max,
                                            "a_stop": a_stop, "branch_eps": BRANCH_EPS, "branch_N": BRANCH_N,
                                            "sweep": sweep, "checks": checks,
                                            "near_critical_eps": list(near_critical_eps)}, sweep),
                     "engine": backend,
                     "seconds": {"binodal": bn.seconds, "sweeps": fd["sweep"]["seconds"], "checks": t2 - t1,
                                 "total": time.perf_counter() - t0}},
    }
    return write_record(folder, data)


def _metadata(mod, ref: tuple, parameters: dict, sweep: dict) -> dict:
    """The record's metadata: the model, its parameters and constants, the seeds and the code version."""
    return {"model": mod.MODEL["name"], "sha256": mod.MODEL["sha256"], "generated_sha256": generated_sha256(mod),
            "bound_parameters": ref[1], "parameters": parameters,
            "seeds": {"sweep_up": sweep["seed"], "sweep_down": sweep["seed"] + 1},
            "constants": {"a_c": critical_drag(mod), "h_c": mod.H_C,
                          "A": float(mod.AMPLITUDE) if has_kink_theory(mod) else math.nan,
                          "control": control_name(mod), "control_side": control_side(mod), "family": mod.MODEL.get("family", "traffic"),
                          "flow": "V_e" if is_law(mod) else "U V", "reduction": getattr(mod, "REDUCTION", "mKdV")},
            "code_version": code_version(phase=PHASE_VERSION)}
