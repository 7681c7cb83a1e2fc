"""Speed of the compiled RK4 loop against scipy's solve_ivp, in the same run (not a test).

Run `python benchmarks/bench_simulate.py`. Reports, for N = 256 and 4096 cars of the paper's
model at eps = 1/4:
* ns per car per RK4 step of runtime.simulate (dt = 2^-4, the paper's step);
* solve_ivp (RK45, rtol 1e-8, atol 1e-10) on the same right-hand side written in numpy,
  as ns per car per unit of simulated time beside ours, and the speed ratio;
* numba compile time of the stepper cold (empty caches) and from cache (fresh processes).
"""

from __future__ import annotations

import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
from scipy.integrate import solve_ivp

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from runtime.core.loader import load_generated  # noqa: E402
from runtime.traffic.initial import paper_profile  # noqa: E402
from runtime.traffic.simulate import simulate  # noqa: E402

EPS = 0.25


def numpy_rhs(a: float, h: float):
    """eq. (rOV2) for the paper's functions, vectorised in numpy (the solve_ivp baseline's right-hand side;
    bench_vs_c.py uses it too)."""
    t2 = np.tanh(2.0)
    f0 = 1.0 / (1.0 + t2)

    def f(_t, y):
        n = y.size // 2
        r, v = y[:n], y[n:]
        x = np.tanh(h + r - 2.0)
        u = x + t2
        w = 1.0 + f0 * (1.0 - x)
        g = u * np.roll(w, 1)  # G_n = U_n V_{n-1}
        return np.concatenate([v, a * (np.roll(g, -1) - g - v)])

    return f


def _compile_times() -> tuple[float, float]:
    code = ("import time; t = time.perf_counter(); from runtime.traffic.simulate import simulate; "
            "simulate('generated/gov_paper.py', 32, eps=0.5, t_max=1.0); print(time.perf_counter() - t)")
    with tempfile.TemporaryDirectory() as tmp:
        env = dict(os.environ, NUMBA_CACHE_DIR=str(Path(tmp) / "numba"), HN_RUNTIME_CACHE=str(Path(tmp) / "rt"))
        times = [float(subprocess.run([sys.executable, "-c", code], cwd=ROOT, env=env, check=True,
                                      capture_output=True, text=True).stdout) for _ in range(2)]
    return times[0], times[1]


def main() -> None:
    mod = load_generated(ROOT / "generated" / "gov_paper.py")
    a, h = mod.A_C * (1 - EPS**2), mod.H_C
    simulate(mod.__file__, 32, eps=EPS, t_max=1.0)  # compile outside the timings
    print("| N | ours: ns/car/step | ours: ns/car/time | solve_ivp RK45: ns/car/time | speed-up |")
    print("|---|---|---|---|---|")
    for n, t_ours, t_ivp in ((256, 2000.0, 50.0), (4096, 200.0, 5.0)):
        res = simulate(mod.__file__, n, eps=EPS, t_max=t_ours)
        wall = res.metadata["wall_seconds"]
        per_step = wall / (n * t_ours * 16) * 1e9
        per_time = wall / (n * t_ours) * 1e9
        y0 = np.concatenate([paper_profile(n), np.zeros(n)])
        start = time.perf_counter()
        solve_ivp(numpy_rhs(a, h), (0.0, t_ivp), y0, method="RK45", rtol=1e-8, atol=1e-10)
        ivp = (time.perf_counter() - start) / (n * t_ivp) * 1e9
        print(f"| {n} | {per_step:.1f} | {per_time:.0f} | {ivp:.0f} | {ivp / per_time:.1f}x |")
    cold, warm = _compile_times()
    print(f"\nfirst simulate in a fresh process (imports + numba compile): cold caches {cold:.2f} s, from cache {warm:.2f} s")


if __name__ == "__main__":
    main()
