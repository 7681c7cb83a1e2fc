"""Theory against simulation for a generated traffic model (section 3.3 of the paper, and more).

For each (eps, N) of the paper's Figs. 1 and 2 (N eps = 16, a = a_c (1 - eps^2), h = h_c):

* the exact travelling wave of the ring (Newton, :mod:`runtime.traffic.travelling`): the fully
  relaxed steady state, its extremes, amplitude and speed;
* a time-stepped run (RK4, dt = 2^-4) from the paper's initial profile, stopped by the
  steady-state test of :mod:`runtime.traffic.steady` or the time limit; it reports whether it
  converged and its final distance to the travelling wave;
* theory: A, the coexistence curve, c0 (1 - eps^2 gamma*), the profile R(z).

It also extrapolates the travelling waves to eps -> 0 (eps N = 32, so that the kinks do not
interact) to hold the lattice against A and gamma*, and writes a Markdown report with
Fig. 1 (neutral and coexistence curves with the simulated extremes), Fig. 2 (rescaled
profiles on R(z), only z+ and z- fitted) and a space-time picture.
"""

from __future__ import annotations

import json
import math
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from scipy.optimize import curve_fit

from .. import __version__
from ..core.bound import bind
from ..core.errors import UsageError
from ..core.loader import load_generated
from ..core.outputs import check_output_folder, record_files, staged_folder
from ..core.results import Result
from .simulate import simulate
from .steady import Aligner
from .stepper import check_family
from .travelling import TravellingWave, extrapolate, travelling_wave

FIG_RUNS = ((0.5, 32), (0.25, 64), (0.125, 128), (0.0625, 256))
PAPER_AMPLITUDE_EPS16 = 1.14273  # the paper's simulated amplitude at eps = 1/16 (section 3.3)


@dataclass
class RunRow:
    eps: float
    n_cars: int
    wave: TravellingWave
    results: list[Result]  # time-stepped runs; the last is the one plotted and timed
    v_sim: float | None

    @property
    def result(self) -> Result | None:
        return self.results[-1] if self.results else None


#: Time limits, in units of 1/c0 (the time a long wave takes to pass one car), so that a slower model gets a
#: longer run: relaxation grows like eps^-4 (for the paper's model, c0 = 1.2: about 660, 1.1e4, 1.7e5 time units at
#: eps = 1/4, 1/8, 1/16). A run stops earlier once it is steady.
QUICK_T_MAX = 1.2e4
FULL_T_MAX = 2.4e5
CONTINUATION_T_MAX = 2.4e6  # eps = 1/16 from the converged eps = 1/8 state: steady by about 1.3e6 for the paper's model


def _velocity(result: Result, n_cars: int, guess: float) -> float | None:
    """Jam speed from the co-moving shifts of the last two snapshots (whole laps restored)."""
    if len(result.shift) < 2:
        return None
    dt = result.snap_t[-1] - result.snap_t[-2]
    ds = (result.shift[-1] - result.shift[-2]) % n_cars
    laps = round((guess * dt - ds) / n_cars)
    return float((ds + laps * n_cars) / dt)


def _extremes(result: Result, window: float = 100.0) -> tuple[float, float]:
    """max h and min h over the last `window` time units: every car passes every phase of a
    travelling profile, so these are its extremes even when the peak is sharp (eps = 1/2)."""
    k = max(1, int(np.searchsorted(result.t, result.t[-1] - window)))
    return float(result.h_max[k - 1:].max()), float(result.h_min[k - 1:].min())


def _profile_fit(mod, eps: float, r: np.ndarray) -> tuple[np.ndarray, float, float, float]:
    """Fit z+ and z- of R(z) (eq. zero-pbc) to r_n / (eps A), z = eps sqrt(6 gamma*) n.

    R(z) is not periodic, so the ring is first rolled to put the kink (steepest rise) at
    car N/4. Returns (rolled r, z+, z-, RMS deviation).
    """
    n_cars = len(r)
    rise = int(np.argmax(np.roll(r, -1) - r))
    r = np.roll(r, n_cars // 4 - rise)
    xi = eps * math.sqrt(6 * mod.GAMMA_STAR)
    z = xi * np.arange(n_cars, dtype=float)
    data = r / (eps * mod.AMPLITUDE)

    model = np.vectorize(mod.kink_profile, otypes=[float])  # R(z) of eq. (zero-pbc), as generated
    (zp, zm), _ = curve_fit(model, z, data, p0=(xi * n_cars / 4, xi * 3 * n_cars / 4))
    return r, float(zp), float(zm), float(np.sqrt(np.mean((model(z, zp, zm) - data) ** 2)))


def _unusable_ring(mod, eps: float) -> str | None:
    """Why the paper's ring at this eps cannot hold the model's jam, or None: the jam's plateau
    h_c - eps A (eq. order) must be a positive headway."""
    low = mod.H_C - eps * mod.AMPLITUDE
    if low <= 0.05 * mod.H_C:
        return (f"the jam's plateau h_c - eps A = {low:.4g} is not a positive headway (A = {mod.AMPLITUDE:.4g}, "
                f"h_c = {mod.H_C:.4g}): the weakly nonlinear jam does not exist this far from the critical point")
    return None


def _run_file(out: Path, eps: float, n_cars: int, init: str | None = None) -> Path:
    """Where a validation run of (eps, N) is saved (read back by the continuation at the next eps)."""
    return out / f"run_eps{eps:g}_N{n_cars}{'_' + init if init else ''}.npz"


def _final_profile(row: RunRow) -> np.ndarray:
    """The last simulated state, or the travelling wave at the cars when there is no run."""
    if row.result is not None:
        return row.result.r
    return row.wave.f[:: len(row.wave.x) // row.n_cars]


def _save_figure(fig, out: Path, name: str, files: dict) -> None:
    import matplotlib.pyplot as plt

    fig.tight_layout()
    fig.savefig(out / f"{name}.png", dpi=120)
    plt.close(fig)
    files[name.split("_")[0]] = f"{name}.png"


@dataclass(frozen=True)
class Relaxation:
    eps: float
    n_cars: int
    rate: float  # late exponential decay rate of the co-moving distance to the travelling wave (RK4)
    eigenvalue: float  # slowest nonzero eigenvalue of the lattice about its travelling wave
    theory: float  # the generated relaxation_rate(eps, N) = C eps^3 / (N - W/eps) (docs/slow_dynamics.md)
    points: int


def relaxation_rates(mod, eps: float, sizes: tuple[int, ...], detune: float = 1.15) -> list[Relaxation]:
    """Relaxation of a kink pair toward its steady state on rings of several sizes, three ways.

    Each ring starts from its own travelling wave with the width of eps * detune and the
    amplitude of eps (gamma off its selected value, one kink pair, so no other jams can
    form); the late decay rate of the co-moving distance is fitted where 1e-5 < distance < 1e-3
    (the faster harmonics of the same round trip have died out; RK4 at dt = 2^-4 leaves a floor
    near 2e-7). Beside it: the slowest nonzero eigenvalue of the lattice linearised about the
    exact travelling wave (:mod:`runtime.traffic.stability`), and the theory, the generated
    relaxation_rate(eps, N).
    """
    from .stability import slow_mode
    from .travelling import lattice_state

    out = []
    for n_cars in sizes:
        target = travelling_wave(mod, eps, n_cars)
        r, v = lattice_state(travelling_wave(mod, eps * detune, n_cars))
        theory = float(mod.relaxation_rate(eps, n_cars))
        snapshot = _whole(12.0 / theory / 1000, round)  # 1000 snapshots over e^-12 of the initial detuning
        res = simulate(mod, n_cars, eps=eps, t_max=1000 * snapshot, init="state", state=(r / detune, v / detune**2),
                       steady=Aligner(target), steady_tol=2e-6, snapshot_interval=snapshot)
        sel = (res.distance < 1e-3) & (res.distance > 1e-5)
        rate = -np.polyfit(res.snap_t[sel], np.log(res.distance[sel]), 1)[0] if sel.sum() > 5 else float("nan")
        out.append(Relaxation(eps, n_cars, float(rate), slow_mode(mod, eps, n_cars).rate, theory, int(sel.sum())))
    return out


def _whole(t: float, rounding=math.floor) -> float:
    """A time as a whole number of unit sample intervals (the runs here sample at interval 1)."""
    return float(max(1, rounding(t)))


def validate(model, quick: bool = False, out: str | Path | None = None, progress: bool = False,
             force: bool = False) -> Path:
    """Run the validation of a generated traffic module and write DIR/report.md, figures, results.

    It has no options of its own (runtime.validate refuses the granular family's runs, workers and
    scheduler for it: :func:`runtime.families.validate_options`). The folder is checked first
    (:func:`~runtime.core.outputs.check_output_folder`: empty, or a record of the same model and mode,
    unless force) and the record is written through a staging folder, so an interrupted validation
    leaves the old record as it was.

    Parameters
    ----------
    model : module, str or Path
        A generated traffic module, its path or its name.
    quick : bool
        eps = 1/2 and 1/4 only, shorter runs.
    out : str or Path, optional
        The record's folder (default validation/MODEL).
    progress : bool
        Progress bars on stderr.
    force : bool
        Replace a folder that holds something else.

    Returns
    -------
    Path
        The report.
    """
    mod = bind(load_generated(model))  # a plain parametric module at its defaults
    check_family(mod)
    name = mod.MODEL["name"]
    out = check_output_folder(Path(out or Path("validation") / name), name, quick, force)
    with staged_folder(out) as staging:
        _validate(mod, quick, staging, progress, out)
    return out / "report.md"


def _validate(mod, quick: bool, out: Path, progress: bool, final: Path) -> None:
    """The validation proper, written into ``out`` (the staging folder of ``final``)."""
    name = mod.MODEL["name"]
    start = time.perf_counter()
    runs = FIG_RUNS[:2] if quick else FIG_RUNS
    # the paper's own profile reproduces the paper; any other model starts from a kink pair in its own scales
    init = "paper-exact" if mod.MODEL.get("is_paper_model") else "paper"
    rows: list[RunRow] = []
    skipped: list[str] = []
    for eps, n_cars in runs:
        why = _unusable_ring(mod, eps)
        if why:
            skipped.append(f"eps = {eps:g}, N = {n_cars}: {why}")
            continue
        wave = travelling_wave(mod, eps, n_cars)
        steady = Aligner(wave)
        common = {"eps": eps, "steady": steady, "progress": progress}
        t_first = _whole((QUICK_T_MAX if quick else FULL_T_MAX) / mod.C0)
        results = [simulate(mod, n_cars, t_max=t_first, init=init, snapshot_interval=_whole(max(100.0, t_first / 2000), round),
                            **common)]
        if eps < 0.125 and rows and rows[-1].result is not None and rows[-1].result.metadata["converged"]:
            # the paper's profile does not relax at eps = 1/16; continue from the converged eps = 1/8 state
            previous = _run_file(out, rows[-1].eps, rows[-1].n_cars)
            t_cont = _whole(CONTINUATION_T_MAX / mod.C0)
            results.append(simulate(mod, n_cars, t_max=t_cont, init="continue", init_file=previous,
                                    snapshot_interval=_whole(t_cont / 2000, round), **common))
            results[-1].metadata["parameters"]["init_file"] = str(final / previous.name)  # where it will be
        for k, res in enumerate(results):  # the last run of a ring is its main file; earlier ones are named by init
            res.save(_run_file(out, eps, n_cars, None if k == len(results) - 1 else res.metadata["parameters"]["init"]))
        rows.append(RunRow(eps, n_cars, wave, results, _velocity(results[-1], n_cars, wave.v)))
    if not rows:
        raise UsageError(f"{name}: no ring of the validation can hold this model's jam: " + "; ".join(skipped))

    eps_x = np.array([1 / 4, 1 / 8, 1 / 16] if quick else [1 / 4, 1 / 8, 1 / 16, 1 / 32])
    waves_x = [travelling_wave(mod, e, int(32 / e)) for e in eps_x]
    amp0, amp2 = extrapolate(eps_x, np.array([w.amplitude for w in waves_x]))
    gam0, gam2 = extrapolate(eps_x, np.array([w.gamma(mod.C0) for w in waves_x]))

    relax_eps = 0.25
    relaxation = relaxation_rates(mod, relax_eps, (64, 128) if quick else (64, 128, 256))
    if not quick:  # the eps dependence at eps N = 16 (eps = 1/16 takes minutes more; see the issue note)
        relaxation += relaxation_rates(mod, 0.125, (128,))
    figures = _figures(mod, rows, out)
    report = _report(mod, rows, (eps_x, waves_x, amp0, amp2, gam0, gam2), figures, quick, time.perf_counter() - start,
                     skipped)
    report += _relaxation_section(mod, relaxation)
    (out / "report.md").write_text(report, encoding="utf-8")
    meta = {"model": name, "model_sha256": mod.MODEL["sha256"], "quick": quick, "runtime_version": __version__,
            "runs": [{"eps": r.eps, "N": r.n_cars, "init": r.results[0].metadata["parameters"]["init"],
                      "converged": bool(r.result.metadata["converged"]), "t": float(r.result.t[-1]),
                      "distance": float(r.result.distance[-1]) if len(r.result.distance) else None} for r in rows],
            "skipped": skipped, "files": record_files(out)}
    (out / "validation.json").write_text(json.dumps(meta, indent=2), encoding="utf-8")


def _figures(mod, rows: list[RunRow], out: Path) -> dict[str, str]:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    files = {}
    span = 1.25 * max(row.eps for row in rows) * max(mod.AMPLITUDE, abs(rows[0].wave.f).max() / rows[0].eps)
    hs = np.linspace(mod.H_C - span, mod.H_C + span, 400)
    fig, ax = plt.subplots(figsize=(6, 4.2))
    ax.plot(hs, [mod.neutral_curve(x) for x in hs], "k--", label="neutral curve $a_n(h)$")
    ax.plot(hs, [mod.coexistence_curve(x) for x in hs], "k-", label="coexistence curve (theory)")
    for row in rows:
        a = mod.A_C * (1 - row.eps**2)
        w = row.wave
        ax.plot([mod.H_C + w.f.max(), mod.H_C + w.f.min()], [a, a], "o", mfc="none", color="C0",
                label="travelling wave (Newton)" if row is rows[0] else None)
        if row.result is not None:
            ax.plot(list(_extremes(row.result)), [a, a], "x", color="C3",
                    label="RK4 simulation" if row is rows[0] else None)
    ax.set_xlabel("headway $h$")
    ax.set_ylabel("drag $a$")
    ax.set_xlim(hs[0], hs[-1])
    ax.set_ylim(mod.A_C * (1 - 1.3 * max(row.eps for row in rows) ** 2), mod.A_C * 1.08)
    ax.legend(fontsize=8)
    ax.set_title(f"{mod.MODEL['name']}: Fig. 1")
    _save_figure(fig, out, "fig1_coexistence", files)

    fig, ax = plt.subplots(figsize=(6, 4.2))
    zz = None
    for row in rows:
        r, zp, zm, _ = _profile_fit(mod, row.eps, _final_profile(row))
        z = row.eps * math.sqrt(6 * mod.GAMMA_STAR) * np.arange(row.n_cars)
        ax.plot(z - zp, r / (row.eps * mod.AMPLITUDE), ".", ms=3, label=f"N = {row.n_cars}, eps = {row.eps:g}")
        zz = (z - zp, zm - zp)
    if zz is not None:
        z = np.linspace(zz[0].min(), zz[0].max(), 600)
        ax.plot(z, [mod.kink_profile(x, 0.0, zz[1]) for x in z], "k-", lw=1, label="R(z) theory")
    ax.set_xlabel("$z - z_+$")
    ax.set_ylabel(r"$r_n / (\epsilon A)$")
    ax.legend(fontsize=8)
    ax.set_title(f"{mod.MODEL['name']}: Fig. 2 (rescaled profiles)")
    _save_figure(fig, out, "fig2_profiles", files)

    row = next((r for r in rows if r.result is not None and len(r.result.snapshots) > 3), None)
    if row is not None:
        fig, ax = plt.subplots(figsize=(6, 4.2))
        res = row.result
        mesh = ax.pcolormesh(np.arange(row.n_cars), res.snap_t, mod.H_C + res.snapshots, shading="auto", cmap="viridis")
        fig.colorbar(mesh, ax=ax, label="headway")
        ax.set_xlabel("car n")
        ax.set_ylabel("t")
        every = res.snap_t[1] - res.snap_t[0]
        ax.set_title(f"space-time, eps = {row.eps:g}, N = {row.n_cars} (snapshots every {every:g})")
        _save_figure(fig, out, "spacetime", files)
    return files


def _relaxation_section(mod, rows: list[Relaxation]) -> str:
    lines = ["## Relaxation toward the steady state (docs/slow_dynamics.md)", "",
             "Each ring starts from its travelling wave with 15 % too narrow kinks (see relaxation_rates). RK4: the late "
             "exponential decay of the co-moving distance to the travelling wave; lattice: the slowest nonzero eigenvalue of "
             "eq. (rOV2) linearised about the exact travelling wave; theory: relaxation_rate(eps, N) = C eps^3 / (N - W/eps), "
             f"C = {mod.RELAX_C:.6f}, W = {mod.RELAX_WIDTH:.6f}.", "",
             "| eps | N | RK4 rate | lattice eigenvalue | theory | RK4 / lattice | lattice / theory | 1/rate |",
             "|---|---|---|---|---|---|---|---|"]
    for r in rows:
        lines.append(f"| {r.eps:g} | {r.n_cars} | {r.rate:.5e} | {r.eigenvalue:.5e} | {r.theory:.5e} | "
                     f"{r.rate / r.eigenvalue:.4f} | {r.eigenvalue / r.theory:.4f} | {1 / r.rate:.0f} |")
    worst = max(abs(r.eigenvalue / r.theory - 1) for r in rows)
    small = [r for r in rows if r.eps <= 0.125]
    lines += ["", f"The lattice and the theory differ by at most {100 * worst:.2f} % on these rings"
              + (f" ({100 * max(abs(r.eigenvalue / r.theory - 1) for r in small):.2f} % for eps <= 1/8)" if small else "")
              + "; the difference is the O(eps^2) correction of the long-wave expansion (docs/slow_dynamics.md, section 5). "
              "The time-stepped rate measures the same eigenvalue "
              f"(RK4 / lattice within {100 * max(abs(r.rate / r.eigenvalue - 1) for r in rows):.2f} %)."]
    return "\n".join([*lines, ""])


def _rel(x: float, y: float) -> str:
    return f"{(x - y) / y:+.2e}"


def _report(mod, rows, extrap, figures, quick, wall, skipped=()) -> str:
    eps_x, waves_x, amp0, amp2, gam0, gam2 = extrap
    A, g = mod.AMPLITUDE, mod.GAMMA_STAR
    lines = [f"# Validation: `{mod.MODEL['name']}` ({'quick' if quick else 'full'})", "",
             f"Model sha256 `{mod.MODEL['sha256'][:16]}...`, runtime {__version__}, {wall:.0f} s wall. "
             f"a = a_c (1 - eps^2), h = h_c = {mod.H_C:.6f}, RK4 dt = 2^-4.", "",
             "## Amplitude and extremes (Fig. 1)", "",
             "RK4 extremes are taken over the last 100 time units (each car passes every phase of the wave).", "",
             "| eps | N | source | h_max | h_min | (h_max - h_min)/(2 eps) | vs A | dev/eps^2 | (h_max - h_c)/eps | (h_c - h_min)/eps |",
             "|---|---|---|---|---|---|---|---|---|---|"]
    for row in rows:
        w = row.wave
        sources = [("travelling wave", mod.H_C + w.f.max(), mod.H_C + w.f.min())]
        for res in row.results:
            meta = res.metadata
            state = "steady" if meta["converged"] else f"NOT steady (distance {res.distance[-1]:.1e})"
            sources.append((f"RK4 from {meta['parameters']['init']}, t = {res.t[-1]:.0f}, {state}", *_extremes(res)))
        for label, hmax, hmin in sources:
            amp = (hmax - hmin) / (2 * row.eps)
            lines.append(f"| {row.eps:g} | {row.n_cars} | {label} | {hmax:.6f} | {hmin:.6f} | {amp:.6f} | {_rel(amp, A)} | "
                         f"{(amp - A) / A / row.eps**2:+.3f} | {(hmax - mod.H_C) / row.eps:.5f} | {(mod.H_C - hmin) / row.eps:.5f} |")
    theta_min = min(abs(mod.THETA_PLUS), abs(mod.THETA_MINUS))
    overlap = math.exp(-0.5 * rows[0].eps * rows[0].n_cars * math.sqrt(6 * g) * theta_min)
    eps_small = min(r.eps for r in rows)
    lines += ["", f"Theory: A = {A:.6f}. On the paper's rings (eps N = {rows[0].eps * rows[0].n_cars:g}) the kink and the "
              f"antikink interact by about exp(-eps N sqrt(6 gamma*) min|theta| / 2) = {overlap:.1e}, against "
              f"eps^2 = {eps_small**2:.1e} at the smallest eps here: "
              + ("not small, so dev/eps^2 drifts along this column; on rings with eps N = 32 (the extrapolation below) "
                 "the deviation is cleanly c2 eps^2." if overlap > 0.1 * eps_small**2 else
                 "small, so dev/eps^2 measures the O(eps^2) correction itself.")]
    if skipped:
        lines += ["", "Rings not run: " + "; ".join(skipped) + "."]
    r16 = next((r for r in rows if r.eps == 0.0625), None)
    if r16 is not None and mod.MODEL.get("is_paper_model"):
        amp16 = r16.wave.amplitude
        lines += ["", f"The paper reports A = {PAPER_AMPLITUDE_EPS16} from its simulation at eps = 1/16, N = 256 (0.53 % above "
                  f"theory). The fully relaxed state (the exact travelling wave of the same ring) has A = {amp16:.6f} "
                  f"({_rel(amp16, A)} from theory; the paper's value is {_rel(PAPER_AMPLITUDE_EPS16, amp16)} above it): the paper's "
                  "number does not reproduce as a steady-state value; it is consistent with a run that had not relaxed "
                  "(the relaxation time at eps = 1/16 is about 1.7e5, and from the paper's profile the run oscillates)."]
    lines += ["", "## Extrapolation of the lattice to eps -> 0 (travelling waves, eps N = 32)", "",
              "| eps | N | amplitude | (amplitude/A - 1)/eps^2 | gamma = (c0 - v)/(c0 eps^2) |", "|---|---|---|---|---|"]
    for e, w in zip(eps_x, waves_x, strict=True):
        lines.append(f"| {e:g} | {w.n_cars} | {w.amplitude:.7f} | {(w.amplitude / A - 1) / e**2:.4f} | {w.gamma(mod.C0):.7f} |")
    lines += ["", f"Fit c0 + c2 eps^2 + c4 eps^4: A -> {amp0:.7f} (theory {A:.7f}, {_rel(amp0, A)}), "
              f"gamma -> {gam0:.7f} (theory gamma* {g:.7f}, {_rel(gam0, g)}).", "",
              f"The O(eps^2) coefficients are c2 = {amp2:.4f} for A (c2/A = {amp2 / A:.4f}) and {gam2:.4f} for gamma.", "",
              "## Jam velocity (co-moving frame)", "",
              "| eps | N | theory c0 (1 - eps^2 gamma*) | travelling wave | RK4 |", "|---|---|---|---|---|"]
    for row in rows:
        theory = mod.jam_velocity(row.eps)
        sim = f"{row.v_sim:.6f} ({_rel(row.v_sim, theory)})" if row.v_sim is not None else "-"
        lines.append(f"| {row.eps:g} | {row.n_cars} | {theory:.6f} | {row.wave.v:.6f} ({_rel(row.wave.v, theory)}) | {sim} |")
    lines += ["", "## Profiles (Fig. 2)", "", "| eps | N | z+ | z- | z- - z+ | RMS of r/(eps A) - R(z) |", "|---|---|---|---|---|---|"]
    for row in rows:
        _, zp, zm, rms = _profile_fit(mod, row.eps, _final_profile(row))
        lines.append(f"| {row.eps:g} | {row.n_cars} | {zp:.3f} | {zm:.3f} | {zm - zp:.3f} | {rms:.4f} |")
    lines += ["", *(f"![{k}]({v})" for k, v in figures.items()), ""]
    return "\n".join(lines) + "\n"
