"""The compiled loops beside hand-written C and scipy, measured in the same run (not a test).

Run `python benchmarks/bench_vs_c.py` (about 3 minutes; `--quick` for about one). It builds the C
reference loops (README of --c-source: the generalized OV ring of eq. rOV2 and the noisy granular
ring of eq. 1d_powder, classical RK4, dt = 1/16) in a temporary folder with `make`, and reports
ns per car per RK4 step of

* traffic (eq. rOV2, gov_paper, eps = 1/16): runtime's compiled stepper (``advance_steps`` of
  runtime.traffic.stepper, the loop simulate calls) and ``sim_gov``, at N = 256, 4096, 65536,
  - short: the first --t-short time units from the paper's profile (section 3.3), the same input
    for both codes;
  - long: --t-long time units from a relaxed state, the free phase fully relaxed. Each code relaxes
    its own: the paper's profile run for --t-relax (2000) at N = 256 and at N = 4096; above 4096 the
    relaxed 4096-car ring with its two plateaus widened (copies of a block of plateau cars inserted:
    at 65536 cars 97% sit in a relaxed plateau, as after a run long enough for every car to have
    passed a kink, ~N/2.5 time units), cheap to make and saved once in --cache. "C, our state" is sim_gov from our relaxed state (the
    same input as ours), which shows how the C loop fares on the same numbers;
  - solve_ivp (RK45, rtol 1e-8, atol 1e-10, the right-hand side in numpy) from the same state,
    in ns per car per 1/16 time unit of simulated time (one RK4 step's worth; one measurement);
* granular with noise (eq. 1d_powder, granular_paper, the paper's section-4 setup): run_noisy and
  ``sim_granular`` (its own xoshiro noise, and rho only as observable; ours draws PCG64 and samples
  rho, mean h, six density modes and the detector every unit time): the paper's full run (t = 2048)
  at N = 256, and runs of as many particle-steps (--granular-steps) at the other N.

Every measurement is repeated --repeats times, interleaved (a round runs every case once), and the
medians are shown; ratios are ours / C, with C measured in the same run (for long runs against
the C loop on its own relaxed state). "subnormal v" is the share of velocities below the smallest
normal double in the state a long run starts from (ours / C's own).
"""

from __future__ import annotations

import argparse
import hashlib
import os
import re
import shutil
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np
from scipy.integrate import solve_ivp

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from bench_simulate import numpy_rhs  # noqa: E402  (the same numpy right-hand side; benchmarks/ is on sys.path)

from runtime.core.loader import load_generated  # noqa: E402
from runtime.granular.run import NoisySetup, run_noisy  # noqa: E402
from runtime.traffic.initial import paper_profile  # noqa: E402
from runtime.traffic.stepper import new_workspace, stepper_for  # noqa: E402

TRAFFIC = ROOT / "generated" / "gov_paper.py"
GRANULAR = ROOT / "generated" / "granular_paper.py"
DT = 1.0 / 16.0
STEPS_PER_SAMPLE = 16
BLOCK = 64  # cars per inserted plateau block when a relaxed ring is widened
TINY = np.finfo(float).tiny
CLOCK = time.thread_time  # --clock wall: time.perf_counter


def _default_cache() -> Path:
    base = os.environ.get("XDG_CACHE_HOME") or str(Path.home() / ".cache")
    return Path(base) / "hn-runtime" / "bench"


# ----------------------------------------------------------------------------------------------- C reference


# sim_gov and sim_granular time their loops with clock_gettime(CLOCK_MONOTONIC); for --clock cpu they are
# built with that call renamed to this one, which reads the thread's CPU time instead (the sources unchanged)
THREAD_CLOCK_SHIM = """#include <sys/syscall.h>
#include <time.h>
#include <unistd.h>
int hn_thread_clock(clockid_t id, struct timespec *ts) {
    (void)id;
    return (int)syscall(SYS_clock_gettime, CLOCK_THREAD_CPUTIME_ID, ts);
}
"""


def build_reference(source: Path, folder: Path, cpu_clock: bool) -> Path | None:
    """Copy the C reference sources to folder and `make` them; None (with the reason printed) if impossible.

    With cpu_clock, their loop timers read the thread's CPU time (see THREAD_CLOCK_SHIM)."""
    if not (source / "Makefile").is_file():
        print(f"C reference: skipped, no Makefile in {source} (give --c-source)")
        return None
    cc = os.environ.get("CC", "gcc")
    missing = [tool for tool in ("make", cc) if shutil.which(tool) is None]
    if missing:
        print(f"C reference: skipped, no {' and no '.join(missing)} on PATH")
        return None
    for item in source.iterdir():
        if item.is_file():
            shutil.copy(item, folder / item.name)
    command = ["make", "-C", str(folder), "sim_gov", "sim_granular"]
    if cpu_clock:
        (folder / "hn_thread_clock.c").write_text(THREAD_CLOCK_SHIM)
        command += [f"CC={cc} -Dclock_gettime=hn_thread_clock", "LDLIBS=hn_thread_clock.c -lmvec -lm"]
    run = subprocess.run(command, capture_output=True, text=True)
    if run.returncode != 0:
        print(f"C reference: skipped, make failed:\n{run.stderr.strip()[-2000:]}")
        return None
    return folder


def _source_digest(folder: Path, name: str) -> str:
    return hashlib.sha256((folder / name).read_bytes()).hexdigest()[:12]


def write_c_state(path: Path, r: np.ndarray, v: np.ndarray) -> Path:
    """The checkpoint format sim_gov's load= reads: int32 N, float64 t (0 here), r[N], v[N]."""
    with open(path, "wb") as fh:
        fh.write(np.array([r.size], dtype=np.int32).tobytes() + np.array([0.0]).tobytes())
        fh.write(np.ascontiguousarray(r, dtype=float).tobytes() + np.ascontiguousarray(v, dtype=float).tobytes())
    return path


def read_c_state(path: Path) -> tuple[np.ndarray, np.ndarray]:
    data = path.read_bytes()
    n = int(np.frombuffer(data[:4], dtype=np.int32)[0])
    values = np.frombuffer(data[12:], dtype=float)
    return values[:n].copy(), values[n:2 * n].copy()


def _c_field(text: str, key: str) -> float:
    return float(re.findall(rf"\b{key}=([-+0-9.eE]+)", text)[-1])


def c_traffic(c_dir: Path, state_file: Path, n: int, eps: float, t: float, reps: int) -> float:
    """ns per car-step of sim_gov from a state file, over reps runs of t time units (its own loop timer)."""
    wall = 0.0
    for _ in range(reps):
        out = subprocess.run([str(c_dir / "sim_gov"), f"eps={eps!r}", f"N={n}", f"tmax={t!r}", f"W={t!r}", "tol=0",
                              f"load={state_file}"], capture_output=True, text=True, check=True).stdout
        wall += _c_field(out, "wall")
    return wall / (reps * n * round(t / DT)) * 1e9


def c_granular(c_dir: Path, n: int, t: float, reps: int, seed: int) -> float:
    """ns per particle-step of sim_granular over reps runs of t time units (sampled every unit)."""
    out = subprocess.run([str(c_dir / "sim_granular"), f"N={n}", f"nsamp={round(t)}", "sample=1", f"nruns={reps}",
                          f"seed={seed}"], capture_output=True, text=True, check=True).stdout
    return _c_field(out, "wall") / (reps * n * round(t / DT)) * 1e9


# ----------------------------------------------------------------------------------------------- traffic, ours


@dataclass(frozen=True)
class Traffic:
    """The traffic problem of the benchmark: the paper's model at eps, a = a_c (1 - eps^2), h = h_c."""

    stepper: object  # runtime.traffic.stepper.Stepper
    a: float
    h: float
    eps: float
    tag: str  # names the compiled stepper (its module name hashes the generated module and the template)

    def steps(self, r: np.ndarray, v: np.ndarray, steps: int, work: np.ndarray, h_max: np.ndarray,
              h_min: np.ndarray) -> int:
        """Advance (r, v) by steps RK4 steps in one compiled call (as simulate does, chunk by chunk); the status."""
        return self.stepper.advance_steps(r, v, self.a, self.h, DT, steps, 0, STEPS_PER_SAMPLE, work, h_max, h_min)[0]


def traffic_problem(eps: float) -> Traffic:
    stepper = stepper_for(load_generated(TRAFFIC))
    mod = stepper.model
    return Traffic(stepper, mod.A_C * (1.0 - eps * eps), mod.H_C, eps, stepper.compiled.__name__)


def ours_traffic(p: Traffic, r0: np.ndarray, v0: np.ndarray, t: float, reps: int) -> tuple[float, np.ndarray, np.ndarray]:
    """ns per car-step of the compiled stepper over reps runs of t time units from (r0, v0); the last final state."""
    n, steps = r0.size, round(t / DT)
    work = new_workspace(n)
    h_max, h_min = np.empty(steps // STEPS_PER_SAMPLE), np.empty(steps // STEPS_PER_SAMPLE)
    wall = 0.0
    for _ in range(reps):
        r, v = r0.copy(), v0.copy()
        start = CLOCK()
        status = p.steps(r, v, steps, work, h_max, h_min)
        wall += CLOCK() - start
        if status != 0:
            raise RuntimeError(f"the benchmark run failed with status {status}")
    return wall / (reps * n * steps) * 1e9, r, v


def ivp_traffic(p: Traffic, r0: np.ndarray, v0: np.ndarray, t: float) -> float:
    """ns per car per 1/16 time unit of simulated time of solve_ivp RK45 (rtol 1e-8, atol 1e-10) over t."""
    n = r0.size
    start = CLOCK()
    solve_ivp(numpy_rhs(p.a, p.h), (0.0, t), np.concatenate([r0, v0]), method="RK45", rtol=1e-8, atol=1e-10)
    return (CLOCK() - start) / (n * t / DT) * 1e9


# ----------------------------------------------------------------------------------------------- relaxed states


def widen(r: np.ndarray, v: np.ndarray, n: int, block: int = BLOCK) -> tuple[np.ndarray, np.ndarray]:
    """A relaxed ring widened to n cars: copies of a block of cars from the middle of each of its two
    plateaus (the longest runs of r > 0 and of r < 0 with neighbouring headways within 1e-12) inserted
    there, half of the new cars in each; then the mean of r removed (a common shift, which keeps equal
    values equal). The kinks are unchanged and every inserted car sits in a relaxed plateau."""
    extra = n - r.size
    if extra % (2 * block):
        raise ValueError(f"cannot widen {r.size} cars to {n} with blocks of {block} in two plateaus")
    shift = int(np.argmax(np.abs(np.diff(r, append=r[0]))))  # start the ring just after a kink
    r, v = np.roll(r, -shift - 1), np.roll(v, -shift - 1)
    flat = np.abs(np.diff(r, append=r[0])) < 1e-12
    pieces_r, pieces_v, last = [], [], 0
    for sign in (1.0, -1.0):
        mask = flat & (np.sign(r) == sign)
        starts, lengths = _runs(mask)
        k = int(np.argmax(lengths))
        if lengths[k] < block + 2:
            raise ValueError("the state has no plateau longer than one block: is it relaxed?")
        mid = starts[k] + lengths[k] // 2 - block // 2
        pieces_r.append((mid, np.tile(r[mid:mid + block], extra // (2 * block))))
        pieces_v.append((mid, np.tile(v[mid:mid + block], extra // (2 * block))))
    out_r, out_v = [], []
    for (at, rr), (_, vv) in sorted(zip(pieces_r, pieces_v, strict=True), key=lambda item: item[0][0]):
        out_r += [r[last:at], rr]
        out_v += [v[last:at], vv]
        last = at
    out_r.append(r[last:])
    out_v.append(v[last:])
    wide_r, wide_v = np.concatenate(out_r), np.concatenate(out_v)
    return wide_r - np.mean(wide_r), wide_v


def _runs(mask: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Starts and lengths of the runs of True in mask (not wrapping)."""
    padded = np.concatenate([[False], mask, [False]]).astype(np.int8)
    edges = np.flatnonzero(np.diff(padded))
    return edges[::2], edges[1::2] - edges[::2]


def relaxed_ours(p: Traffic, n: int, t_relax: float, relax_n: int, cache: Path) -> tuple[np.ndarray, np.ndarray]:
    """Our relaxed state at n cars (saved once per stepper build in cache)."""
    base = min(n, relax_n)
    path = cache / f"ours_{p.tag}_eps{p.eps!r}_N{base}_t{t_relax!r}.npz"
    if not path.exists():
        print(f"  relaxing our {base}-car ring for t = {t_relax:g} (once, saved in {cache}) ...", flush=True)
        _, r, v = ours_traffic(p, paper_profile(base), np.zeros(base), t_relax, 1)
        _save(path, r, v)
    with np.load(path) as data:
        r, v = data["r"], data["v"]
    return (r, v) if n == base else widen(r, v, n)


def relaxed_c(c_dir: Path, n: int, eps: float, t_relax: float, relax_n: int, cache: Path) -> tuple[np.ndarray, np.ndarray]:
    """sim_gov's own relaxed state at n cars, from the paper's profile (saved once per source version in cache)."""
    base = min(n, relax_n)
    path = cache / f"c_{_source_digest(c_dir, 'sim_gov.c')}_eps{eps!r}_N{base}_t{t_relax!r}.npz"
    if not path.exists():
        print(f"  relaxing sim_gov's {base}-car ring for t = {t_relax:g} (once, saved in {cache}) ...", flush=True)
        out = c_dir / f"relax_{base}.bin"
        subprocess.run([str(c_dir / "sim_gov"), f"eps={eps!r}", f"N={base}", f"tmax={t_relax!r}", f"W={t_relax!r}",
                        "tol=0", f"save={out}"], capture_output=True, check=True)
        _save(path, *read_c_state(out))
    with np.load(path) as data:
        r, v = data["r"], data["v"]
    return (r, v) if n == base else widen(r, v, n)


def _save(path: Path, r: np.ndarray, v: np.ndarray) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, suffix=".npz")
    os.close(fd)
    np.savez(tmp, r=r, v=v)
    os.replace(tmp, path)


def subnormal_share(v: np.ndarray) -> float:
    return float(np.mean((v != 0) & (np.abs(v) < TINY)))


# ----------------------------------------------------------------------------------------------- the run


def _reps(budget: int, n: int, t: float) -> int:
    return max(1, round(budget / (n * t / DT)))


def traffic_cases(args, p: Traffic, c_dir: Path | None, folder: Path) -> list[dict]:
    """The cases of the traffic table: for each N and length, a dict of timed callables and fixed columns."""
    cases = []
    for n in args.sizes:
        r0, v0 = paper_profile(n), np.zeros(n)
        reps = _reps(args.budget, n, args.t_short)
        case = {"N": n, "run": "short", "timers": {}, "sub": "-"}
        case["timers"]["ours"] = lambda r0=r0, v0=v0, reps=reps: ours_traffic(p, r0, v0, args.t_short, reps)[0]
        if c_dir:
            f = write_c_state(folder / f"paper_{n}.bin", r0, v0)
            case["timers"]["C"] = lambda f=f, n=n, reps=reps: c_traffic(c_dir, f, n, args.eps, args.t_short, reps)
        case["ivp"] = (r0, v0)
        cases.append(case)

        r1, v1 = relaxed_ours(p, n, args.t_relax, args.relax_n, args.cache)
        reps = _reps(args.budget, n, args.t_long)
        case = {"N": n, "run": "long", "timers": {}, "sub": f"{subnormal_share(v1):.0%}"}
        case["timers"]["ours"] = lambda r1=r1, v1=v1, reps=reps: ours_traffic(p, r1, v1, args.t_long, reps)[0]
        if c_dir:
            rc, vc = relaxed_c(c_dir, n, args.eps, args.t_relax, args.relax_n, args.cache)
            case["sub"] += f" / {subnormal_share(vc):.0%}"
            own = write_c_state(folder / f"c_relaxed_{n}.bin", rc, vc)
            same = write_c_state(folder / f"our_relaxed_{n}.bin", r1, v1)
            case["timers"]["C"] = lambda f=own, n=n, reps=reps: c_traffic(c_dir, f, n, args.eps, args.t_long, reps)
            case["timers"]["C, our state"] = lambda f=same, n=n, reps=reps: c_traffic(c_dir, f, n, args.eps, args.t_long,
                                                                                       reps)
        case["ivp"] = (r1, v1)
        cases.append(case)
    return cases


def granular_cases(args, c_dir: Path | None) -> list[dict]:
    """One noisy run of --granular-steps particle-steps at each N: the paper's full run (t = 2048) at N = 256.

    With noise every velocity stays of the order of the noise, so a noisy run has no relaxed state:
    its cost per step does not depend on how long it has run."""
    base = NoisySetup()
    run_noisy(str(GRANULAR), replace(base, t_max=8.0), 0)  # compile or load outside the timings
    cases = []
    for n in args.sizes:
        t = max(base.sample_interval, float(2 ** round(np.log2(args.granular_steps / (n / DT)))))
        setup = replace(base, N=n, t_max=t)
        reps = _reps(args.budget, n, t)
        steps = setup.n_samples * setup.steps_per_sample

        def ours(setup=setup, reps=reps, steps=steps):
            start = CLOCK()
            for seed in range(reps):
                run_noisy(str(GRANULAR), setup, seed)
            return (CLOCK() - start) / (reps * setup.N * steps) * 1e9

        case = {"N": n, "run": f"t = {t:g}", "timers": {"ours": ours}}
        if c_dir:
            case["timers"]["C"] = lambda n=n, t=t, reps=reps: c_granular(c_dir, n, t, reps, 99)
        cases.append(case)
    return cases


def measure(cases: list[dict], repeats: int) -> None:
    """Run every timer of every case once per round, repeats rounds; store the medians in case['median']."""
    samples = {(i, name): [] for i, case in enumerate(cases) for name in case["timers"]}
    for round_ in range(repeats):
        print(f"  round {round_ + 1}/{repeats}", flush=True)
        for i, case in enumerate(cases):
            for name, timer in case["timers"].items():
                samples[i, name].append(timer())
    for i, case in enumerate(cases):
        case["median"] = {name: float(np.median(samples[i, name])) for name in case["timers"]}
        case["spread"] = {name: (min(samples[i, name]), max(samples[i, name])) for name in case["timers"]}


def _cell(case: dict, name: str) -> str:
    if name not in case["median"]:
        return "-"
    lo, hi = case["spread"][name]
    return f"{case['median'][name]:.2f} ({lo:.1f}-{hi:.1f})"


def print_traffic(cases: list[dict]) -> None:
    print("\ntraffic, eq. (rOV2), gov_paper at eps = 1/16: ns per car per RK4 step, median (min-max)")
    print("| N | run | subnormal v (ours / C) | ours | C | ours / C | C, our state | solve_ivp RK45 |")
    print("|---|---|---|---|---|---|---|---|")
    for c in cases:
        m = c["median"]
        ratio = f"{m['ours'] / m['C']:.2f}" if "C" in m else "-"
        ivp = f"{c['ivp_ns']:.0f}" if "ivp_ns" in c else "-"
        print(f"| {c['N']} | {c['run']} | {c['sub']} | {_cell(c, 'ours')} | {_cell(c, 'C')} | {ratio} | "
              f"{_cell(c, 'C, our state')} | {ivp} |")


def print_granular(cases: list[dict]) -> None:
    print("\ngranular with noise, eq. (1d_powder), granular_paper, the paper's setup: ns per particle per RK4 step")
    print("| N | run | ours (run_noisy) | C (sim_granular) | ours / C |")
    print("|---|---|---|---|---|")
    for c in cases:
        m = c["median"]
        ratio = f"{m['ours'] / m['C']:.2f}" if "C" in m else "-"
        print(f"| {c['N']} | {c['run']} | {_cell(c, 'ours')} | {_cell(c, 'C')} | {ratio} |")


def parse_args(argv=None) -> argparse.Namespace:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--quick", action="store_true", help="N = 256 and 4096 only, 3 rounds, a quarter of the budget")
    parser.add_argument("--sizes", type=lambda s: [int(x) for x in s.split(",")], default=[256, 4096, 65536])
    parser.add_argument("--repeats", type=int, default=5, help="rounds of measurements (medians reported)")
    parser.add_argument("--budget", type=float, default=2.0**25, help="car-steps per measurement (default 2^25)")
    parser.add_argument("--eps", type=float, default=1 / 16)
    parser.add_argument("--t-short", type=float, default=50.0, help="length of the short traffic run")
    parser.add_argument("--t-long", type=float, default=50.0, help="length of the timed segment of the long run")
    parser.add_argument("--t-relax", type=float, default=2000.0, help="relaxation time of the long run's state")
    parser.add_argument("--relax-n", type=int, default=4096, help="larger rings are widened from this one")
    parser.add_argument("--granular-steps", type=float, default=2.0**23, help="particle-steps of one noisy run")
    parser.add_argument("--t-ivp", type=float, default=4.0, help="time span of the solve_ivp runs")
    parser.add_argument("--no-ivp", action="store_true", help="skip solve_ivp")
    parser.add_argument("--no-granular", action="store_true", help="skip the granular table")
    parser.add_argument("--c-source", type=Path, default=Path(os.environ.get("HN_REFERENCE_C", "/work/shared/reference-c")))
    parser.add_argument("--cache", type=Path, default=_default_cache(), help="where relaxed states are kept")
    parser.add_argument("--clock", choices=("cpu", "wall"), default="cpu",
                        help="time by the thread's CPU time (default: robust on a shared machine) or by the wall clock")
    args = parser.parse_args(argv)
    if args.quick:
        args.sizes = [n for n in args.sizes if n <= 4096]
        args.repeats = min(args.repeats, 3)
        args.budget /= 4
    args.budget = int(args.budget)
    return args


def main(argv=None) -> None:
    args = parse_args(argv)
    global CLOCK
    CLOCK = time.thread_time if args.clock == "cpu" else time.perf_counter
    p = traffic_problem(args.eps)
    ours_traffic(p, paper_profile(32), np.zeros(32), 1.0, 1)  # compile or load outside the timings
    with tempfile.TemporaryDirectory(prefix="hn-bench-c-") as tmp:
        folder = Path(tmp)
        c_dir = build_reference(args.c_source, folder, args.clock == "cpu")
        print("setting up ...", flush=True)
        cases = traffic_cases(args, p, c_dir, folder)
        gran = [] if args.no_granular else granular_cases(args, c_dir)
        print("measuring (interleaved rounds) ...", flush=True)
        measure(cases + gran, args.repeats)
        if not args.no_ivp:
            print("  solve_ivp ...", flush=True)
            for case in cases:
                case["ivp_ns"] = ivp_traffic(p, *case["ivp"], args.t_ivp)
    print_traffic(cases)
    if gran:
        print_granular(gran)


if __name__ == "__main__":
    main()
