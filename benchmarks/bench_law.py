"""The law stepper on the IDM ring beside a hand-written C RK4 of the IDM, in the same run (not a test).

Run `python benchmarks/bench_law.py` (about a minute; `--quick` for less). It builds
benchmarks/sim_idm.c (with benchmarks/Makefile.idm, the flags of ../shared/reference-c: gcc -O3
-march=native, vectorised) in a temporary folder and reports ns per car per RK4 step of

* ours: the compiled law stepper (``advance_steps`` of runtime.law.stepper, the loop
  runtime.simulate calls for a law) for the generated IDM (generated/idm.py, Wilson & Ward 2011's
  values, a = 0.73), h = 25 m, dt = 1/16 s, one compiled call per measurement;
* C: sim_idm from the same state file (the same frame and the same arithmetic per car: headways
  h + xi_(n+1) - xi_n, speeds u0 + w_n), timed by its own loop timer;

at N = 256, 4096, 65536, for a short run from the perturbed uniform flow (--t-short) and for a run
from a jammed state (our ring after --t-relax s, written to C's checkpoint format: the same input for
both). Every measurement is repeated --repeats times, interleaved, and the medians are shown; the
ratio is ours / C, and the last column the difference of the final largest headway (the two did the
same work: round-off). Timing by the thread's CPU time (both codes; the C loop's clock_gettime is
redirected to the thread clock, as benchmarks/bench_vs_c.py does).
"""

from __future__ import annotations

import argparse
import os
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from bench_vs_c import THREAD_CLOCK_SHIM, _c_field, write_c_state  # noqa: E402

from runtime.core.bound import bind, kernel  # noqa: E402
from runtime.core.loader import load_generated  # noqa: E402
from runtime.law.frame import law_floor  # noqa: E402
from runtime.law.stepper import new_workspace, stepper_for  # noqa: E402

DT = 1.0 / 16.0
STEPS_PER_SAMPLE = 16
CLOCK = time.thread_time


def build_c(folder: Path) -> Path | None:
    """sim_idm built in folder with the thread-clock shim; None (the reason printed) if impossible."""
    cc = os.environ.get("CC", "gcc")
    missing = [tool for tool in ("make", cc) if shutil.which(tool) is None]
    if missing:
        print(f"C reference: skipped, no {' and no '.join(missing)} on PATH")
        return None
    for name in ("sim_idm.c", "Makefile.idm"):
        shutil.copy(ROOT / "benchmarks" / name, folder / name)
    (folder / "hn_thread_clock.c").write_text(THREAD_CLOCK_SHIM)
    run = subprocess.run(["make", "-s", "-f", "Makefile.idm", "-C", str(folder), f"CC={cc} -Dclock_gettime=hn_thread_clock",
                          "LDLIBS=hn_thread_clock.c -lm"], capture_output=True, text=True)
    if run.returncode != 0:
        print(f"C reference: skipped, make failed:\n{run.stderr.strip()[-2000:]}")
        return None
    return folder / "sim_idm"




class Ring:
    """The IDM ring of the benchmark: the bound module, its compiled stepper and the frame (h, u0, floor)."""

    def __init__(self, model: str, h: float, settings: dict[str, float]):
        self.mod = bind(load_generated(model), settings)
        self.stepper = stepper_for(self.mod)
        self.h = h
        self.u0 = float(kernel(self.mod, "equilibrium_speed")(h))
        self.floor = law_floor(self.mod)
        self.values = {k: float(v) for k, v in zip(self.mod.PARAMETERS, self.stepper.params, strict=True)}

    def run(self, x: np.ndarray, w: np.ndarray, t: float) -> float:
        """Advance (x, w) in place by t seconds in one compiled call; its thread CPU seconds."""
        steps = round(t / DT)
        work = new_workspace(x.size)
        work.fill(0.0)  # its pages touched before the clock starts, as sim_idm.c's arrays are (memset in xalloc)
        records = [np.zeros(steps // STEPS_PER_SAMPLE) for _ in range(3)]
        start = CLOCK()
        status = self.stepper.advance_steps(x, w, self.h, self.u0, self.floor, DT, steps, 0, STEPS_PER_SAMPLE, work,
                                            *records)[0]
        seconds = CLOCK() - start
        if status != 0:
            raise RuntimeError(f"the benchmark run failed with status {status}")
        return seconds

    def perturbed(self, n: int, seed: int = 1) -> tuple[np.ndarray, np.ndarray]:
        x = 1e-3 * self.h * np.random.default_rng(seed).standard_normal(n)
        return x - x.mean(), np.zeros(n)

    def c_args(self, n: int, t: float, state: Path) -> list[str]:
        v = self.values
        return [f"N={n}", f"h={self.h!r}", f"dt={DT!r}", f"tmax={t!r}", f"load={state}",
                *(f"{k}={v[k]!r}" for k in ("a", "b", "v0", "T", "s0", "l"))]


def ours(ring: Ring, x0: np.ndarray, w0: np.ndarray, t: float, reps: int) -> tuple[float, float]:
    """ns per car-step over reps runs of t seconds, and the final largest headway (the same work as C's)."""
    seconds = 0.0
    for _ in range(reps):
        x = x0.copy()
        seconds += ring.run(x, w0.copy(), t)
    return seconds / (reps * x0.size * round(t / DT)) * 1e9, float(np.max(ring.h + np.roll(x, -1) - x))


def c_run(binary: Path, ring: Ring, state: Path, n: int, t: float, reps: int) -> tuple[float, float]:
    """As :func:`ours`, for sim_idm (its own loop timer and its final h_max)."""
    wall = 0.0
    for _ in range(reps):
        out = subprocess.run([str(binary), *ring.c_args(n, t, state)], capture_output=True, text=True, check=True).stdout
        wall += _c_field(out, "wall")
    return wall / (reps * n * round(t / DT)) * 1e9, _c_field(out, "h_max")


def parse_args(argv=None) -> argparse.Namespace:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--model", default=str(ROOT / "generated" / "idm.py"), help="the generated IDM module")
    parser.add_argument("--quick", action="store_true", help="N = 256 and 4096, 3 rounds, a quarter of the budget")
    parser.add_argument("--sizes", type=lambda s: [int(x) for x in s.split(",")], default=[256, 4096, 65536])
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--budget", type=float, default=2.0**25, help="car-steps per measurement")
    parser.add_argument("--h", type=float, default=25.0, help="mean headway (m)")
    parser.add_argument("--a", type=float, default=0.73, help="the IDM's maximum acceleration a (m/s^2)")
    parser.add_argument("--t-short", type=float, default=50.0)
    parser.add_argument("--t-relax", type=float, default=1500.0, help="time our ring runs before the jammed case")
    args = parser.parse_args(argv)
    if args.quick:
        args.sizes = [n for n in args.sizes if n <= 4096]
        args.repeats = min(args.repeats, 3)
        args.budget /= 4
    return args


def main(argv=None) -> None:
    args = parse_args(argv)
    ring = Ring(args.model, args.h, {"a": args.a})
    ring.run(*ring.perturbed(32), 1.0)  # compile or load outside the timings
    rows = []
    with tempfile.TemporaryDirectory(prefix="hn-bench-law-") as tmp:
        folder = Path(tmp)
        binary = build_c(folder)
        cases = []
        for n in args.sizes:
            x0, w0 = ring.perturbed(n)
            jam_x, jam_w = x0.copy(), w0.copy()
            ring.run(jam_x, jam_w, args.t_relax)
            spread = float(np.ptp(ring.h + np.roll(jam_x, -1) - jam_x))
            for label, (x, w) in (("perturbed", (x0, w0)), (f"jammed (spread {spread:.0f} m)", (jam_x, jam_w))):
                state = write_c_state(folder / f"{n}_{len(cases)}.bin", x, w)
                reps = max(1, round(args.budget / (n * args.t_short / DT)))
                cases.append({"N": n, "run": label, "x": x, "w": w, "state": state, "reps": reps, "ours": [], "C": []})
        print("measuring (interleaved rounds) ...", flush=True)
        for round_ in range(args.repeats):
            print(f"  round {round_ + 1}/{args.repeats}", flush=True)
            for c in cases:
                ns, c["h_max"] = ours(ring, c["x"], c["w"], args.t_short, c["reps"])
                c["ours"].append(ns)
                if binary is not None:
                    ns, c["h_max_C"] = c_run(binary, ring, c["state"], c["N"], args.t_short, c["reps"])
                    c["C"].append(ns)
        for c in cases:
            o = float(np.median(c["ours"]))
            cc = float(np.median(c["C"])) if c["C"] else float("nan")
            rows.append((c["N"], c["run"], o, cc, o / cc, abs(c["h_max"] - c.get("h_max_C", np.nan))))
    print(f"\nIDM ring ({Path(args.model).name}, a = {args.a:g}, h = {args.h:g} m, dt = 1/16 s): ns per car per RK4 step, "
          f"median of {args.repeats}")
    print("| N | run | ours (law stepper) | C (sim_idm.c) | ours / C | final h_max: ours - C (m) |")
    print("|---|---|---|---|---|---|")
    for n, run, o, cc, ratio, diff in rows:
        print(f"| {n} | {run} | {o:.2f} | {cc:.2f} | {ratio:.2f} | {diff:.1e} |")


if __name__ == "__main__":
    main()
