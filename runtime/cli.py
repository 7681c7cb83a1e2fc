"""``python -m runtime simulate|resume|validate|spectrum|sweep|phase-diagram|stability-map ...``: run or validate a generated model.

MODEL is a generated module's path (generated/gov_paper.py) or its name (gov_paper).
Exit status (the same codes as ``python -m derive``): 0 success, 2 unusable input (a parameter,
a file, an output path, or a run that stopped at a collision or a non-finite value; one line),
3 a failed independent check, 130 interrupted (SIGINT or SIGTERM: temporary files removed, the
last checkpoint kept), 70 an internal error (rerun with --debug for the traceback). Every input
and output path is checked before anything is computed; the output file is written only when
the run completed, and an existing file is replaced only if this runtime wrote it (or --force).
"""

from __future__ import annotations

import argparse
import json
import sys
import traceback
from pathlib import Path

from .core.errors import (
    EXIT_INTERNAL,
    EXIT_INTERRUPTED,
    EXIT_OK,
    EXIT_USAGE,
    HNError,
    Interrupted,
    UsageError,
)
from .core.signals import interruptible
from .families import REGISTRY, entry_of, family_named, family_of, require

# numpy, scipy, numba and dask are imported by the commands that use them, not here: `python -m runtime --help`
# (and a refused argument) answers without them (tests/cli/test_cli_imports.py; benchmarks/bench_cli.py)

PROG = "python -m runtime"
#: The initial conditions of ``simulate --init``, per family (runtime.families; the traffic ones are
#: runtime.traffic.simulate.CLI_INITS, which imports scipy, the law's runtime.law.simulate.CLI_INITS: tests hold them equal).
CLI_INITS = REGISTRY["traffic"].inits
LAW_INITS = REGISTRY["law"].inits


class _Parser(argparse.ArgumentParser):
    """argparse with its errors as one line (``runtime: error: ...``) and exit 2."""

    def error(self, message: str):
        print(f"runtime: error: {message} (see {self.prog} --help)", file=sys.stderr)
        sys.exit(EXIT_USAGE)


def _common(p: argparse.ArgumentParser) -> None:
    p.add_argument("--force", action="store_true", help="overwrite an output file (or folder) this runtime did not write")
    p.add_argument("--debug", action="store_true", help="show the traceback of an error")


def _engine_options(p: argparse.ArgumentParser, what: str = "") -> None:
    """--workers / --scheduler (runtime.core.engine), one or the other; ``what`` prefixes the help."""
    group = p.add_mutually_exclusive_group()
    group.add_argument("--workers", type=int, default=None,
                       help=f"{what}local Dask worker processes (default: chosen by the work: this process and its threads, "
                            "a local cluster of every core only for long jobs; 0 or 1: in this process)")
    group.add_argument("--scheduler", default=None, metavar="ADDRESS",
                       help=f"{what}run on an existing Dask cluster (tcp://host:8786, see docs/engine.md) instead of "
                            "local workers")


def _settings(p: argparse.ArgumentParser) -> None:
    p.add_argument("--set", action="append", default=[], metavar="NAME=VALUE",
                   help="a parametric model at another value of a parameter (its constants from constants(**values))")


def _floats(text: str) -> list[float]:
    try:
        return [float(x) for x in text.split(",") if x.strip()]
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected comma-separated numbers, got {text!r}") from None


def _pair(text: str) -> tuple[float, float]:
    try:
        lo, hi = (float(x) for x in text.split(":"))
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected LOW:HIGH, got {text!r}") from None
    return lo, hi


def _ints(text: str) -> list[int]:
    try:
        return [int(x) for x in text.split(",") if x.strip()]
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected comma-separated integers, got {text!r}") from None


def _model(args):
    """The generated module of the command, bound at its --set values (runtime.core.bound)."""
    from .core.bound import bind, parse_settings
    from .core.loader import load_generated

    mod = load_generated(args.model)
    return bind(mod, parse_settings(mod, getattr(args, "set", [])))


def _parser() -> argparse.ArgumentParser:
    parser = _Parser(prog=PROG, description=__doc__.split("\n\n")[0])
    sub = parser.add_subparsers(dest="command", required=True)
    sim = sub.add_parser("simulate", help="integrate eq. (rOV2) or any law with fixed-step RK4 and save the result (.npz)",
                         description="Integrate the ring lattice of a generated traffic model (eq. rOV2) or of a "
                                     "generated acceleration law with fixed-step RK4.")
    sim.add_argument("model", help="generated module path or model name (e.g. gov_paper, idm)")
    sim.add_argument("--N", type=int, default=100, help="number of cars on the ring (>= 3; default 100)")
    drag = sim.add_mutually_exclusive_group()
    drag.add_argument("--eps", type=float, help="distance below the critical point: a = a_c (1 - eps^2), 0 <= eps < 1 "
                                                "(a law: its control parameter at CONTROL_C (1 - CONTROL_SIDE eps^2), h = H_C)")
    drag.add_argument("--a", type=float, help="drag coefficient a > 0 (instead of --eps; traffic models: one of the two; "
                                              "a law's parameters are set with --set)")
    sim.add_argument("--h", type=float, default=None,
                     help="mean headway (default: the model's h_c; a law needs --h or --eps)")
    sim.add_argument("--dt", type=float, default=2.0**-4, help="RK4 time step (default 2^-4, the paper's)")
    sim.add_argument("--t-max", type=float, default=1000.0,
                     help="integration time, a whole number of sample intervals (default 1000)")
    sim.add_argument("--sample-interval", type=float, default=1.0,
                     help="time between recorded headway extremes, a multiple of dt (default 1)")
    sim.add_argument("--init", choices=CLI_INITS + tuple(i for i in LAW_INITS if i not in CLI_INITS), default=None,
                     help="initial profile: paper (a kink pair in the model's scales; the default), paper-exact (section "
                          "3.3's profile), uniform (seeded perturbation), file (--init-file, same N), continue (--init-file "
                          "at another eps, rescaled), travelling (the Newton travelling wave); a law: perturbed (the "
                          "uniform flow, seeded displacements; the default) or uniform (exactly)")
    sim.add_argument("--init-file", type=Path, default=None, help="result .npz for --init file/continue")
    sim.add_argument("--seed", type=int, default=None, help="seed (>= 0) of the numpy SeedSequence (uniform init); recorded")
    sim.add_argument("--out", type=Path, default=None,
                     help="output .npz, written atomically when the run completes (default MODEL.npz here)")
    sim.add_argument("--checkpoint", type=Path, default=None,
                     help="save the run state here every --checkpoint-interval and on Ctrl-C (continue with `resume`)")
    sim.add_argument("--checkpoint-interval", type=float, default=1.0e5,
                     help="time between checkpoints, a whole number of sample intervals (default 1e5)")
    _settings(sim)
    _common(sim)
    res = sub.add_parser("resume", help="continue a checkpointed run to its end (bitwise the same result)",
                         description="Continue a run saved with a checkpoint (simulate --checkpoint, or a noisy run of "
                                     "the Python API); the generated module must be unchanged.")
    res.add_argument("checkpoint", type=Path, help="checkpoint .npz (simulate --checkpoint, or run_noisy(checkpoint=...))")
    res.add_argument("--out", type=Path, required=True, help="output .npz of the completed run")
    _common(res)
    val = sub.add_parser("validate", help="hold simulation against theory (Figs. 1 and 2, velocity, extrapolation)",
                         description="Run the paper's experiments for a generated model and write a report.")
    val.add_argument("model", help="generated module path or model name (e.g. gov_paper)")
    val.add_argument("--quick", action="store_true", help="eps = 1/2 and 1/4 only, shorter runs (about a minute)")
    val.add_argument("--out", type=Path, default=None,
                     help="output folder (default validation/MODEL): empty, or holding a record of the same model and mode")
    val.add_argument("--runs", type=int, default=None,
                     help="granular models: runs per mu (default 400, --quick 24)")
    _engine_options(val, "granular models: ")
    _settings(val)
    _common(val)
    spec = sub.add_parser("spectrum", help="granular family: a noisy ensemble (eq. 1d_powder) and its spectral exponents",
                          description="Run an ensemble of independent noisy runs of a generated granular model, fit the "
                                      "exponents of the power spectra of its observables and save the ensemble (.npz).")
    spec.add_argument("model", help="generated module path or model name (e.g. granular_paper)")
    spec.add_argument("--N", type=int, default=256, help="number of particles (default 256)")
    spec.add_argument("--mu", type=float, default=1 / 64, help="T = T_c (1 - mu) (default 1/64, the paper's)")
    spec.add_argument("--X", type=float, default=9 / 1024, help="noise amplitude: uniform in [-X, X] (default 9/1024)")
    spec.add_argument("--noise", choices=("uniform", "gaussian"), default="uniform",
                      help="uniform in [-X, X] (the paper's simulation) or Gaussian of the same variance X^2/3")
    spec.add_argument("--conserve", action="store_true", help="remove the particle mean of the noise (conserves sum h_n)")
    spec.add_argument("--dt", type=float, default=1 / 16, help="RK4 step (default 1/16); the noise intensity is X^2 dt/3")
    spec.add_argument("--t-max", type=float, default=2.0**11,
                      help="length of each run, >= 200 sample intervals for the fits (default 2^11)")
    spec.add_argument("--runs", type=int, default=100, help="number of independent runs (default 100)")
    spec.add_argument("--seed", type=int, default=0, help="root seed: run i uses SeedSequence(seed).spawn(runs)[i]")
    _engine_options(spec)
    spec.add_argument("--out", type=Path, required=True, help="output .npz of the ensemble (written atomically)")
    _settings(spec)
    _common(spec)
    sw = sub.add_parser("sweep", help="a traffic model over a grid of parameters, eps and N (constants, travelling waves, "
                                      "optionally RK4), on Dask", description="Sweep a generated traffic model over a grid "
                                      "and write DIR/sweep.json and a figure (runtime.traffic.sweep).")
    sw.add_argument("model", help="generated module path or model name (e.g. gov_family)")
    sw.add_argument("--set", action="append", default=[], metavar="NAME=V1,V2 | NAME=LOW:HIGH:COUNT",
                    help="parameter values of the grid (several --set: their product; the same name twice: both lists)")
    sw.add_argument("--eps", type=_floats, default=[0.125], help="eps values, comma-separated (default 0.125)")
    sw.add_argument("--N", type=_ints, default=None, help="ring sizes, comma-separated (default 16/eps)")
    sw.add_argument("--simulate", action="store_true", help="also run RK4 to the steady state at every point")
    _engine_options(sw)
    sw.add_argument("--out", type=Path, required=True, help="output folder (empty, or holding a sweep of the same model)")
    _common(sw)
    sm = sub.add_parser("stability-map", help="a law's string-unstable headways (and densities) over a grid of two "
                                              "parameters, with the convective / absolute split, on Dask",
                        description="For each point of a parameter grid, the headway and density intervals where the "
                                    "uniform flow of a generated law is string unstable; writes DIR/stability_map.json "
                                    "and a figure (runtime.law.stability_map).")
    sm.add_argument("model", help="generated law module path or model name (e.g. idm)")
    sm.add_argument("--set", action="append", default=[], metavar="NAME=LOW:HIGH:COUNT",
                    help="a parameter range of the grid (one or two --set: their product)")
    sm.add_argument("--h", type=_pair, default=None, metavar="LOW:HIGH",
                    help="headways scanned (default: the model's h_range)")
    sm.add_argument("--n-headways", type=int, default=161, help="headways of the scan per point (default 161)")
    _engine_options(sm)
    sm.add_argument("--out", type=Path, required=True, help="output folder (empty, or holding a stability map of the "
                                                            "same model)")
    _common(sm)
    ph = _phase_parser(sub)
    _settings(ph)
    _engine_options(ph)
    _common(ph)
    return parser


def _light_module(relative: str):
    """A dependency-free module of this package, loaded from its file: importing it by name would run its
    package's ``__init__`` (numpy and the compiled code), which ``--help`` must not wait for."""
    from importlib.util import module_from_spec, spec_from_file_location

    spec = spec_from_file_location(f"_light_{Path(relative).stem}", Path(__file__).parent / relative)
    module = module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def _phase_parser(sub) -> argparse.ArgumentParser:
    """The ``phase-diagram`` subcommand (``_phase_diagram`` runs it); its defaults from runtime.traffic.phase_defaults."""
    pd = _light_module("traffic/phase_defaults.py")

    ph = sub.add_parser("phase-diagram", help="binodal, spinodal and fundamental diagram of a traffic model or a law (JSON, figures)",
                        description="Follow the jammed travelling waves in a (a law: in its control parameter; "
                                    "pseudo-arclength), converge their plateaus in N, and write DIR/phase_diagram.json "
                                    "with the phase and fundamental diagrams. A law whose reduction is KdV (the IDM) has no "
                                    "binodal: its record holds the exact one-jam waves of the sweeps' ring instead.")
    ph.add_argument("model", help="generated module path or model name (e.g. gov_paper, fvdm)")
    ph.add_argument("--a", type=_floats, default=None,
                    help=f"drags (a law: control values) of the binodal table, comma-separated, on the unstable side "
                         f"of a_c (default {pd.DEFAULT_A_OVER_AC[0]} ... {pd.DEFAULT_A_OVER_AC[-1]} a_c, down to the branch "
                         "end; a law destabilised as its control grows: a_c divided by them, upwards)")
    ph.add_argument("--a-fundamental", type=float, default=None,
                    help=f"drag of the fundamental diagram (default {pd.A_FUNDAMENTAL_OVER_AC} a_c; a law destabilised "
                         f"as its control grows: a_c / {pd.A_FUNDAMENTAL_OVER_AC})")
    ph.add_argument("--sweep-n", type=int, default=pd.SWEEP_N_CARS, help="cars of the density sweeps (default %(default)s)")
    ph.add_argument("--sweep-t", type=float, default=pd.SWEEP_T_RUN,
                    help="run length per density of the sweeps (default %(default)g)")
    ph.add_argument("--quick", action="store_true",
                    help="skip the checks: the eps -> 0 deviation fit (about a minute) and the mean-headway independence")
    ph.add_argument("--tol", type=float, default=pd.TOL,
                    help="rings are doubled until the plateaus change by less than this (default %(default)g)")
    ph.add_argument("--seed", type=int, default=pd.SWEEP_SEED,
                    help="seed (>= 0) of the density sweeps' perturbations: SEED up, SEED + 1 down (default %(default)s); "
                         "recorded")
    ph.add_argument("--out", type=Path, required=True,
                    help="output folder (empty, or holding a phase diagram of the same model and mode)")
    return ph


def main(argv: list[str] | None = None) -> int:
    """The error boundary: every outcome is one line on stderr and an exit status (see the module docstring)."""
    args = _parser().parse_args(argv)
    try:
        with interruptible():
            return COMMANDS[args.command](args)
    except (Interrupted, KeyboardInterrupt) as exc:
        name = exc.signal_name if isinstance(exc, Interrupted) else "SIGINT"
        detail = exc.detail if isinstance(exc, Interrupted) else "; ".join(getattr(exc, "__notes__", []))
        print(f"runtime: interrupted ({name}){' ' + detail if detail else ''}", file=sys.stderr)
        return EXIT_INTERRUPTED
    except HNError as exc:  # a UsageError (2) or a CheckFailed (3): hn_errors' table
        return _fail(args, f"runtime: {exc.label}: {exc}", exc.exit_status)
    except MemoryError as exc:
        return _fail(args, f"runtime: error: out of memory ({exc or 'an allocation failed'}): choose a smaller run",
                     EXIT_USAGE)
    except OSError as exc:
        return _fail(args, f"runtime: error: {exc}", EXIT_USAGE)
    except Exception as exc:
        task_error = getattr(exc, "exception", None)  # an engine TaskError: a task's own refusal keeps its label and status
        if isinstance(task_error, HNError):
            return _fail(args, f"runtime: {task_error.label}: {exc}", task_error.exit_status)
        return _fail(args, f"runtime: internal error: {type(exc).__name__}: {exc} (rerun with --debug for the traceback)",
                     EXIT_INTERNAL)


def _fail(args, line: str, status: int) -> int:
    if args.debug:
        traceback.print_exc()
    print(" ".join(line.split("\n")), file=sys.stderr)
    return status


def _simulate(args) -> int:
    from .core.outputs import check_output_file

    target = args.out if args.out is not None else Path(f"{Path(args.model).stem}.npz")  # simulate's default
    out = check_output_file(target, args.force)
    if args.command == "resume":
        from . import resume

        result = resume(args.checkpoint, progress=True)  # a checkpoint of either family
    else:
        if args.checkpoint is not None:
            check_output_file(args.checkpoint, args.force, option="--checkpoint")
            _keep_a_checkpoint(args.checkpoint, args.force)
            if args.checkpoint.resolve() == out.resolve():
                raise UsageError(f"--checkpoint {args.checkpoint} and --out are the same file; give two names")
        mod = _model(args)
        simulate = _simulator(mod)
        given = {k: v for k, v in (("init", args.init), ("init_file", args.init_file)) if v is not None}
        _check_init(mod, args.init)
        result = simulate(mod, args.N, eps=args.eps, a=args.a, h=args.h, dt=args.dt, t_max=args.t_max,
                          seed=args.seed, sample_interval=args.sample_interval, progress=True,
                          checkpoint=args.checkpoint, checkpoint_interval=args.checkpoint_interval, **given)
    path = result.save(out)
    print(family_named(result.metadata.get("family"), str(path)).describe(result, path))  # the family's own line
    return EXIT_OK


def _keep_a_checkpoint(path: Path, force: bool) -> None:
    """A new run does not replace a checkpoint of a run silently (re-running an interrupted command restarted from
    t = 0 and overwrote a checkpoint hours further along): resume it, or --force to start over."""
    from .core.outputs import read_metadata

    info = read_metadata(path) if path.exists() and not force else None
    if info is None or not str(info.get("format", "")).startswith("hn-runtime checkpoint"):
        return
    try:
        problem = info["problem"]
        at = f" saved at t = {int(info['done']) * float(problem['sample_interval']):g} of {float(problem['t_max']):g}"
    except (KeyError, TypeError, ValueError):
        at = ""
    raise UsageError(f"--checkpoint {path}: holds a run{at} (an interrupted run, or a finished run's last periodic "
                     f"save); continue it with `python -m runtime resume {path} --out FILE.npz`, or pass --force to "
                     "start over and replace it")


def _check_init(mod, init: str | None) -> None:
    """--init must be one of the module's family's (argparse takes the union of the families'; the simulate of a
    family names its own API's inits, "state" among them, which the command line has no way to give)."""
    inits = entry_of(mod).inits  # a family without a simulate (granular) has none: its refusal comes from simulate
    if init is not None and inits and init not in inits:
        raise UsageError(f"{mod.MODEL.get('name')}: --init {init} is not an initial condition of a "
                         f"{mod.MODEL.get('family')} model; choose one of {', '.join(inits)}")


def _simulator(mod):
    """The simulate of the module's family (runtime.families); the traffic one otherwise, which refuses the
    module and names the command that runs it."""
    simulate = getattr(family_of(mod), "simulate", None)
    if simulate is None:
        from .traffic.simulate import simulate
    return simulate


def _validate(args) -> int:
    from . import validate

    print(validate(_model(args), quick=args.quick, out=args.out, progress=True, force=args.force, runs=args.runs,
                   workers=args.workers, scheduler=args.scheduler))
    return EXIT_OK


def _spectrum(args) -> int:
    from .core.outputs import check_output_file
    from .granular.ensemble import check_ensemble, run_ensemble
    from .granular.run import NoisySetup
    from .granular.validate import check_record, exponents

    out = check_output_file(args.out, args.force)
    mod = _model(args)
    require(mod, "spectrum")
    name = mod.MODEL["name"]
    setup = NoisySetup(N=args.N, mu=args.mu, X=args.X, noise=args.noise, conserve=args.conserve, dt=args.dt,
                       t_max=args.t_max)
    check_ensemble(name, setup, args.runs, args.seed, args.workers)
    check_record(name, setup)
    ens = run_ensemble(mod, setup, args.runs, seed=args.seed, workers=args.workers, progress=True,
                       scheduler=args.scheduler)
    path = ens.save(out)
    rows, _ = exponents(ens, n_boot=200)
    lines = [f"{path}: {ens.metadata['model']}, {args.runs} runs, mu = {args.mu:g}, seed {args.seed} "
             f"({ens.metadata['wall_seconds']:.1f} s); alpha of P(f) ~ f^-alpha, f in cycles per record, 95 % bootstrap:"]
    for r in rows:
        lines.append(f"  {r.observable + ' [' + r.estimator + ']':>24} f = {r.f_range[0]}..{r.f_range[1]}: "
                     f"{r.fit.alpha:.3f}  [{r.fit.ci_low:.3f}, {r.fit.ci_high:.3f}]")
    print("\n".join(lines))
    return EXIT_OK


def _sweep(args) -> int:
    from .traffic.sweep import run_sweep

    path = run_sweep(args.model, args.set, eps_values=args.eps, n_values=args.N, simulate=args.simulate,
                     workers=args.workers, scheduler=args.scheduler, out=args.out, progress=True, force=args.force)
    points = json.loads(path.read_text(encoding="utf-8"))["points"]
    failed = sum("error" in p for p in points)
    runs_failed = sum("error" in p.get("simulation", {}) for p in points)
    print(f"{path}: {len(points)} points" + (f", {failed} without a result (their errors are recorded)" if failed else "")
          + (f", {runs_failed} RK4 runs failed (recorded under 'simulation')" if runs_failed else ""))
    return EXIT_OK


def _phase_diagram(args) -> int:
    from .traffic.phase import phase_diagram

    path = phase_diagram(_model(args), a_values=args.a, out=args.out, a_fundamental=args.a_fundamental,
                         sweep={"n_cars": args.sweep_n, "t_run": args.sweep_t, "seed": args.seed}, tol=args.tol,
                         checks=not args.quick, workers=args.workers, scheduler=args.scheduler, force=args.force)
    data = json.loads(path.read_text(encoding="utf-8"))
    rows, meta = data["binodal"], data["metadata"]
    if "ring_jams" in data:  # a KdV law (runtime.law.jam_diagram): the jams of the sweeps' ring, no binodal
        from .law.jam_diagram import branch_end

        jams = data["ring_jams"]
        print(f"{path}: {meta['model']}, no binodal (reduction KdV); {len(jams['rows'])} one-jam waves on "
              f"{jams['n_cars']} cars at h = {jams['h']:.6g}, the branch {branch_end(jams)}; fundamental diagram at "
              f"{jams['control']} = {data['fundamental']['a']:.4g} ({meta['seconds']['total']:.0f} s, {meta['engine']['backend']})")
        return EXIT_OK
    lo, hi = min(r["a"] for r in rows), max(r["a"] for r in rows)
    print(f"{path}: {meta['model']}, {len(rows)} binodal points, {meta['constants'].get('control', 'a')} = {lo:.4g} .. {hi:.4g}; "
          f"branch: {data['branch']['stopped_by']} ({meta['seconds']['total']:.0f} s, {meta['engine']['backend']})")
    return EXIT_OK


def _stability_map(args) -> int:
    from .law.stability_map import run_cli

    print(run_cli(args))
    return EXIT_OK


COMMANDS = {"simulate": _simulate, "resume": _simulate, "validate": _validate, "spectrum": _spectrum,
            "sweep": _sweep, "phase-diagram": _phase_diagram, "stability-map": _stability_map}
