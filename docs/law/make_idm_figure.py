"""The IDM ring inside and outside its string-unstable band: docs/law/idm_ring.png and the numbers of idm.md.

Run from the checkout: ``python docs/law/make_idm_figure.py`` (about a minute the first time: numba compiles
the law stepper once). The band is the generated module's own ``string_unstable`` on a grid of headways,
not a number typed here; the runs are ``runtime.simulate(bind(mod, {"a": 0.73}), 100, h=..., t_max=4000,
init="perturbed", seed=1)``, the call of issue 19 item 5.
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT))

import matplotlib  # noqa: E402

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

import runtime  # noqa: E402
from runtime import bind, load_generated  # noqa: E402
from runtime.core.bound import kernel  # noqa: E402
from runtime.core.results import atomic_file  # noqa: E402

N_CARS, T_MAX, SEED = 100, 4000.0, 1
HEADWAYS = np.linspace(6.0, 120.0, 2281)  # 0.05 m


def main() -> None:
    mod = bind(load_generated(ROOT / "generated" / "idm.py"), {"a": 0.73})
    unstable = kernel(mod, "string_unstable")
    inside = [h for h in HEADWAYS if unstable(h)]
    low, high = inside[0], inside[-1]
    runs = {"inside the band, h = 25 m": 25.0, f"above the band, h = {1.25 * high:.1f} m": 1.25 * high}
    results = {label: runtime.simulate(mod, N_CARS, h=h, t_max=T_MAX, init="perturbed", seed=SEED)
               for label, h in runs.items()}
    print(f"string-unstable band (module's string_unstable, 0.05 m grid): {low:.2f} m < h < {high:.2f} m")
    fig, (ax_t, ax_n) = plt.subplots(1, 2, figsize=(10, 3.8))
    for (label, h), res in zip(runs.items(), results.values(), strict=True):
        spread = res.h_max - res.h_min
        ax_t.semilogy(res.t, spread, label=label)
        u0 = float(kernel(mod, "equilibrium_speed")(h))
        print(f"{label}: V_e = {u0:.3f} m/s; h_max - h_min {spread[0]:.3g} m at t = 1 s, {spread[-1]:.3g} m at "
              f"t = {res.t[-1]:g} s; final speeds {res.v.min():.2f} .. {res.v.max():.2f} m/s")
    jam = results[next(iter(runs))]
    ax_n.plot(np.arange(N_CARS), jam.headway, ".-", label="headway (m)")
    ax_n.plot(np.arange(N_CARS), jam.v, ".-", label="speed (m/s)")
    ax_t.set(xlabel="t (s)", ylabel="h_max - h_min (m)", title="IDM ring, 100 cars, a = 0.73 m/s^2")
    ax_t.legend(fontsize=8)
    ax_n.set(xlabel="car", title=f"h = 25 m at t = {T_MAX:g} s: a stop-and-go jam")
    ax_n.legend(fontsize=8)
    fig.tight_layout()
    out = ROOT / "docs" / "law" / "idm_ring.png"
    with atomic_file(out, suffix=".png") as tmp:
        fig.savefig(tmp, dpi=110, format="png")
    print(f"wrote {out.relative_to(ROOT)}")


if __name__ == "__main__":
    main()
