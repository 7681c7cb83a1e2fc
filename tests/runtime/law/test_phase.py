"""The phase diagram of any law (issue 19 item 4): the continuation of the binodal, the spinodal, the
fundamental diagram with its density sweeps, the command line.

The traffic family's machinery (runtime.traffic.continuation, runtime.traffic.phase) runs a law through
its acceleration / acceleration_slopes kernels (runtime.law.continuation). The test that the
generalisation holds: the paper's model written as a law (generated/gov_paper_law.py: derive's law path, its
own kernels, nothing of the traffic path) gives generated/gov_paper.py's binodal, spinodal and uniform flux
through the traffic path to 1e-10. Every refusal has its test."""

from __future__ import annotations

import json
import math
from types import ModuleType

import numpy as np
import pytest

from runtime.cli import main
from runtime.core.errors import UsageError
from runtime.core.loader import load_generated
from runtime.law.continuation import LawEquations
from runtime.traffic import continuation as C
from runtime.traffic import phase as P
from tests.support.numerics import central_differences

GOV = load_generated("generated/gov_paper.py")
A_TABLE = 0.95 * GOV.A_C  # just below the branch's start at (1 - 0.2^2) a_c: a short branch


@pytest.fixture(scope="module")
def binodals(paper_law):
    """The binodal at 0.95 a_c through both paths (converged in N to 1e-11)."""
    return {name: P.binodal(mod, [A_TABLE], tol=1e-11, a_stop=0.94 * GOV.A_C).points[0]
            for name, mod in (("law", paper_law), ("traffic", GOV))}


def test_paper_law_binodal_equals_the_traffic_path(binodals):
    """h_jam, h_free and the kink speed of the N -> infinity jam agree to 1e-10 (measured 2e-13)."""
    law, uv = binodals["law"], binodals["traffic"]
    for key in ("h_jam", "h_free", "v"):
        assert getattr(law, key) == pytest.approx(getattr(uv, key), abs=1e-10), key
    assert law.error < 1e-10 and abs(law.chord_residual) < 1e-10  # converged, and the chord condition holds
    assert (law.theory_h_jam, law.theory_h_free) == pytest.approx((uv.theory_h_jam, uv.theory_h_free), abs=1e-12)
    assert law.growth_jam == pytest.approx(uv.growth_jam, abs=1e-10)
    # not trivially: the jam is far from the uniform flow and the theory is only near it
    assert law.h_free - law.h_jam > 0.4 and abs(law.h_jam - law.theory_h_jam) > 1e-4


def test_law_equations_jacobian_is_exact(paper_law):
    """The Jacobian in (X, s, u, h) and the control against central differences, both closures."""
    wave = C.start(paper_law, 0.3, 16)
    assert wave.X is not None and np.max(np.abs(np.roll(wave.X, -wave.p) - wave.X - wave.f)) < 1e-12
    rng = np.random.default_rng(0)
    for closure in (C.Closure.half_of(wave), C.Closure("fixed", h0=wave.h)):
        eq = LawEquations(wave, closure)
        y = eq.state(wave) + 1e-3 * rng.standard_normal(eq.size)
        jac, d_a = eq.jacobian(y, wave.a)
        numeric, numeric_a = central_differences(eq.value, y, wave.a)
        assert np.max(np.abs(jac - numeric)) < 1e-7
        assert np.max(np.abs(d_a - numeric_a)) < 1e-7


def test_law_wave_at_a_fixed_mean_headway_equals_the_traffic_wave(paper_law):
    """One ring, one drag, one mean headway: the same jam through both paths (speed and the profile up to
    its phase, |Fourier coefficients|, to 1e-10), also after refining the grid and moving cars into the jam
    (the continuation's operations). (The plateaus read on a short ring depend on the phase through the
    grid's extremes, by 1e-6 here; on the converged rings of the binodal they agree to 1e-10, above.)"""

    def same(lw, tw):
        assert lw.residual < 1e-10 and lw.p == tw.p and lw.h == pytest.approx(tw.h, abs=1e-13)
        assert lw.v == pytest.approx(tw.v, abs=1e-10)
        assert np.max(np.abs(np.abs(np.fft.rfft(lw.f)) - np.abs(np.fft.rfft(tw.f)))) / lw.m < 1e-10

    law = C.start(paper_law, 0.3, 32)
    uv = C.solve(C.start(GOV, 0.3, 32, p=law.p), closure=law.h)
    same(law, uv)
    finer = C.refine(law, law.p + 2)
    same(finer, C.solve(C.refine(uv, uv.p + 2), closure=finer.h))
    moved = C.move_cars(law, 3)
    same(moved, C.solve(C.move_cars(uv, 3), closure=moved.h))
    assert moved.h < law.h - 0.01  # cars moved into the jam: a lower mean headway


def test_law_spinodal_and_uniform_flux_equal_the_traffic_path(paper_law):
    a = 0.8 * GOV.A_C
    assert P.spinodal_headways(paper_law, a) == pytest.approx(P.spinodal_headways(GOV, a), abs=1e-10)
    hs = np.linspace(0.5, 3.0, 6)  # (beyond, the neutral value falls below 1e-4: the fixture's brentq is absolute)
    assert np.allclose(P.flow_speed(paper_law, hs, a), P.flow_speed(GOV, hs), rtol=1e-12, atol=0)
    curve_law = [r["a"] for r in P.spinodal_curve(paper_law, hs)]
    curve_uv = [r["a"] for r in P.spinodal_curve(GOV, hs)]
    assert np.allclose(curve_law, curve_uv, rtol=1e-9, atol=0)
    assert P.critical_drag(paper_law) == GOV.A_C and P.control_name(paper_law) == "a"


@pytest.mark.full
def test_law_density_sweep(paper_law):
    """A law's sweep (runtime.law.simulate): outside the binodal the uniform flow stays, with the flux
    V_e(h)/h; inside the spinodal a jam forms; the state carries over to the next density."""
    a = 0.8 * GOV.A_C
    lo, hi = P.spinodal_headways(GOV, a)
    rows, (gaps, speeds) = P.density_sweep(paper_law, a, [hi + 1.0, 0.5 * (lo + hi)], n_cars=40, t_run=600.0,
                                           seed=3, min_spread=0.05)
    stable, unstable = rows
    assert stable["jams"] == 0 and stable["q"] == pytest.approx(float(P.flow_speed(GOV, hi + 1.0)) / (hi + 1.0),
                                                                  rel=1e-6)
    assert unstable["jams"] >= 1 and unstable["spread"] > 0.3
    assert gaps.mean() == pytest.approx(0.5 * (lo + hi), rel=1e-12) and len(speeds) == 40


def test_wave_data_round_trips_a_law_wave(paper_law):
    wave = C.start(paper_law, 0.3, 16)
    back = P.wave_from_data(paper_law, P.wave_data(wave))
    assert np.array_equal(back.X, wave.X) and back.u == wave.u and np.array_equal(back.f, wave.f)


@pytest.mark.full
def test_cli_phase_diagram_of_a_law(law_files, paper_law, tmp_path, capsys):
    """`python -m runtime phase-diagram LAW_MODULE ...`: the record and figures; the table equals the
    traffic path's."""
    a = f"{A_TABLE:.15g}"
    code = main(["phase-diagram", str(law_files["paper"]), "--a", a, "--a-fundamental", a, "--sweep-n", "20",
                 "--sweep-t", "100", "--quick", "--tol", "1e-6", "--workers", "0", "--out", str(tmp_path / "pd")])
    assert code == 0, capsys.readouterr().err
    data = json.loads((tmp_path / "pd" / "phase_diagram.json").read_text())
    (point,) = data["binodal"]
    uv = P.binodal(GOV, [A_TABLE], tol=1e-6, a_stop=0.94 * GOV.A_C).points[0]
    assert (point["h_jam"], point["h_free"]) == pytest.approx((uv.h_jam, uv.h_free), abs=1e-6)
    assert point["speed_jam"] == pytest.approx(float(P.flow_speed(GOV, point["h_jam"])), rel=1e-12) and point["speed_jam"] > 0
    meta = data["metadata"]
    assert meta["constants"]["family"] == "law" and meta["constants"]["control"] == "a"
    assert meta["constants"]["reduction"] == "mKdV" and meta["model"] == paper_law.MODEL["name"]
    fd = data["fundamental"]
    assert fd["sweep"]["up"] and fd["sweep"]["down"] and fd["hysteresis"]["binodal"] == [point["h_jam"], point["h_free"]]
    assert {u["phase"] for u in fd["uniform"]} == {"stable", "metastable", "unstable"}
    for fig in ("phase_diagram.png", "fundamental_diagram.png"):
        assert (tmp_path / "pd" / fig).stat().st_size > 10_000
    assert "binodal points" in capsys.readouterr().out


# --- refusals ---------------------------------------------------------------------------------------


def _copy(mod, drop=(), **changes) -> ModuleType:
    out = ModuleType(mod.__name__)
    out.__dict__.update({k: v for k, v in vars(mod).items() if k != "__name__" and k not in drop})
    out.__dict__.update(changes)
    return out


def test_law_without_critical_point_is_refused(paper_law, tmp_path):
    mod = _copy(paper_law, CONTROL_C=math.nan, CRITICAL_REASON="string stable at every headway")
    with pytest.raises(UsageError, match=r"phase-diagram follows the jams from the law's critical point.*stable at every"):
        P.phase_diagram(mod, out=tmp_path / "x")
    assert not (tmp_path / "x").exists()


def test_a_law_module_without_control_side_takes_its_side_from_its_growth_rate(paper_law):
    """A law module generated before CONTROL_SIDE: long waves grow at a_c (1 - 1e-2), so its jams lie below a_c."""
    from runtime.law.frame import control_side

    assert control_side(_copy(paper_law, drop=("CONTROL_SIDE",))) == 1 == paper_law.CONTROL_SIDE


def test_law_without_its_linear_theory_is_refused(paper_law, tmp_path):
    mod = _copy(paper_law, drop=("neutral_curve",))
    with pytest.raises(UsageError, match="phase-diagram needs neutral_curve, which the generated law module lacks"):
        P.binodal(mod)


def test_law_without_kink_theory_has_no_coex_check(paper_law):
    """A law whose reduction is not mKdV: no eq. (coex) plateaus (nan), rather than the kink's."""
    mod = _copy(paper_law, REDUCTION="KdV")
    assert not P.has_kink_theory(mod) and all(math.isnan(x) for x in P.theory_plateaus(mod, 0.9 * GOV.A_C))
    assert P.has_kink_theory(paper_law) and P.has_kink_theory(GOV)
