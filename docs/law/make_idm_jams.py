"""The IDM's exact jams on a fixed ring: the tables of idm.md's section "Exact jams on the lattice".

Run from the checkout: ``python docs/law/make_idm_jams.py`` (a few seconds, plus numba's first compilation).
It prints Markdown: the one-jam travelling wave of runtime.law.jams.jam_branch on N = 100 cars at h = 25 m and at
h = H_C, at the control values below, then the long RK4 runs of the same ring (runtime.simulate(bind(mod,
{"a": a}), 100, h=25, init="perturbed", seed=1)) against the wave: their final headway extremes and the number
of jams they end with (pairs of crossings of the mean headway); and RK4 runs started on the wave itself (its
headways and speeds at the cars, headways perturbed by 1e-3 m normal noise, seed 1): does the one-jam wave persist?
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT))

import runtime  # noqa: E402
from runtime import bind, load_generated  # noqa: E402
from runtime.law.jams import jam_branch  # noqa: E402

N_CARS = 100
A_VALUES = (1.31, 1.30, 1.28, 1.25, 1.2, 1.1, 1.0, 0.9, 0.8, 0.73)
#: (a, t_max): a = 1.30 lies between the Hopf points of ring modes 2 and 1 (only mode 1 grows, at 4.8e-5 /s)
RK4_RUNS = ((1.30, 4.0e5), (1.1, 1.0e5), (0.73, 1.0e5))


def jams(headway: np.ndarray, h: float) -> int:
    """Jams in a ring's headway snapshot: crossings of the mean headway, halved."""
    side = np.sign(headway - h)
    return int(np.sum(side != np.roll(side, 1))) // 2


def main() -> None:
    mod = load_generated(ROOT / "generated" / "idm.py")
    for h in (25.0, float(mod.H_C)):
        branch = jam_branch(mod, N_CARS, h, A_VALUES)
        print(f"\nN = {N_CARS}, h = {h:.6g} m: ring Hopf point a_H = {branch.hopf:.6f} m/s^2; {branch.stopped_by}\n")
        print("| a (m/s^2) | v (cars/s) | c = u - v h (m/s) | h_max (m) | h_min (m) | h_max - h_min (m) "
              "| speeds (m/s) | residual | p |")
        print("|---|---|---|---|---|---|---|---|---|")
        for r in branch.records:
            print(f"| {r.a:.2f} | {r.v:.5f} | {r.c:.4f} | {r.h_max:.4f} | {r.h_min:.4f} | {r.amplitude:.4f} "
                  f"| {r.speed_min:.3f} .. {r.speed_max:.3f} | {r.residual:.1e} | {r.p} |")
    print(f"\nRK4 (dt = 1/16 s) from init='perturbed', seed=1, N = {N_CARS}, h = 25 m, against the one-jam wave:\n")
    print("| a (m/s^2) | t_max (s) | RK4 final h_max, h_min (m) | jams | wave h_max, h_min (m) |")
    print("|---|---|---|---|---|")
    for a, t_max in RK4_RUNS:
        run = runtime.simulate(bind(mod, {"a": a}), N_CARS, h=25.0, t_max=t_max, init="perturbed", seed=1,
                               sample_interval=1.0e3)
        (rec,) = jam_branch(mod, N_CARS, 25.0, [a]).records
        print(f"| {a:.2f} | {t_max:.0e} | {float(run.h_max[-1]):.4f}, {float(run.h_min[-1]):.4f} "
              f"| {jams(np.asarray(run.headway), 25.0)} | {rec.h_max:.4f}, {rec.h_min:.4f} |")
    print(f"\nRK4 started on the one-jam wave (headways + 1e-3 m noise, seed 1), N = {N_CARS}, h = 25 m, t_max = 1e5 s:\n")
    print("| a (m/s^2) | wave h_max, h_min (m) | RK4 final h_max, h_min (m) | jams | RK4 final min speed (m/s) |")
    print("|---|---|---|---|---|")
    for a in (1.1, 0.73):
        (rec,) = jam_branch(mod, N_CARS, 25.0, [a]).records
        w = rec.wave
        headways, speeds = w.h + np.asarray(w.f)[:: w.p], w.speeds()[:: w.p]
        headways = headways + 1e-3 * np.random.default_rng(1).standard_normal(N_CARS)
        headways += 25.0 - headways.mean()
        run = runtime.simulate(bind(mod, {"a": a}), N_CARS, h=25.0, t_max=1.0e5, init="state",
                               state=(headways, speeds), sample_interval=1.0e4)
        print(f"| {a:.2f} | {rec.h_max:.4f}, {rec.h_min:.4f} | {float(run.h_max[-1]):.4f}, {float(run.h_min[-1]):.4f} "
              f"| {jams(np.asarray(run.headway), 25.0)} | {float(np.min(run.v)):.3f} |")


if __name__ == "__main__":
    main()
