"""A law's one-jam wave carried to longer rings at a fixed mean headway (runtime.law.longer_rings.jam_ladder).

Two independent references: the paper's model written as a law (mKdV: a kink-antikink pair) must reach the
binodal plateaus of gov_paper, which runtime.traffic.binodal computes by another path (ring doubling with the
plateaus kept equally long, the U, V form); and the IDM's grown wave must be the wave jam_branch finds directly on
the longer ring from its Hopf point. Between them the ladder tells a kink pair (excess cars ~ N) from the IDM's
solitary jam (excess cars tending to a constant, docs/law/idm.md "Longer rings").
"""

from __future__ import annotations

import pytest

from runtime.core.loader import load_generated
from runtime.law.jams import jam_branch
from runtime.law.longer_rings import jam_ladder
from runtime.traffic import phase as P
from tests.conftest import ROOT

IDM = load_generated(ROOT / "generated" / "idm.py")


@pytest.mark.full
def test_a_kink_pair_grows_plateaus_at_the_binodal():
    law, gov = (load_generated(ROOT / "generated" / f"{n}.py") for n in ("gov_paper_law", "gov_paper"))
    a = 0.8 * gov.A_C
    (start,) = jam_branch(law, 64, law.H_C, [a]).records
    rungs, why = jam_ladder(start.wave, [128])
    assert why == "reached N = 128" and [r.n_cars for r in rungs] == [64, 128]
    point = P.binodal(gov, [a], tol=1e-11, a_stop=0.79 * gov.A_C).points[0]
    errors = [max(abs(r.h_jam_mid - point.h_jam), abs(r.h_free_mid - point.h_free)) for r in rungs]
    # measured 2.1e-4 on 64 cars, 5.2e-8 on 128 (1e-14 on 256): the kinks' tails, exponentially small in N
    assert errors[1] < 1e-6 and errors[1] < 1e-3 * errors[0]
    last = rungs[-1]
    assert last.jam.residual < 1e-10 and last.jam.wave.h == law.H_C  # the mean headway kept
    assert rungs[1].excess / rungs[0].excess == pytest.approx(2.0, rel=1e-3)  # both plateaus lengthen: excess ~ N


def test_the_idms_grown_jam_is_the_longer_rings_own_and_stays_solitary():
    (start,) = jam_branch(IDM, 50, 25.0, [1.0]).records
    rungs, why = jam_ladder(start.wave, [100, 200])
    assert why == "reached N = 200"
    for rung in rungs[1:]:
        (direct,) = jam_branch(IDM, rung.n_cars, 25.0, [1.0]).records
        assert rung.jam.v == pytest.approx(direct.v, abs=1e-10) and rung.jam.u == pytest.approx(direct.u, abs=1e-10)
        # extremes of the grid values: the two grids sample the same profile at other phases
        assert rung.jam.h_max == pytest.approx(direct.h_max, abs=1e-2) and rung.jam.h_min == pytest.approx(direct.h_min, abs=1e-2)
        assert rung.jam.wave.h == 25.0 and rung.jam.residual < 1e-10
    # measured 950.2 -> 1078.1 m (x 1.13): far from the kink pair's x 2
    assert 1.0 < rungs[2].excess / rungs[1].excess < 1.3


def test_the_ladder_refuses_rings_not_longer_and_stops_at_its_grid_limit():
    (start,) = jam_branch(IDM, 40, 25.0, [1.0]).records
    with pytest.raises(ValueError, match=r"idm: jam_ladder needs ring sizes above the wave's N = 40, got \[40\]"):
        jam_ladder(start.wave, [40])
    rungs, why = jam_ladder(start.wave, [60, 5000], m_max=4096)
    assert [r.n_cars for r in rungs] == [40, 60] and why == f"N = 5000 needs {5000 * rungs[-1].jam.p} grid points > m_max = 4096"
