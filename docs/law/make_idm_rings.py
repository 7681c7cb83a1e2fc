"""The IDM's one-jam wave on longer rings at a fixed mean headway: the table of idm.md's section "Longer rings".

Run from the checkout: ``python docs/law/make_idm_rings.py`` (about ten minutes on one core: the largest rings'
dense Jacobians). For each control value it solves the one-jam wave on 100 cars at h = 25 m
(runtime.law.jams.jam_branch) and carries it to 200, 400, 800 and 1600 cars at the same h
(runtime.law.longer_rings.jam_ladder), printing Markdown: the extremes, the readings at the plateau midpoints,
the speed and (h_max - h) N. A kink-antikink pair would keep h_max and h_min at its binodal plateaus while
(h_max - h) N grew like N; a solitary jam keeps its core and (h_max - h) N tends to a constant.
"""

from __future__ import annotations

import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT))

from runtime import load_generated  # noqa: E402
from runtime.law.jams import jam_branch  # noqa: E402
from runtime.law.longer_rings import jam_ladder  # noqa: E402

H = 25.0
A_VALUES = (1.25, 1.0, 0.73)
RINGS = (200, 400, 800, 1600)


def main() -> None:
    mod = load_generated(ROOT / "generated" / "idm.py")
    for a in A_VALUES:
        t0 = time.perf_counter()
        (start,) = jam_branch(mod, 100, H, [a]).records
        rungs, why = jam_ladder(start.wave, RINGS, m_max=6400)
        print(f"\na = {a} m/s^2, h = {H} m: {why} ({time.perf_counter() - t0:.0f} s)\n")
        print("| N | h_min (m) | h_max (m) | jam midpoint (m) | free midpoint (m) | v (cars/s) | (h_max - h) N (m) | p |")
        print("|---|---|---|---|---|---|---|---|")
        for r in rungs:
            j = r.jam
            print(f"| {r.n_cars} | {j.h_min:.6f} | {j.h_max:.6f} | {r.h_jam_mid:.6f} | {r.h_free_mid:.6f} | {j.v:.9f} "
                  f"| {r.excess:.1f} | {j.p} |")


if __name__ == "__main__":
    main()
