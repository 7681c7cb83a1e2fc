"""Section 4 held against simulation: noisy ensembles, power spectra, exponents, Fig. 3.

For mu = +1/64 (the paper's Fig. 3), -1/64 and far from the neutral curve (mu = -1, T = 2 T_c,
where the paper expects a whitening spectrum) an ensemble of the paper's setup
(:class:`runtime.granular.run.NoisySetup`) is run, and for each observable the exponent alpha of
P(f) ~ f^-alpha is fitted over the paper's range f = 10..1000 and over its two decades,
with a bootstrap interval over runs (:mod:`runtime.analysis.spectrum`). A fourth ensemble at the
first mu uses a noise that conserves sum h_n (its particle mean removed), as a cross-check
of what the ring length's random walk does to rho(t).

The unit of f. The paper samples rho(t) at interval 1 until t = 2^11 and fits f between 10
and 1000 "in units of 1/(2 pi)"; with 2048 samples the only reading that stays below the
Nyquist frequency is the DFT index, f = cycles per record (1 cycle per 2048 time units);
that is the f of every table here.

Observables: the paper's rho(t) = (1/N) sum 1/h_n with the paper's estimator (plain |FFT|^2:
boxcar window, no detrending) and with a Hann window and linear detrending; mean_h = L/N
(the ring length, which the non-conserving noise makes a random walk); rho - 1/mean_h (what
is left of rho once the ring-length walk is taken out); the fixed detector; density Fourier
modes rho_m (folded two-sided spectrum).
"""

from __future__ import annotations

import json
import time
from dataclasses import asdict, dataclass, replace
from pathlib import Path

import numpy as np

from .. import __version__
from ..analysis.spectrum import ExponentFit, Spectrum, ensemble_periodogram, fit_exponent
from ..core.bound import bind
from ..core.engine import Engine
from ..core.errors import UsageError
from ..core.loader import load_generated
from ..core.outputs import check_output_folder, record_files, staged_folder
from .ensemble import Ensemble, check_ensemble, run_ensemble, setup_of
from .run import NoisySetup
from .stepper import check_family
from .theory import local_exponent
from .theory import spectrum as theory_spectrum

STUDY_MUS = (1 / 64, -1 / 64, -1.0)
FIT_RANGES = ((10, 1000), (10, 100), (100, 1000))
PAPER_ALPHA = 4 / 3
ESTIMATORS = {"paper": ("boxcar", False), "hann": ("hann", "linear")}
SHOWN_MODES = (1, 4, 16)


@dataclass(frozen=True)
class ExponentRow:
    case: str  # "mu = +0.01562" or "mu = +0.01562, conserving noise"
    mu: float
    observable: str
    estimator: str
    f_range: tuple[float, float]
    fit: ExponentFit


def observables(ens: Ensemble) -> dict[str, np.ndarray]:
    """The series whose spectra are studied, each (runs, samples)."""
    s = ens.arrays
    out = {"rho": s["rho"], "mean_h": s["mean_h"], "rho - 1/mean_h": s["rho"] - 1.0 / s["mean_h"],
           "detector": s["detector"]}
    modes = list(setup_of(ens).modes)
    for m in SHOWN_MODES:
        if m in modes:
            out[f"rho_m{m}"] = s["modes"][:, :, modes.index(m)]
    return out


def exponents(ens: Ensemble, n_boot: int = 1000, seed: int = 0) -> tuple[list[ExponentRow], dict[str, Spectrum]]:
    """Fitted exponents of every observable and estimator over FIT_RANGES, and the spectra."""
    rows, spectra = [], {}
    setup = setup_of(ens)
    mu, case = setup.mu, case_label(setup)
    for name, series in observables(ens).items():
        estimators = ESTIMATORS if name == "rho" else {"hann": ESTIMATORS["hann"]}
        ranges = list(FIT_RANGES)
        if name.startswith("rho_m"):  # above the carrier peak of the mode (see carrier_index)
            lo = int(np.ceil(4 * carrier_index(ens, int(name[5:]))))
            if lo * 3 <= min(1000, setup.n_samples // 2):
                ranges.append((lo, 1000))
        for est, (window, detrend) in estimators.items():
            spec = ensemble_periodogram(series, dt=setup.sample_interval, window=window, detrend=detrend)
            spectra[f"{name} [{est}]"] = spec
            for fr in ranges:
                if fr[1] <= spec.f_index[-1]:
                    rows.append(ExponentRow(case, mu, name, est, fr, fit_exponent(spec, f_range=fr, n_boot=n_boot, seed=seed)))
    return rows, spectra


def check_record(name: str, setup: NoisySetup) -> None:
    """Refuse a record too short for the narrowest fit range: f up to hi needs n_samples >= 2 hi (Nyquist)."""
    shortest = min(hi for _, hi in FIT_RANGES)
    if setup.n_samples < 2 * shortest:
        raise UsageError(f"{name}: t_max = {setup.t_max:g} gives a record of {setup.n_samples} samples; the spectral fits "
                         f"(f up to {shortest} cycles per record) need at least {2 * shortest} samples: use "
                         f"t_max >= {2 * shortest * setup.sample_interval:g}")


def case_label(setup: NoisySetup) -> str:
    return f"mu = {setup.mu:+.4g}" + (", conserving noise" if setup.conserve else "")


def carrier_index(ens: Ensemble, m: int) -> float:
    """The frequency (cycles per record) at which mode m of the lab-frame density rotates: the particles drift
    at V_cm, so rho_m ~ exp(2 pi i m V_cm t / L) and its spectrum peaks at m V_cm t_max / L."""
    s = ens.arrays
    v_cm = float(np.mean(s["x_cm"][:, -1] / ens.t[-1]))
    length = float(np.mean(s["mean_h"])) * setup_of(ens).N
    return m * v_cm * ens.t[-1] / length


@dataclass(frozen=True)
class TheoryCurve:
    """The linear relaxation theory's P_k(f) (eqs. form, h(u)) for density mode m, in the simulation's f."""

    m: int
    kappa: float  # D_xi k^2 / eps, the one combination (form) depends on (with l)
    length: float  # l = z_scale N
    f_index: np.ndarray
    power: np.ndarray  # unnormalised
    alpha: np.ndarray  # local exponent -d ln P / d ln f


def theory_curve(mod, setup: NoisySetup, m: int, f_index: np.ndarray) -> TheoryCurve:
    """(form) with the derived scales of eq. (4) at nu = |mu| (eq. 4 needs mu < 0; the paper uses it for both
    signs), D_xi from the noise intensity Var(f) dt, D_G = 0 (the paper's neglect), k = 2 pi m / (N z_scale)
    (mode m of a ring of N particles, z = z_scale n) and f_tau = f / (t_max tau_scale)."""
    sv = mod.scaled_variables(-abs(setup.mu), setup.noise_intensity)
    k = 2 * np.pi * m / (setup.N * sv["z_scale"])
    length = setup.N * sv["z_scale"]
    f_tau = f_index / (setup.t_max * sv["tau_scale"])
    power = theory_spectrum(f_tau, k, sv["D_xi"], sv["eps"], length)
    return TheoryCurve(m, sv["D_xi"] * k**2 / sv["eps"], length, f_index, power, local_exponent(f_tau, power))


def study(model: str | Path, runs: int = 400, seed: int = 0, workers: int | None = None, mus=STUDY_MUS,
          setup: NoisySetup | None = None, out: str | Path | None = None, progress: bool = False,
          n_boot: int = 1000, quick: bool | None = None, force: bool = False, scheduler: str | None = None) -> Path:
    """Run the section-4 study and write report.md, fig3.png, spectra.png and the ensembles; return the report path.

    Everything is checked before the first run (the setups, runs, workers, the record length, the
    folder: :func:`~runtime.core.outputs.check_output_folder`), and the record is written through a
    staging folder, so an interrupted study leaves the old record as it was."""
    mod = bind(load_generated(model))  # a plain parametric module at its defaults
    check_family(mod)
    name = mod.MODEL["name"]
    quick = runs < 400 if quick is None else quick  # the mode the record is filed under
    out = check_output_folder(Path(out) if out is not None else Path("validation") / name, name, quick, force)
    base = setup or NoisySetup()
    cases = [replace(base, mu=mu) for mu in mus] + [replace(base, mu=mus[0], conserve=True)]
    for setup_i in cases:
        check_ensemble(name, setup_i, runs, seed, workers)
    check_record(name, base)
    with staged_folder(out) as staging, Engine(workers=workers, scheduler=scheduler) as engine:  # one cluster, four ensembles
        _study(mod, model, runs, seed, engine, mus, base, cases, staging, progress, n_boot, quick)
    return out / "report.md"


def _study(mod, model, runs: int, seed: int, engine: Engine, mus, base: NoisySetup, cases: list[NoisySetup], out: Path,
           progress: bool, n_boot: int, quick: bool) -> None:
    """The study proper, written into ``out`` (a staging folder)."""
    name = mod.MODEL["name"]
    start = time.perf_counter()
    all_rows, all_spectra, metas, variances = [], {}, {}, {}
    # the paper's noise at each mu, and at the first mu a noise that conserves sum h_n (a cross-check)
    for setup_i in cases:
        ens = run_ensemble(model, setup_i, runs, seed=seed, progress=progress, engine=engine)
        ens.save(out / f"ensemble_mu{setup_i.mu:+.6g}{'_conserving' if setup_i.conserve else ''}.npz")
        rows, spectra = exponents(ens, n_boot=n_boot, seed=seed)
        all_rows += rows
        label = case_label(setup_i)
        all_spectra[label] = spectra
        metas[label] = ens.metadata
        variances[label] = float(np.mean(np.var(ens["rho"], axis=1)))
    f_theory = np.geomspace(1, base.n_samples // 2, 60)
    theory = {m: theory_curve(mod, replace(base, mu=mus[0]), m, f_theory) for m in SHOWN_MODES}
    figures = _figures(name, all_spectra, theory, out)
    wall = time.perf_counter() - start
    shares = {case: _power_share(sp["rho - 1/mean_h [hann]"], sp["rho [hann]"]) for case, sp in all_spectra.items()}
    report = _report(mod, all_rows, figures, metas, shares, variances, theory, runs, seed, wall)
    (out / "report.md").write_text(report, encoding="utf-8")
    (out / "exponents.json").write_text(json.dumps([_row_json(r) for r in all_rows], indent=1), encoding="utf-8")
    meta = {"model": name, "model_sha256": mod.MODEL["sha256"], "quick": quick, "runtime_version": __version__,
            "runs": runs, "seed": seed, "wall_seconds": wall, "ensembles": metas, "files": record_files(out)}
    (out / "validation.json").write_text(json.dumps(meta, indent=1), encoding="utf-8")


def validate(model: str | Path, quick: bool = False, out: str | Path | None = None, progress: bool = False,
             force: bool = False, runs: int | None = None, workers: int | None = None, scheduler: str | None = None) -> Path:
    """The family's validation entry point: the section-4 study (400 runs per case; quick: 24, a shorter bootstrap),
    on a local Dask cluster (or ``scheduler``'s).

    Parameters
    ----------
    model : module, str or Path
        A generated granular module, its path or its name.
    quick : bool
        24 runs per case and a shorter bootstrap.
    out : str or Path, optional
        The record's folder (default validation/MODEL).
    progress : bool
        Progress bars on stderr.
    runs : int, optional
        Runs per case (default 400, quick 24).
    workers, scheduler
        Local Dask worker processes, or an existing scheduler's address.
    force : bool
        Replace a folder that holds something else.

    Returns
    -------
    Path
        The report.
    """
    runs = (24 if quick else 400) if runs is None else runs
    return study(model, runs=runs, workers=workers, out=out, progress=progress, n_boot=200 if quick else 1000,
                 quick=quick, force=force, scheduler=scheduler)


def _power_share(part: Spectrum, whole: Spectrum, f_range=(10, 1000)) -> float:
    """Power of one spectrum relative to another, summed over f_range."""
    sel = (whole.f_index >= f_range[0]) & (whole.f_index <= f_range[1])
    return float(part.mean_power[sel].sum() / whole.mean_power[sel].sum())


def _row_json(r: ExponentRow) -> dict:
    return {"case": r.case, "mu": r.mu, "observable": r.observable, "estimator": r.estimator, "f_range": list(r.f_range),
            **{k: v for k, v in asdict(r.fit).items() if k != "f_range"}}


def _figures(name: str, spectra: dict[float, dict[str, Spectrum]], theory: dict[int, TheoryCurve], out: Path) -> dict[str, str]:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    files = {}
    fig, ax = plt.subplots(figsize=(6.4, 4.8))
    for case, style in zip(spectra, ("-", "--", ":", "-."), strict=False):
        spec = spectra[case]["rho [paper]"]
        ax.loglog(spec.f_index, spec.mean_power, style, lw=1, label=f"rho(t), {case}")
    spec = spectra[next(iter(spectra))]["rho [paper]"]
    f = spec.f_index
    anchor = spec.mean_power[np.searchsorted(f, 10)]
    ax.loglog(f, anchor * (f / 10.0) ** (-PAPER_ALPHA), "k-", lw=2, alpha=0.5, label="f^(-4/3) (paper)")
    ax.loglog(f, anchor * (f / 10.0) ** -2.0, "r-", lw=1, alpha=0.5, label="f^(-2)")
    curve = theory[SHOWN_MODES[0]]
    ax.loglog(curve.f_index, anchor * curve.power / np.interp(10, curve.f_index, curve.power), "g-.", lw=1.5,
              label=f"linear relaxation theory, mode m = {curve.m} (shape)")
    ax.axvspan(10, 1000, color="0.9", zorder=0)
    ax.set_xlabel("f (cycles per record of 2048 time units; the paper's f)")
    ax.set_ylabel("P(f) = <|rho~(f)|^2> (unnormalised)")
    ax.set_title(f"{name}: Fig. 3, the paper's estimator")
    ax.legend(fontsize=8)
    files["fig3"] = _save(fig, out, "fig3.png")

    fig, axes = plt.subplots(1, 2, figsize=(11, 4.5))
    case0 = next(iter(spectra))
    for key, spec in spectra[case0].items():
        if key.endswith("[hann]"):
            axes[0].loglog(spec.f_index, spec.mean_power / spec.mean_power[9], lw=1, label=key)
    for m, curve in theory.items():
        axes[0].loglog(curve.f_index, curve.power / np.interp(10, curve.f_index, curve.power), "k:", lw=1,
                       label=f"theory m = {m}" if m == SHOWN_MODES[0] else None)
    axes[0].set_xlabel("f (cycles per record)")
    axes[0].set_ylabel("P(f) / P(10)")
    axes[0].set_title(f"observables at {case0} (Hann, linear detrend)")
    axes[0].legend(fontsize=7)
    for case in spectra:
        spec = spectra[case]["rho - 1/mean_h [hann]"]
        axes[1].loglog(spec.f_index, spec.mean_power, lw=1, label=case)
    axes[1].set_xlabel("f (cycles per record)")
    axes[1].set_title("rho - 1/mean_h (ring-length walk removed)")
    axes[1].legend(fontsize=8)
    files["spectra"] = _save(fig, out, "spectra.png")
    plt.close("all")
    return files


def _save(fig, out: Path, name: str) -> str:
    path = out / name
    tmp = out / f".{name}.tmp.png"
    fig.savefig(tmp, dpi=110, bbox_inches="tight")
    tmp.replace(path)
    return name


def _report(mod, rows: list[ExponentRow], figures: dict[str, str], metas: dict, shares: dict, variances: dict,
            theory: dict[int, TheoryCurve], runs: int, seed: int, wall: float) -> str:
    name = mod.MODEL["name"]
    setup = next(iter(metas.values()))["setup"]
    w = []
    w.append(f"# Section 4 validation: `{name}` (granular family)\n")
    w.append(f"Runtime {__version__}; model sha256 `{mod.MODEL['sha256'][:16]}...`; {runs} runs per case, root seed {seed} "
             f"(run i: PCG64(SeedSequence({seed}).spawn({runs})[i])); wall time {wall:.0f} s.\n")
    w.append(f"Setup: N = {setup['N']}, T = T_c (1 - mu), T_c = {mod.T_C:.6f}, zeta = {mod.ZETA:g}, h_n = h_c = {mod.H_C:g} "
             f"and h_n' = 0 at t = 0, RK4 dt = {setup['dt']:g} until t = {setup['t_max']:g}, noise {setup['noise']} with "
             f"X = {setup['X']:.6g} (held over each step: intensity Var(f) dt = {setup['X'] ** 2 / 3 * setup['dt']:.4g}), "
             f"conserving: {setup['conserve']}, sampled at interval {setup['sample_interval']:g}, detector window "
             f"{setup['detector_width']:g}.\n")
    w.append("f is the DFT index (cycles per record of 2048 time units), the only reading of the paper's f = 10..1000 below "
             "the Nyquist frequency. alpha is fitted to the ensemble-mean periodogram averaged in logarithmic bins "
             "(10 per decade); the interval is a 95 % bootstrap over runs.\n")
    w.append(f"![Fig. 3]({figures['fig3']})\n\n![spectra]({figures['spectra']})\n")
    w.append("| case | observable | estimator | f range | alpha | 95 % interval |\n|---|---|---|---|---|---|")
    for r in rows:
        w.append(f"| {r.case} | {r.observable} | {r.estimator} | {r.f_range[0]}-{r.f_range[1]} | {r.fit.alpha:.3f} | "
                 f"[{r.fit.ci_low:.3f}, {r.fit.ci_high:.3f}] |")
    w.append("\n## The linear relaxation theory (eqs. form, h(u)) with the derived scales\n")
    w.append("(form) evaluated numerically (:mod:`runtime.granular.theory`) for density mode m with the scales of eq. (4) "
             "derived for this model (generated `scaled_variables`, nu = |mu|), the noise intensity Var(f) dt and D_G = 0; "
             "f mapped through tau = tau_scale t. Local exponent -d ln P / d ln f at the paper's f:\n")
    w.append("| m | kappa = D_xi k^2 / eps | l | alpha(f = 10) | alpha(100) | alpha(1000) |\n|---|---|---|---|---|---|")
    for m, c in theory.items():
        at = [float(np.interp(np.log(f), np.log(c.f_index), c.alpha)) for f in (10, 100, 1000)]
        w.append(f"| {m} | {c.kappa:.3g} | {c.length:.4g} | {at[0]:.3f} | {at[1]:.3f} | {at[2]:.3f} |")
    w.append("\nIn this range the theory itself gives about f^-2 (the tau -> 0 cusp S = S(0) - c1 tau of (form)); its "
             "f^(-4/3) window (finite system, kappa l << 1) lies at f_tau between (kappa/Gamma(1/3))^3 and min(1, l^-3), "
             "far below one cycle per record here. The theory describes a density mode in the frame of the waves; the "
             "simulated rho_m are in the lab frame, so only shapes are compared.\n")
    main = [r for r in rows if r.f_range == (10, 1000)]
    hits = [r for r in main if r.fit.ci_low <= PAPER_ALPHA <= r.fit.ci_high]
    paper_rows = [r for r in main if r.observable == "rho" and r.estimator == "paper"]
    w.append("\n## Verdict\n")
    for r in paper_rows:
        w.append(f"- The paper's observable and estimator, {r.case}: alpha = {r.fit.alpha:.3f} "
                 f"[{r.fit.ci_low:.3f}, {r.fit.ci_high:.3f}] over f = 10..1000 (the paper: 4/3).")
    w.append("- The density modes rho_m peak at their carrier f = m V_cm t_max / L (the lab-frame rotation of the mode, "
             "about 3.9 m here), so a single power law across f = 10..1000 does not describe them; their fits above "
             "4 times the carrier are in the table (ranges starting above 10).")
    if hits:
        w.append("- Intervals over f = 10..1000 that contain 4/3: "
                 + "; ".join(f"{r.observable} [{r.estimator}], {r.case}" for r in hits) + ".")
    else:
        w.append("- **No observable gives 4/3 over f = 10..1000**: no 95 % interval contains it.")
    for case, share in shares.items():
        if "conserving" in case:
            continue
        w.append(f"- {case}: rho - 1/mean_h carries {100 * share:.2g} % of the power of rho over f = 10..1000 "
                 "(Hann): rho(t) is the ring length's random walk (the noise acts on each h_n and does not conserve "
                 "sum h_n, so L(t) = N mean_h diffuses and the mean of 1/h_n follows it).")
    conserving = [c for c in variances if "conserving" in c]
    if conserving:
        plain = conserving[0].replace(", conserving noise", "")
        w.append(f"- With a noise that conserves sum h_n ({conserving[0]}), the variance of rho(t) within a run is "
                 f"{variances[plain] / variances[conserving[0]]:.3g} times smaller than with the paper's noise; its "
                 "exponents are in the table.")
    w.append("")
    return "\n".join(w) + "\n"
