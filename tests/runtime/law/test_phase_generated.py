"""The phase diagram of the generated law modules (derive's output: generated/<law>.py of issue 19 item 7).

Each test runs where its generated module exists (the emitter of issue 19 writes them) and is skipped otherwise.
The checks are independent of the continuation: the paper's model written as a law against gov_paper through
the traffic path; for every law the chord condition of a converged jam, v (h_free - h_jam) = V_e(h_free) -
V_e(h_jam) (on each plateau the cars move at V_e of its headway, and the kinks carry the difference: car
conservation across a kink), and where the reduction is mKdV the approach to eq. (coex)."""

from __future__ import annotations

import math

import pytest

from runtime.core.loader import load_generated
from runtime.traffic import phase as P
from tests.conftest import ROOT
from tests.support.laws import derived
from tests.tiers import first_in_default

GOV = load_generated("generated/gov_paper.py")


def generated(name: str):
    path = ROOT / "generated" / f"{name}.py"
    if not path.is_file():
        pytest.skip(f"generated/{name}.py is not emitted yet (issue 19 item 7)")
    return load_generated(path)


def test_generated_paper_law_has_gov_papers_binodal():
    law = generated("gov_paper_law")
    a = 0.95 * GOV.A_C
    pl, pt = (P.binodal(m, [a], tol=1e-11, a_stop=0.94 * GOV.A_C).points[0] for m in (law, GOV))
    assert law.CONTROL_C == pytest.approx(GOV.A_C, rel=1e-12)
    for key in ("h_jam", "h_free", "v"):
        assert getattr(pl, key) == pytest.approx(getattr(pt, key), abs=1e-10), key


@pytest.mark.parametrize("name", first_in_default(["fvdm", "ovrv"]))
def test_mkdv_law_binodal_meets_the_chord_condition_and_the_theory(name):
    mod = generated(name)
    assert mod.REDUCTION == "mKdV"
    fraction = 0.96  # eps = 0.2, the branch's start: the point is solved directly and converged in N
    (point,) = P.binodal(mod, [fraction * mod.CONTROL_C], tol=1e-10, a_stop=0.95 * mod.CONTROL_C).points
    assert point.error < 1e-9 and abs(point.chord_residual) < 1e-9
    w_jam, w_free = P.flow_speed(mod, [point.h_jam, point.h_free], point.a)  # the chord, recomputed here
    assert point.v == pytest.approx((w_free - w_jam) / (point.h_free - point.h_jam), abs=1e-9)
    eps = math.sqrt(1 - fraction)
    # eq. (coex): h_c -+ A eps, to O(eps^2) of the headway scale (the plateaus are eps A away from h_c)
    assert point.h_jam < mod.H_C < point.h_free
    for exact, theory in ((point.h_jam, point.theory_h_jam), (point.h_free, point.theory_h_free)):
        assert abs(exact - theory) < 0.5 * eps * mod.AMPLITUDE * eps
    # the plateaus lie outside the spinodal, where the uniform flow is linearly stable (metastable band)
    lo, hi = P.spinodal_headways(mod, point.a)
    assert point.h_jam < lo < hi < point.h_free and point.growth_jam <= 1e-12 and point.growth_free <= 1e-12


def test_a_jam_that_cannot_be_carried_to_longer_rings_is_refused_in_one_line(monkeypatch):
    """Where converge_in_n fails (measured: the IDM, whose jams on the branch's 64 cars are ramps without
    plateaus), the binodal says which drag and why, as a UsageError (exit 2), not an internal error."""
    from runtime.core.errors import UsageError
    from runtime.traffic import binodal as B

    def failing(*args, **kwargs):
        raise RuntimeError("Newton's method did not converge in 12 iterations (residual 1e+06)")

    monkeypatch.setattr(B, "converge_in_n", failing)
    with pytest.raises(UsageError, match=r"gov_paper: no binodal: .*its jam at a = .* could not be carried to longer rings.*"
                                         r"residual.*within 1 % of the jam's \(free flow's\) extreme on only"):
        B.binodal(GOV, [0.95 * GOV.A_C], a_stop=0.94 * GOV.A_C)


def test_the_idms_binodal_is_refused_in_one_line_naming_what_was_achieved():
    """The IDM (KdV at its critical point): the branch on 64 cars runs, but its jam at 0.7 a_c has no flat plateaus
    there, so converge_in_n's longer rings fail; the refusal says so, with the fraction of the ring near each extreme
    measured on the wave, and names the fixed-ring jams that do work (runtime.law.jams, tests/runtime/law/test_jams.py)."""
    import re

    from runtime.core.errors import UsageError
    from runtime.traffic import binodal as B

    mod = generated("idm")
    assert mod.REDUCTION == "KdV"
    with pytest.raises(UsageError) as info:
        B.binodal(mod, [0.7 * mod.CONTROL_C])
    message = str(info.value)
    assert "\n" not in message
    assert re.match(r"idm: no binodal: the branch on 64 cars ran from a = .*, but its jam at a = 0\.93161 \(0\.7 a_c\) "
                    r"could not be carried to longer rings", message), message
    jam, free = (float(x) for x in re.search(r"extreme on only (\d+) % \((\d+) %\)", message).groups())
    assert jam < 25 and free < 25  # a kink pair's plateaus would fill most of the ring
    assert message.endswith("runtime.law.jams.jam_branch")


@pytest.mark.parametrize("name", first_in_default(["fvdm", "ovrv"]))
def test_mkdv_law_slow_eigenvalue_meets_its_relaxation_rate(name):
    """The slowest lattice eigenvalue about the exact jam (runtime.law.eigen) against the generated
    relaxation_rate(eps, N) of the kink pair, at eps N = 16: measured 3.5 % / 1.1 % (FVDM) and 4.6 % / 1.2 %
    (OVRV) at eps = 1/4, 1/8, i.e. O(eps^2)."""
    from runtime.law.eigen import slow_mode

    mod = generated(name)
    gaps = []
    for eps, n_cars in ((0.25, 64), (0.125, 128)):
        mode = slow_mode(mod, eps, n_cars)
        assert mode.imag == 0 and max(abs(z) for z in mode.neutral) < 1e-12 and mode.residual < 1e-10
        gaps.append(abs(mode.rate / mod.relaxation_rate(eps, n_cars) - 1))
    assert gaps[1] < 0.02 and gaps[0] / gaps[1] > 2.5


def test_a_law_without_a_reduction_starts_its_binodal_from_the_rings_jam(monkeypatch):
    """REDUCTION "none" (F not smooth at the uniform flow) gives no theory wave to start from; the branch then starts
    from the ring's jam of runtime.law.jams.jam_branch. The binodal is the lattice's, whatever the start: the paper's
    model as a law, told it has no reduction, still gives gov_paper's binodal (the traffic path)."""
    law = generated("gov_paper_law")
    monkeypatch.setattr(law, "REDUCTION", "none")
    a = 0.95 * GOV.A_C
    pl, pt = (P.binodal(m, [a], tol=1e-11, a_stop=0.94 * GOV.A_C).points[0] for m in (law, GOV))
    for key in ("h_jam", "h_free", "v"):
        assert getattr(pl, key) == pytest.approx(getattr(pt, key), abs=1e-10), key
    assert math.isnan(pl.theory_h_jam)  # no eq. (coex) without the kink theory


def test_a_law_without_a_reduction_and_no_jam_to_start_from_is_refused(monkeypatch):
    from runtime.law import jams
    from runtime.law.continuation import start_wave
    from runtime.traffic.travelling import TravellingWaveError

    law = generated("gov_paper_law")
    monkeypatch.setattr(law, "REDUCTION", "none")
    monkeypatch.setattr(jams, "jam_branch", lambda mod, n, h, a, p=2: jams.JamBranch(n, h, 1.99, [], "collision: stub"))
    with pytest.raises(TravellingWaveError, match=r"gov_paper_law: no jam at a = .* on 64 cars at h = H_C = .* to start from "
                                                  r"\(REDUCTION 'none': no theory wave; .*Hopf point 1\.99: collision: stub\)"):
        start_wave(law, 0.2, 64)


@pytest.mark.full
def test_a_non_smooth_law_has_a_binodal(tmp_path):
    """An OV law with a non-smooth relative-velocity term, F = a (tanh(h - 2) + tanh 2 - v) + lam dv |dv|: derive
    says REDUCTION "none" (Abs), and the binodal runs from the ring's jam: measured chord residuals ~1e-15, plateaus
    converged in N to < 1e-14 at 0.8 a_c."""
    text = ('from sympy import Abs, symbols, tanh\n\nh, dv, v = symbols("h dv v", real=True)\n'
            'a, lam = symbols("a lam", positive=True)\nF = a * (tanh(h - 2) + tanh(2) - v) + lam * dv * Abs(dv)\n'
            'parameters = {a: 1.5, lam: 0.2}\ncontrol = a\n')
    mod = derived(tmp_path, "ov_absdv", text)
    assert mod.REDUCTION == "none" and mod.CONTROL_C == pytest.approx(2.0, abs=1e-12) and mod.H_C == pytest.approx(2.0, abs=1e-12)
    (point,) = P.binodal(mod, [1.6], tol=1e-11, a_stop=1.55).points
    assert point.error < 1e-10 and abs(point.chord_residual) < 1e-10 and point.h_jam < 2.0 < point.h_free
    lo, hi = P.spinodal_headways(mod, point.a)
    assert point.h_jam < lo < hi < point.h_free
    # the same law in tau = 1/a: its jam is followed upward from the ring's Hopf point to tau = 1/1.6
    tau_form = derived(tmp_path, "ov_absdv_tau", text.replace("a * (", "(").replace(") + lam", ") / tau + lam")
                       .replace('a, lam = symbols("a lam"', 'tau, lam = symbols("tau lam"')
                       .replace("{a: 1.5", "{tau: 0.6").replace("control = a", "control = tau"))
    assert tau_form.REDUCTION == "none" and tau_form.CONTROL_SIDE == -1
    (upward,) = P.binodal(tau_form, [1 / 1.6], tol=1e-11, a_stop=1 / 1.55).points
    for key in ("h_jam", "h_free", "v"):
        assert getattr(upward, key) == pytest.approx(getattr(point, key), abs=1e-10), key


@pytest.mark.full
def test_a_law_destabilised_by_a_larger_control_has_its_kinks_and_its_binodal_on_that_side(tmp_path):
    """Bando's OV written with a relaxation time, F = (V(h) - v) / tau: string unstable for tau > tau_n(h) =
    1 / (2 V'(h)), so tau_c = 1/2 at h_c = 2 (V' = 1 there), on the side above the neutral curve. derive said
    'internal error: TypeError ... mpc' (the kink chain, derived for control = CONTROL_C (1 - eps^2), gave an
    imaginary amplitude); now the chain runs on the side tau = tau_c (1 + eps^2) (CONTROL_SIDE = -1) and gives
    Bando's OV kinks as in a = 1/tau (ov_bando's constants), and the binodal, followed upward in tau (phase-diagram
    refused it before), is ov_bando's at a = 1/tau."""
    text = ('from sympy import symbols, tanh\n\nh, v = symbols("h v", real=True)\ntau = symbols("tau", positive=True)\n'
            'F = (tanh(h - 2) + tanh(2) - v) / tau\nparameters = {tau: 0.4}\ncontrol = tau\n')
    mod = derived(tmp_path, "ov_tau", text)
    assert mod.CONTROL_C == pytest.approx(0.5, abs=1e-12) and mod.H_C == pytest.approx(2.0, abs=1e-12)
    assert mod.REDUCTION == "mKdV" and mod.CONTROL_SIDE == -1
    bando = load_generated("ov_bando")
    for name in ("THETA_PLUS", "THETA_MINUS", "GAMMA_STAR", "AMPLITUDE", "BETA"):
        assert getattr(mod, name) == pytest.approx(getattr(bando, name), rel=1e-12, abs=1e-14), name
    tau = 0.5 * 1.1  # beyond the branch's start at 0.5 (1 + 0.2^2): the branch's wave there, converged in N
    mine = P.binodal(mod, [tau], tol=1e-10)  # followed upward as far as it goes: to a collision
    ref = P.binodal(bando, [1 / tau], tol=1e-10)
    for key in ("h_jam", "h_free", "v"):
        assert getattr(mine.points[0], key) == pytest.approx(getattr(ref.points[0], key), abs=1e-9), key
    assert mine.branch.stopped_by.startswith("collision") and ref.branch.stopped_by.startswith("collision")
    assert mine.branch.points[-1].a > mine.branch.points[0].a  # upward
    assert mine.collision["a"] == pytest.approx(1 / ref.collision["a"], rel=1e-9)


@pytest.mark.full
def test_a_law_with_a_step_in_dv_that_has_no_small_jam_is_refused_naming_why(tmp_path):
    """The asymmetric FVDM (the relative-speed term only while closing in, lam Heaviside(-dv) dv): its linearisation
    at the uniform flow averages the one-sided slopes (F_dv = lam/2, so Wilson & Ward's criterion gives
    kappa_c = 2 V'(h_c) - 2 F_dv = 1.5566), and no small jam
    appears just below the ring's Hopf point computed from it; the refusal says so in one line."""
    from runtime.core.errors import UsageError

    text = ('from sympy import Heaviside, symbols, tanh\nh, dv, v = symbols("h dv v", real=True)\n'
            'kappa, lam, V1, V2, C1, C2, lc = symbols("kappa lam V1 V2 C1 C2 lc", positive=True)\n'
            'F = kappa * (V1 + V2 * tanh(C1 * (h - lc) - C2) - v) + lam * Heaviside(-dv) * dv\n'
            'parameters = {kappa: 0.41, lam: 0.5, V1: 6.75, V2: 7.91, C1: 0.13, C2: 1.57, lc: 5.0}\n'
            'control = kappa\n')
    mod = derived(tmp_path, "afvdm", text)
    assert mod.REDUCTION == "none" and mod.CONTROL_C == pytest.approx(2 * mod.C0 - 2 * (0.5 / 2), rel=1e-10)
    with pytest.raises(UsageError, match=r"afvdm: no jam found at kappa = .* just below the ring's Hopf point .*; F is not "
                                         r"smooth at the uniform flow, whose linearisation averages the one-sided slopes"):
        P.phase_diagram(mod, out=tmp_path / "pd", checks=False, workers=0)
    assert not (tmp_path / "pd").exists()
