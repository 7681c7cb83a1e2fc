"""Mutation check: apply plausible bugs one at a time to a scratch copy of the repository and see which tests catch them.

    python tests/mutants/run.py                 # every mutant (about 20-40 minutes on 2 cores)
    python tests/mutants/run.py --only D1 R7    # some of them
    python tests/mutants/run.py --list          # the mutants, without running anything

A mutant is (file, exact old text, new text), optionally with alternative sites for the same bug where the code has
moved, plus the test files that should catch it. For each one the script
restores the pristine copy, applies the mutant (a mutant whose old text no longer occurs exactly once is reported as
"stale": the code is being edited), regenerates generated/ when the mutant touches derive/ (the tests compare the
checked-in modules against fresh derivations, so a derive bug must reach the modules the runtime loads; a derive that
refuses, exit 3, leaves them as they were), and runs the chosen tests with the golden-file tests deselected (the
drift tests, which a regeneration silences). If none of those fails, the golden-file tests of the same files are run,
to tell "caught only by drift" from "not caught". A baseline run of each test selection on the pristine copy must pass
first (else its failures would mean nothing).

Output: a Markdown table on stdout (mutant, caught?, by which test, golden-free?) and JSON with --json. The scratch
copy is made from the files git knows (tracked and untracked, not ignored) of the repository this script is in.
"""

from __future__ import annotations

import argparse
import json
import os
import re
import shutil
import subprocess
import sys
import tempfile
import time
from dataclasses import asdict, dataclass, field
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]

#: Tests whose verdict rests on the checked-in generated modules (golden files), by name.
GOLDEN = ("test_checked_in_module_equals_a_fresh_derivation", "test_constants_match_the_derivation",
          "test_check_reports_no_drift_for_the_checked_in_module", "test_header_names_source_hash_and_command")
GOLDEN_K = " or ".join(GOLDEN)

PAPER_CONSTANTS = "tests/derive/traffic/test_paper_constants.py"
SYMBOLIC = "tests/derive/traffic/test_symbolic.py"
VERIFICATION = "tests/derive/traffic/test_verification.py"
TRAVELLING = "tests/runtime/traffic/test_travelling.py"
SLOW = "tests/derive/traffic/test_slow_dynamics.py"
RUNTIME = "tests/runtime/traffic/test_runtime.py"
PROFILE = "tests/runtime/traffic/test_profile.py"
GRANULAR_DERIVE = "tests/derive/granular/test_granular_derive.py"
THEORY_SIDE = "tests/derive/granular/test_theory_side.py"
NOISY = "tests/runtime/granular/test_noisy.py"
OBSERVABLES = "tests/runtime/granular/test_observables.py"
RELAXATION_THEORY = "tests/runtime/granular/test_relaxation_theory.py"
GRANULAR_VALIDATE = "tests/runtime/granular/test_granular_validate.py"
SPECTRUM = "tests/runtime/analysis/test_spectrum.py"
COVERAGE = "tests/runtime/analysis/test_coverage.py"
DECIMALS = "tests/derive/test_model_decimals.py"


@dataclass(frozen=True)
class Mutant:
    id: str
    file: str
    old: str
    new: str
    tests: tuple[str, ...]
    what: str
    #: the same bug where the code has moved or been rewritten: (file, old, new); the first site that matches is used
    alternatives: tuple[tuple[str, str, str], ...] = ()

    def sites(self) -> tuple[tuple[str, str, str], ...]:
        return ((self.file, self.old, self.new), *self.alternatives)


MUTANTS = [
    # --- derive: the symbolic side (generated/ is regenerated) ---------------------------------------------------
    Mutant("D1", "derive/core/linear.py", "    return 2 * c0**2 / D\n", "    return c0**2 / D\n",
           (PAPER_CONSTANTS, VERIFICATION, GRANULAR_DERIVE), "neutral curve a_n = 2 c0^2/D loses its factor 2"),
    Mutant("D2", "derive/core/linear.py", "k.append(sp.simplify((a * g.coeff(theta, j) - quadratic) / a))",
           "k.append(sp.simplify((a * g.coeff(theta, j) + quadratic) / a))",
           (SYMBOLIC, GRANULAR_DERIVE, THEORY_SIDE), "dispersion coefficients: sign of the quadratic term of the recursion"),
    Mutant("D3", "derive/core/linear.py", "    s = sp.simplify(-kappa3 * b**3)\n", "    s = sp.simplify(-kappa3 * b**2)\n",
           (GRANULAR_DERIVE, THEORY_SIDE), "eq. (4): time scale s = -kappa3 b^3 with b^2"),
    Mutant("D4", "derive/granular/kernels.py.in", '"D_xi": noise_intensity * z_scale / (ZETA**2 * tau_scale)',
           '"D_xi": noise_intensity * z_scale / (ZETA * tau_scale)', (GRANULAR_DERIVE, THEORY_SIDE),
           "noise variance of eq. (4): D_xi with zeta instead of zeta^2",
           (("derive/granular/kernels.py.in", '"D_xi": noise_intensity * z_scale / (zeta**2 * tau_scale)',
             '"D_xi": noise_intensity * z_scale / (zeta * tau_scale)'),)),
    Mutant("D5", "derive/granular/kernels.py.in", '"xi_factor": 1.0 / (ZETA * tau_scale)', '"xi_factor": 1.0 / tau_scale',
           (GRANULAR_DERIVE, THEORY_SIDE), "noise factor of eq. (4) without the residue 1/zeta",
           (("derive/granular/kernels.py.in", '"xi_factor": 1.0 / (zeta * tau_scale)', '"xi_factor": 1.0 / tau_scale'),)),
    Mutant("D6", "derive/traffic/critical.py", 'RULE = CriticalRule("U*V", "(UV)\'\'", lambda f: f["U"] * f["V"], _judge, _near)',
           'RULE = CriticalRule("U*V", "(UV)\'\'", lambda f: f["U"], _judge, _near)', (PAPER_CONSTANTS,),
           "critical-point rule U'' = 0 instead of (UV)'' = 0"),
    Mutant("D7", "derive/traffic/kink.py", '"rho23": 3 * sp.sqrt(6) * U_[1] * V_[1]', '"rho23": 3 * sp.sqrt(3) * U_[1] * V_[1]',
           (PAPER_CONSTANTS, VERIFICATION), "rho23: sqrt 6 -> sqrt 3"),
    Mutant("D8", "derive/traffic/kink.py", "    return (w_p + w_m) / (w_p / g_plus + w_m / g_minus)\n",
           "    return (w_p * g_plus + w_m * g_minus) / (w_p + w_m)\n", (PAPER_CONSTANTS, SYMBOLIC, TRAVELLING),
           "gamma*: weighted arithmetic instead of harmonic mean"),
    Mutant("D9", "derive/traffic/kink.py", "    return (2 * th**2 - 1) / (2 * th)\n", "    return (2 * th**2 + 1) / (2 * th)\n",
           (PAPER_CONSTANTS, SYMBOLIC), "eq. (asymmetry): sign of the constant"),
    Mutant("D10", "derive/traffic/kink.py", '"amplitude_squared_over_gamma": 6 * c0 / abs3,',
           '"amplitude_squared_over_gamma": 3 * c0 / abs3,', (PAPER_CONSTANTS, TRAVELLING), "amplitude A^2 = 6 c0 gamma/|(UV)'''| with 3"),
    Mutant("D11", "derive/traffic/slow.py", 'out = {"RELAX_C": 2 * c0 * alpha * mpmath.sqrt(gs),',
           'out = {"RELAX_C": c0 * alpha * mpmath.sqrt(gs),', (SLOW, VERIFICATION), "relaxation rate prefactor loses its 2"),
    Mutant("D12", "derive/traffic/slow.py", '"RELAX_WIDTH": 2 * (tp - tm) / mpmath.sqrt(6 * gs)}',
           '"RELAX_WIDTH": (tp - tm) / mpmath.sqrt(6 * gs)}', (SLOW, VERIFICATION), "kink extent W loses its 2"),
    Mutant("D13", "derive/traffic/kink.py", "    return (w_p + w_m) / e\n", "    return 4 * beta * (w_p + w_m)\n",
           (VERIFICATION, SLOW), "ALPHA = (w+ + w-)/eta replaced by the paper-only 4 beta (w+ + w-)"),
    Mutant("D14", "derive/model.py", '    return sp.Rational(typed.replace("_", ""))\n',
           '    return sp.Rational(float(typed.replace("_", "")))\n', (DECIMALS,),
           "decimal conversion: the double's binary value instead of the digits typed"),
    Mutant("D15", "derive/granular/shared_tanh.py", "    return (a + b) / (1 + a * b)\n", "    return (a + b) / (1 - a * b)\n",
           (GRANULAR_DERIVE,), "shared-tanh kernel: tan addition formula instead of tanh"),
    Mutant("D16", "derive/granular/derivation.py", '"T_C": c0**2 / phi2,', '"T_C": 2 * c0**2 / phi2,',
           (GRANULAR_DERIVE, THEORY_SIDE), "granular critical temperature with the traffic factor 2",
           (("derive/granular/derivation.py", '("T_C", U_[1] ** 2 / P_[2])', '("T_C", 2 * U_[1] ** 2 / P_[2])'),)),
    Mutant("D17", "derive/traffic/kink.py", '"beta": 3 * hirota_derivative(1) / (2 * sp.sqrt(c0 * abs3)),',
           '"beta": 3 * hirota_derivative(1) / (2 * sp.sqrt(abs3)),', (PAPER_CONSTANTS, SYMBOLIC, VERIFICATION),
           "beta without c0 under the root"),
    # --- runtime: spectra --------------------------------------------------------------------------------------------
    Mutant("R1", "runtime/analysis/spectrum.py", "stats.t.ppf(0.5 + confidence / 2, n - 1)", "stats.t.ppf(confidence, n - 1)",
           (COVERAGE, SPECTRUM), "bootstrap quantile: a 90 % interval reported as 95 %"),
    Mutant("R2", "runtime/analysis/spectrum.py", "        positive[:, -1] *= 0.5\n        negative[:, -1] *= 0.5\n",
           "        positive[:, -1] *= 1.0\n        negative[:, -1] *= 1.0\n",
           (SPECTRUM,), "complex fold counts the Nyquist bin twice"),
    Mutant("R3", "runtime/analysis/spectrum.py", "centres = np.exp(np.log(f_index) @ onehot / counts)",
           "centres = f_index @ onehot / counts", (SPECTRUM, COVERAGE), "log bins placed at the arithmetic mean frequency"),
    Mutant("R4", "runtime/analysis/spectrum.py", "        power = p[:, 1:]\n", "        power = 2 * p[:, 1:]\n",
           (SPECTRUM,), "one-sided density doubled again"),
    Mutant("R5", "runtime/analysis/spectrum.py", 'dt: float = 1.0, window: str | tuple = "hann",',
           'dt: float = 1.0, window: str | tuple = "boxcar",',
           (SPECTRUM,), "default window boxcar instead of Hann"),
    Mutant("R6", "runtime/analysis/spectrum.py", "n_bins = max(1, int(np.ceil(bins_per_decade * np.log10(hi / lo) - 1e-9)))",
           "n_bins = max(1, int(np.ceil(bins_per_decade * np.log(hi / lo) - 1e-9)))", (SPECTRUM,),
           "bins per e-fold instead of per decade"),
    # --- runtime: granular theory and study ---------------------------------------------------------------------------
    Mutant("R7", "runtime/granular/validate.py", 'f_tau = f_index / (setup.t_max * sv["tau_scale"])',
           'f_tau = f_index * sv["tau_scale"] / setup.t_max', (THEORY_SIDE,), "theory curve: f s / T instead of f / (T s)"),
    Mutant("R8", "runtime/granular/validate.py", 'k = 2 * np.pi * m / (setup.N * sv["z_scale"])', "k = 2 * np.pi * m / setup.N",
           (THEORY_SIDE,), "theory curve: k without z_scale"),
    Mutant("R9", "runtime/granular/validate.py", "FIT_RANGES = ((10, 1000), (10, 100), (100, 1000))",
           "FIT_RANGES = ((10, 100), (10, 100), (100, 1000))", (GRANULAR_VALIDATE,), "fit range 10..100 as the main one"),
    Mutant("R10", "runtime/granular/theory.py", "    return kappa / 2.0, kappa / np.pi\n", "    return kappa / 2.0, kappa / (2 * np.pi)\n",
           (RELAXATION_THEORY,), "(form): coefficient of tau^(1/3) h(u) halved"),
    Mutant("R11", "runtime/granular/theory.py", "    return float(np.pi / special.gamma(1.0 / 3.0))\n",
           "    return float(np.pi / special.gamma(2.0 / 3.0))\n", (RELAXATION_THEORY,), "h(0) with Gamma(2/3)"),
    # --- runtime: the noisy stepper and its setup -----------------------------------------------------------------
    Mutant("R12", "runtime/granular/run.py", "        return self.X**2 / 3 * self.dt\n", "        return self.X**2 / 3\n",
           (NOISY, THEORY_SIDE), "noise intensity without dt"),
    Mutant("R13", "runtime/granular/stepper.py.in", "    rho[sample] = inv / n\n", "    rho[sample] = n / total\n",
           (OBSERVABLES, NOISY), "rho(t) = 1/mean_h instead of mean(1/h_n)"),
    Mutant("R14", "runtime/granular/stepper.py.in", "        sd = amplitude / math.sqrt(3.0)\n", "        sd = amplitude\n",
           (NOISY,), "Gaussian noise variance X^2 instead of X^2/3"),
    Mutant("R15", "runtime/granular/stepper.py.in", "        total /= n\n", "", (NOISY,),
           "conserving noise subtracts the sum instead of the mean"),
    Mutant("R16", "runtime/core/rk4.py.in", "x_new = x[i] + sixth * (v[i] + 2.0 * (v2 + v3) + v4)",
           "x_new = x[i] + sixth * (v[i] + 2.0 * v2 + v3 + v4)", (NOISY,),
           "RK4 weights of the position update (the shared skeleton; the granular tests)"),
    Mutant("R17", "runtime/granular/stepper.py.in", "T * (f[ahead] + f[behind] - 2.0 * f[i])", "T * (f[ahead] + f[behind] - f[i])",
           (NOISY,), "collision force: the factor 2 of the discrete Laplacian"),
    Mutant("R18", "runtime/granular/stepper.py.in", "    mean_h[sample] = total / n\n", "    mean_h[sample] = total / (n - 1)\n",
           (OBSERVABLES, NOISY), "mean headway over n - 1"),
    # --- runtime: traffic -------------------------------------------------------------------------------------------
    Mutant("R19", "runtime/core/rk4.py.in", "    v4 = v[i] + dt * k3[i]\n    k4 = slope", "    v4 = v[i] + half * k3[i]\n    k4 = slope",
           (RUNTIME, PROFILE), "RK4: the fourth stage at half a step (the shared skeleton; the traffic tests)"),
    Mutant("R20", "runtime/traffic/stepper.py.in", "    return coef[0] * (g[ahead] - g[i] - tv)\n",
           "    return coef[0] * (g[ahead] - g[i] - 0.5 * tv)\n",
           (RUNTIME, PROFILE), "drag term of eq. (rOV2) halved in the slope"),
    Mutant("R21", "runtime/traffic/travelling.py", "    return max(1, math.ceil(6.0 / width))\n",
           "    return max(1, math.ceil(1.0 / width))\n",
           (TRAVELLING, PROFILE), "travelling wave under-resolved (1 point per kink width)"),
    Mutant("R22", "runtime/traffic/travelling.py", "basis = np.stack([np.ones_like(eps), eps**2, eps**4], axis=1)",
           "basis = np.stack([np.ones_like(eps), eps, eps**2], axis=1)", (TRAVELLING,), "extrapolation in eps instead of eps^2"),
    Mutant("R23", "runtime/traffic/initial.py", "18.7 / n_cars * (np.tanh(n - n_cars / 4)", "17.8 / n_cars * (np.tanh(n - n_cars / 4)",
           (RUNTIME,), "the paper's initial amplitude 18.7 mistyped"),
    Mutant("R24", "runtime/traffic/steady.py", "        scale = self.wave.eps * self.wave.amplitude\n",
           "        scale = self.wave.amplitude\n", (PROFILE, RUNTIME), "co-moving distance not relative to eps A"),
]


@dataclass
class Outcome:
    id: str
    file: str
    what: str
    status: str  # caught / caught only by golden tests / not caught / stale / baseline fails
    by: list[str] = field(default_factory=list)
    golden_free: bool | None = None
    derive: str = ""  # derive's exit status when it was rerun
    seconds: float = 0.0


def _copy_tree(dest: Path) -> list[str]:
    files = subprocess.run(["git", "ls-files", "-co", "--exclude-standard", "-z"], cwd=ROOT, capture_output=True,
                           check=True).stdout.decode().split("\0")
    files = [f for f in files if f and (ROOT / f).is_file()]
    for f in files:
        (dest / f).parent.mkdir(parents=True, exist_ok=True)
        shutil.copy2(ROOT / f, dest / f)
    return files


def _env(scratch: Path) -> dict:
    env = dict(os.environ)
    env.update({"PYTHONPATH": str(scratch), "DERIVE_CACHE": str(scratch / ".derive-cache"), "OPENBLAS_NUM_THREADS": "1",
                "OMP_NUM_THREADS": "1", "MKL_NUM_THREADS": "1", "HN_RUNTIME_CACHE": str(scratch / ".runtime-cache"),
                "COLUMNS": "1000"})  # pytest's summary lines are cut at the terminal width
    return env


def _pytest(scratch: Path, tests: tuple[str, ...], keyword: str | None, timeout: float, stop: bool = True
            ) -> tuple[int, list[str]]:
    """Run pytest on the scratch copy; (exit status, ids of the failed or erroring tests)."""
    cmd = [sys.executable, "-m", "pytest", "-q", "-rfE", "-p", "no:cacheprovider", *(["-x"] if stop else []),
           *(["-k", keyword] if keyword else []), *tests]
    try:
        out = subprocess.run(cmd, cwd=scratch, env=_env(scratch), capture_output=True, text=True, timeout=timeout)
    except subprocess.TimeoutExpired:
        return -1, ["(timeout)"]
    # ERROR: the test's setup raised (a fixture's derivation refused by its own checks, an import); FAILED: an assertion
    failed = [f"{m.group(2)}" + (f" (setup error: {(m.group(3) or '')[:100]})" if m.group(1) == "ERROR" else "")
              for m in re.finditer(r"^(FAILED|ERROR) (.+?)(?: - (.*))?$", out.stdout, re.MULTILINE)]
    if out.returncode not in (0, 1, 5) and not failed:  # a collection error, an internal error
        failed = [f"(pytest exit {out.returncode}: {out.stdout.strip().splitlines()[-1][:120] if out.stdout.strip() else ''})"]
    return out.returncode, failed


def _restore(scratch: Path, touched: set[str]) -> None:
    """The pristine mutated file and generated/ (a derive mutant rewrites it)."""
    for f in touched:
        shutil.copy2(ROOT / f, scratch / f)
    for src in (ROOT / "generated").iterdir():
        if src.is_file():
            shutil.copy2(src, scratch / "generated" / src.name)


def run_mutant(m: Mutant, scratch: Path, baseline: dict, timeout: float) -> Outcome:
    start = time.perf_counter()
    out = Outcome(m.id, m.file, m.what, "")
    texts = {f: (scratch / f).read_text(encoding="utf-8") if (scratch / f).exists() else "" for f, _, _ in m.sites()}
    match = [site for site in m.sites() if texts[site[0]].count(site[1]) == 1]
    if not match:
        out.status = f"stale (old text found {[texts[f].count(old) for f, old, _ in m.sites()]} times)"
        return out
    file, old, new = match[0]
    path, text = scratch / file, texts[file]
    out.file = file
    broken = sorted(t for t in m.tests if t in baseline)
    if broken:
        out.status = f"baseline fails ({', '.join(baseline[t] for t in broken)})"
        return out
    path.write_text(text.replace(old, new), encoding="utf-8")
    if file.startswith("derive/"):
        models = sorted(str(p.relative_to(scratch)) for p in (scratch / "models").glob("*.py"))
        try:
            derive = subprocess.run([sys.executable, "-m", "derive", *models], cwd=scratch, env=_env(scratch),
                                    capture_output=True, text=True, timeout=timeout)
            said = [ln for ln in derive.stderr.splitlines() if ln.strip()]
            out.derive = f"exit {derive.returncode}" + (f": {said[-1].strip()[:160]}" if derive.returncode and said else "")
        except subprocess.TimeoutExpired:
            out.derive = "timeout"
    code, failed = _pytest(scratch, m.tests, f"not ({GOLDEN_K})", timeout)
    if code != 0:
        out.status, out.by, out.golden_free = "caught", failed or [f"(pytest exit {code})"], True
    else:
        code, failed = _pytest(scratch, m.tests, GOLDEN_K, timeout)
        if code not in (0, 5):  # 5: no golden test in these files
            out.status, out.by, out.golden_free = "caught only by golden tests", failed, False
        else:
            out.status = "NOT caught"
    out.seconds = time.perf_counter() - start
    return out


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--only", nargs="+", help="mutant ids to run")
    parser.add_argument("--scratch", type=Path, help="scratch directory (default: a new temporary one, removed after)")
    parser.add_argument("--no-baseline", action="store_true", help="skip the pristine runs of the test selections")
    parser.add_argument("--json", type=Path, help="write the outcomes as JSON here")
    parser.add_argument("--timeout", type=float, default=1800.0, help="seconds per pytest or derive run")
    parser.add_argument("--list", action="store_true", help="list the mutants and exit")
    args = parser.parse_args(argv)
    chosen = [m for m in MUTANTS if not args.only or m.id in args.only]
    if args.list:
        for m in chosen:
            print(f"{m.id:4} {m.file}: {m.what}  [{', '.join(m.tests)}]")
        return 0
    scratch = args.scratch or Path(tempfile.mkdtemp(prefix="hn-mutants-"))
    scratch.mkdir(parents=True, exist_ok=True)
    _copy_tree(scratch)
    print(f"scratch copy of {ROOT} in {scratch}", file=sys.stderr)
    baseline: dict = {}  # test file -> the failing test ids of the pristine copy
    if not args.no_baseline:
        files = tuple(dict.fromkeys(t for m in chosen for t in m.tests))
        t0 = time.perf_counter()
        code, failed = _pytest(scratch, files, None, args.timeout, stop=False)
        for test in failed:
            baseline.setdefault(test.split("::")[0].split(" ")[0], test)
        print(f"baseline ({len(files)} test files, pristine copy): exit {code}, {time.perf_counter() - t0:.0f} s"
              + (f"; failing: {failed}" if failed else ""), file=sys.stderr)
    outcomes = []
    for m in chosen:
        touched = {f for f, _, _ in m.sites() if (ROOT / f).exists()}
        _restore(scratch, touched)
        outcome = run_mutant(m, scratch, baseline, args.timeout)
        print(f"{m.id}: {outcome.status} {outcome.by[:1]} ({outcome.seconds:.0f} s)", file=sys.stderr)
        outcomes.append(outcome)
        _restore(scratch, touched)
    print("| mutant | file | bug | caught? | by | golden-free? | derive |\n|---|---|---|---|---|---|---|")
    for o in outcomes:
        golden = {True: "yes", False: "no", None: ""}[o.golden_free]
        print(f"| {o.id} | {o.file} | {o.what} | {o.status} | {', '.join(o.by[:2])} | {golden} | {o.derive} |")
    caught = sum(o.golden_free is True for o in outcomes)
    print(f"\n{caught} of {len(outcomes)} mutants caught by a golden-free test.")
    if args.json:
        args.json.write_text(json.dumps([asdict(o) for o in outcomes], indent=1), encoding="utf-8")
    if args.scratch is None:
        shutil.rmtree(scratch, ignore_errors=True)
    return 0 if caught == len(outcomes) else 1


if __name__ == "__main__":
    sys.exit(main())
