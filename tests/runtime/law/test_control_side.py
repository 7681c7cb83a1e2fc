"""A law that destabilises as its control grows (a relaxation time tau): the kink chain on the side tau = TAU_C (1 + eps^2).

The paper's model written with tau = 1/a (tests/data/gov_paper_tau_law.py) is the reference: its lattice is gov_paper's
at a = 1/tau, so its exact jams are gov_paper's, and tau_c (1 + eps^2) and a_c (1 - eps^2) differ only at eps^4, beyond
the weakly nonlinear chain, so every kink constant must be gov_paper's. derive said "internal error: TypeError ... mpc"
for such laws, then refused their kinks (REDUCTION "none")."""

from __future__ import annotations

import json
import math

import mpmath
import numpy as np
import pytest

from runtime.core.loader import load_generated
from runtime.law.travelling import travelling_wave
from runtime.traffic.travelling import travelling_wave as traffic_wave
from tests.conftest import ROOT
from tests.support.laws import derived

KINK = ("BETA", "ETA", "RHO23", "RHO32", "RHO41", "THETA_PLUS", "THETA_MINUS", "GAMMA_PLUS", "GAMMA_MINUS", "GAMMA_STAR",
        "ALPHA", "AMPLITUDE", "RELAX_C", "RELAX_WIDTH", "UV3", "UV4", "I0_PLUS", "I2_MINUS")


@pytest.fixture(scope="module")
def tau_law(tmp_path_factory):
    from derive.cli import main as derive

    out = tmp_path_factory.mktemp("tau")
    assert derive([str(ROOT / "tests" / "data" / "gov_paper_tau_law.py"), "--out", str(out)]) == 0
    return load_generated(out / "gov_paper_tau_law.py")


def test_the_tau_law_has_gov_papers_kink_constants_on_its_own_side(tau_law):
    paper = load_generated("gov_paper")
    assert tau_law.REDUCTION == "mKdV" and tau_law.CONTROL == "tau" and tau_law.CONTROL_SIDE == -1
    assert tau_law.CONTROL_C == pytest.approx(1 / paper.A_C, rel=1e-14) and tau_law.H_C == pytest.approx(paper.H_C, rel=1e-14)
    bad = {n: (getattr(tau_law, n), getattr(paper, n)) for n in KINK
           if not getattr(tau_law, n) == pytest.approx(getattr(paper, n), rel=1e-12, abs=1e-14)}
    assert not bad, bad
    assert tau_law.C0_SHIFT == 0 and tau_law.jam_velocity(0.1) == pytest.approx(paper.jam_velocity(0.1), rel=1e-13)
    # the record's side check: long waves grow at tau_c (1 + eps^2) and decay at tau_c (1 - eps^2)
    (side,) = [rec for name, rec in tau_law.VERIFICATION.items() if name.startswith("CONTROL_SIDE")]
    assert side["residual"] == 0
    # the coexistence curve on the side tau > tau_c: 1/tau = a_c (1 - x^2) + O(x^4), x = (h - h_c)/A
    for x in (0.05, 0.1, 0.2):
        hx = paper.H_C + x * paper.AMPLITUDE
        assert tau_law.coexistence_curve(hx) == pytest.approx(tau_law.CONTROL_C * (1 + x * x), rel=1e-14)
        assert abs(1 / tau_law.coexistence_curve(hx) - paper.coexistence_curve(hx)) < 2 * paper.A_C * x**4


def test_the_tau_laws_jams_on_one_ring_are_gov_papers_at_tau_equal_1_over_a(tau_law):
    """jam_branch follows the jams upward in tau from the ring's Hopf point: the ring's lattice is gov_paper_law's at
    a = 1/tau, so the Hopf point is 1/a_H and every jam the same wave (its speed; its profile up to the phase, which
    the two starts, a_H (1 - 1e-3) and tau_H (1 + 1e-3), set differently)."""
    from runtime.law.jams import jam_branch
    from runtime.traffic import phase as P

    law = load_generated("gov_paper_law")
    a_c, n_cars = law.CONTROL_C, 48
    a_values = [0.97 * a_c, 0.93 * a_c]
    down = jam_branch(law, n_cars, law.H_C, a_values)
    up = jam_branch(tau_law, n_cars, law.H_C, [1 / a for a in a_values[::-1]])  # any order: solved from tau_H upward
    assert up.hopf == pytest.approx(1 / down.hopf, rel=1e-12) and up.hopf > tau_law.CONTROL_C
    assert up.stopped_by.startswith("reached") and len(up.records) == len(down.records) == 2
    for a_rec, t_rec in zip(down.records, up.records, strict=True):
        assert t_rec.a == pytest.approx(1 / a_rec.a, rel=1e-15) and t_rec.p == a_rec.p and t_rec.residual < 1e-10
        assert t_rec.v == pytest.approx(a_rec.v, rel=1e-10) and t_rec.c == pytest.approx(a_rec.c, rel=1e-10)
        spectra = [np.abs(np.fft.rfft(r.wave.f)) for r in (a_rec, t_rec)]
        assert np.max(np.abs(spectra[0] - spectra[1])) / len(a_rec.wave.f) < 1e-10
    # the spinodal: unstable for tau above tau_n(h) = 1 / a_n(h)
    gov = load_generated("gov_paper")
    assert P.spinodal_headways(tau_law, 1 / (0.8 * a_c)) == pytest.approx(P.spinodal_headways(gov, 0.8 * a_c), abs=1e-10)


def test_control_values_on_the_stable_side_are_refused_in_one_line(tau_law, tmp_path):
    from runtime.core.errors import UsageError
    from runtime.law.jams import jam_branch
    from runtime.traffic import phase as P
    from runtime.traffic.travelling import TravellingWaveError

    with pytest.raises(UsageError, match=r"gov_paper_tau_law: phase-diagram's jams lie above tau_c = 0\.610253, where the "
                                         r"uniform flow near h_c is unstable; got 0\.6 \(--a, --a-fundamental\) on the stable side"):
        P.phase_diagram(tau_law, [0.7, 0.6], out=tmp_path / "pd", checks=False, workers=0)
    with pytest.raises(UsageError, match=r"gov_paper: phase-diagram's jams lie below a_c = 1\.63866.*got 1\.7 "):
        P.phase_diagram(load_generated("gov_paper"), [1.5], a_fundamental=1.7, out=tmp_path / "pd", workers=0)
    assert not (tmp_path / "pd").exists()
    with pytest.raises(TravellingWaveError, match=r"gov_paper_tau_law: tau = 0\.612 is not above the ring's Hopf point"):
        jam_branch(tau_law, 48, tau_law.H_C, [0.612, 0.7])  # tau_H = 0.6129 on 48 cars
    with pytest.raises(ValueError, match=r"tau = 0\.6 is not above tau_c = 0\.610253.*no unstable headways"):
        P.spinodal_headways(tau_law, 0.6)
    with pytest.raises(UsageError, match=r"gov_paper_tau_law: phase-diagram's jams lie above tau_c .* got 0\.6 \(a_values\)"):
        P.binodal(tau_law, [0.7, 0.6])  # said "TaskError: ... math domain error"
    with pytest.raises(UsageError, match=r"gov_paper_tau_law: phase-diagram's near-critical check needs 0 < eps < 1 "
                                         r"\(eps = 0 is the critical point itself, where no jam is\), got 0, 1\.5"):
        P.phase_diagram(tau_law, [0.7], near_critical_eps=(0, 0.1, 1.5), out=tmp_path / "pd", workers=0)
    with pytest.raises(UsageError, match=r"near-critical check needs 0 < eps < 1 .* got 0\.0"):
        P.near_critical(tau_law, (0.0,))  # looked for a ring long enough for kinks of width 1/eps forever
    with pytest.raises(ValueError, match=r"first_ring needs eps > 0"):
        P.first_ring(0.0)
    assert not (tmp_path / "pd").exists()


def test_the_side_helpers_measure_eps_into_the_unstable_side(tau_law):
    """The phase diagram's frame for a law destabilised as tau grows: eps of tau_c (1 + eps^2), the values ordered from
    tau_c upward, the default table at tau_c / fraction; a module without CONTROL_SIDE takes -1 from its growth rate."""
    from types import ModuleType

    from runtime.law.frame import control_at, control_side
    from runtime.traffic import phase_theory as T

    tau_c = tau_law.CONTROL_C
    assert T.control_side(tau_law) == -1 and T.drag_at(tau_law, 0.1) == control_at(tau_law, 0.1) == tau_c * (1 + 0.01)
    assert T.eps_of(tau_law, T.drag_at(tau_law, 0.3)) == pytest.approx(0.3, rel=1e-15)
    assert T.beyond(tau_law, 0.7, 0.65) and not T.beyond(tau_law, 0.65, 0.7)
    assert T.unstable_first(tau_law, [0.9, 0.7, 0.8]) == [0.7, 0.8, 0.9]
    assert T.relative_drag(tau_law, 0.5) == pytest.approx(2 * tau_c, rel=1e-15)
    with pytest.raises(ValueError, match="math domain error"):
        T.eps_of(tau_law, 0.9 * tau_c)
    old = ModuleType("old")
    old.__dict__.update({k: v for k, v in vars(tau_law).items() if k not in ("__name__", "CONTROL_SIDE")})
    assert control_side(old) == -1


@pytest.mark.full
def test_the_tau_laws_phase_diagram_is_gov_papers_at_tau_equal_1_over_a(tau_law, tmp_path):
    """The whole record, followed upward in tau: the binodal (its branch through the table), the spinodal crossing, the
    near-critical row and the fundamental diagram at tau = 1 / (0.9 a_c), against gov_paper's traffic path at a = 1/tau."""
    from runtime.traffic import phase as P
    from runtime.traffic.continuation import start
    from runtime.traffic.spinodal import spinodal_crossings

    gov = load_generated("gov_paper")
    fractions = (0.9, 0.7)
    path = P.phase_diagram(tau_law, [1 / (x * gov.A_C) for x in fractions], out=tmp_path / "pd", tol=1e-10,
                           a_fundamental=1 / (fractions[0] * gov.A_C),
                           near_critical_eps=(0.1,), sweep={"n_cars": 40, "t_run": 100.0, "seed": 2}, workers=0)
    data = json.loads(path.read_text(encoding="utf-8"))
    ref = P.binodal(gov, [x * gov.A_C for x in fractions], tol=1e-10, a_stop=0.65 * gov.A_C)
    assert data["metadata"]["constants"]["control_side"] == -1 and data["branch"]["points"][-1]["a"] > 1 / (0.7 * gov.A_C)
    rows = sorted(data["binodal"], key=lambda r: r["a"])
    for row, point in zip(rows, ref.points, strict=True):
        assert row["a"] == pytest.approx(1 / point.a, rel=1e-14)
        for key in ("h_jam", "h_free", "v"):
            assert row[key] == pytest.approx(getattr(point, key), abs=1e-9), key
        eps = math.sqrt(row["a"] / tau_law.CONTROL_C - 1)  # eq. (coex) in the tau frame: h_c -+ A eps
        assert row["theory_h_free"] == pytest.approx(tau_law.H_C + tau_law.AMPLITUDE * eps, rel=1e-14)
    (cross,) = data["spinodal_crossings"]
    (ref_cross,) = spinodal_crossings(gov, ref.branch)
    assert cross["side"] == ref_cross["side"] == "jam" and cross["a"] == pytest.approx(1 / ref_cross["a"], rel=1e-8)
    assert cross["spinodal_outside_above"] is False and ref_cross["spinodal_outside_above"] is True
    (row,) = data["near_critical"]["rows"]  # at tau_c (1 + eps^2), eps = 0.1: gov_paper's exact plateaus at a = 1/tau
    assert row["a"] == pytest.approx(tau_law.CONTROL_C * 1.01, rel=1e-15)
    a = 1 / row["a"]
    exact = P.converge_in_n(start(gov, P.eps_of(gov, a), P.first_ring(P.eps_of(gov, a))), tol=1e-10)
    assert (row["h_jam"], row["h_free"]) == pytest.approx((exact.h_jam, exact.h_free), abs=1e-9)
    # eq. (coex) in the tau frame misses the exact plateaus' tau by O(eps^3) (d tau_coex / dh = O(eps)); bound 0.2 eps^2 tau_c
    assert max(abs(row["delta_a_jam"]), abs(row["delta_a_free"])) < 0.2 * 0.1**2 * tau_law.CONTROL_C
    fd = data["fundamental"]
    assert fd["a"] == pytest.approx(1 / (0.9 * gov.A_C), rel=1e-15)
    assert (fd["spinodal"]["h_lo"], fd["spinodal"]["h_hi"]) == pytest.approx(P.spinodal_headways(gov, 0.9 * gov.A_C), abs=1e-10)
    summary = (path.parent / "phase_diagram.md").read_text(encoding="utf-8")
    assert "(tau = tau_c (1 + eps^2))" in summary and "spinodal crosses the binodal on the jam side at tau = " in summary
    assert "## Fundamental diagram at tau = 1.111 tau_c" in summary
    assert (path.parent / "phase_diagram.png").is_file() and (path.parent / "fundamental_diagram.png").is_file()


@pytest.mark.full
def test_the_wrong_side_is_caught_by_the_record(tau_law):
    """The kink chain carried out on the stable side (side +1, as before) selects gamma* = -0.5741887 (gov_paper's
    gamma* with the sign of the side), which reduce_law refuses (no real amplitude); a reduction labelled with the
    wrong side fails the record's side check."""
    from dataclasses import replace

    import sympy as sp

    from derive.law.reduction import reduce_law, verify_reduction
    from derive.model import load_model

    model = load_model(ROOT / "tests" / "data" / "gov_paper_tau_law.py")
    (tau,) = [s for s in model.functions["F"].free_symbols if s.name == "tau"]
    exact = tau_law.CONSTANTS_30  # the critical point to 30 digits (the reduction checks F = 0 there)
    at, h_c, v_c = {tau: sp.Rational(exact["CONTROL_C"])}, mpmath.mpf(exact["H_C"]), mpmath.mpf(exact["V_C"])
    with pytest.raises(ValueError, match=r"reduce_law: the selected gamma\* = -0\.57419 is not > 0: no kink-antikink pair"):
        reduce_law(model.functions["F"], at, h_c, v_c, control=tau, side=1)
    red = replace(reduce_law(model.functions["F"], at, h_c, v_c, control=tau, side=-1), side=1)
    record = verify_reduction(model.functions["F"], at, h_c, v_c, red, control=tau)
    (side,) = [rec for name, rec in record.items() if name.startswith("CONTROL_SIDE")]
    assert side["residual"] == 1 and side["tolerance"] == 0
    with pytest.raises(ValueError, match=r"reduce_law: side must be \+1 or -1"):
        reduce_law(model.functions["F"], at, h_c, v_c, control=tau, side=0)


def test_eps_is_measured_into_the_unstable_side():
    from types import SimpleNamespace

    from runtime.law.frame import control_at

    assert control_at(SimpleNamespace(CONTROL_C=0.5, CONTROL_SIDE=-1), 0.5) == 0.625
    assert control_at(SimpleNamespace(CONTROL_C=2.0, CONTROL_SIDE=1), 0.5) == 1.5
    assert control_at(SimpleNamespace(CONTROL_C=2.0), 0.5) == 1.5  # a module generated before CONTROL_SIDE


@pytest.mark.full
@pytest.mark.parametrize(("eps", "n_cars"), [(0.25, 64)])
def test_eps_puts_the_tau_law_on_its_unstable_side(tau_law, eps, n_cars):
    """travelling_wave(eps) solves at tau = TAU_C (1 + eps^2): gov_paper's wave at a = 1/tau, i.e. at eps' with
    1 - eps'^2 = 1/(1 + eps^2); simulate(eps) binds the same tau."""
    from runtime.law.simulate import simulate

    law = travelling_wave(tau_law, eps, n_cars)
    paper = load_generated("gov_paper")
    uv = traffic_wave(paper, math.sqrt(eps**2 / (1 + eps**2)), n_cars, p=law.p)
    assert law.residual < 1e-10 and law.v == pytest.approx(uv.v, rel=1e-10)
    assert np.max(np.abs(np.abs(np.fft.rfft(law.f)) - np.abs(np.fft.rfft(uv.f)))) / len(law.f) < 1e-10
    run = simulate(tau_law, 16, eps=eps, t_max=1.0, seed=1)
    assert run.metadata["model_parameters"]["tau"] == pytest.approx(tau_law.CONTROL_C * (1 + eps**2), rel=1e-15)


@pytest.fixture(scope="module")
def idm_q(tmp_path_factory):
    """The IDM written in q = 1/a (KdV, CONTROL_SIDE = -1)."""
    text = ("from sympy import sqrt, symbols\n\nh, dv, v = symbols('h dv v', real=True)\n"
            "q, b, v0, T, s0, l = symbols('q b v0 T s0 l', positive=True)\na = 1 / q\n"
            "s_star = s0 + v * T - v * dv / (2 * sqrt(a * b))\n"
            "F = a * (1 - (v / v0) ** 4 - (s_star / (h - l)) ** 2)\n"
            "parameters = {q: 1.37, b: 1.67, v0: 33.3, T: 1.6, s0: 2, l: 5}\ncontrol = q\n")
    return derived(tmp_path_factory.mktemp("idm_q"), "idm_q", text)


@pytest.mark.full
def test_a_kdv_law_that_destabilises_upward_has_its_soliton_on_that_side(idm_q):
    """The IDM written in q = 1/a (KdV): CONTROL_SIDE = -1 and KDV's control_side = -1 (the soliton on the unstable side
    q > q_c), so travelling_wave(eps) starts from it at q_c (1 + eps^2), and finds the IDM's own wave at a = 1/q (before,
    eps put q on the stable side and the soliton guess was refused)."""
    mod, idm = idm_q, load_generated("idm")
    assert mod.REDUCTION == "KdV" and mod.CONTROL_SIDE == -1 and mod.KDV["control_side"] == -1
    assert mod.CONTROL_C == pytest.approx(1 / idm.CONTROL_C, rel=1e-13)
    eps, n_cars = 0.1, 400
    wave = travelling_wave(mod, eps, n_cars)
    ref = travelling_wave(idm, math.sqrt(eps**2 / (1 + eps**2)), n_cars, p=wave.p)
    assert wave.residual < 1e-10 and wave.v == pytest.approx(ref.v, rel=1e-10)
    # the same profile up to its phase (grid extremes of two phases differ)
    assert np.max(np.abs(np.abs(np.fft.rfft(wave.f)) - np.abs(np.fft.rfft(ref.f)))) / len(wave.f) < 1e-9


@pytest.mark.full
def test_a_kdv_law_that_destabilises_upward_has_the_idms_ring_jams_in_its_phase_diagram(idm_q, tmp_path):
    """phase-diagram of the IDM in q = 1/a (the KdV record of runtime.law.jam_diagram): the sweeps' ring's Hopf point
    is 1/a_H of the IDM's, its jams are the IDM's at a = 1/q (jam_branch of generated/idm.py, run here), and the
    density sweeps find jams between the ring jam's extremes."""
    from runtime.law.jams import jam_branch
    from runtime.traffic import phase as P

    idm, n_cars = load_generated("idm"), 40
    a_values = [0.9 * idm.CONTROL_C, 0.8 * idm.CONTROL_C]
    path = P.phase_diagram(idm_q, [1 / (0.999 * idm.CONTROL_C), *(1 / a for a in a_values)], out=tmp_path / "pd",
                           a_fundamental=1 / a_values[-1], sweep={"n_cars": n_cars, "t_run": 300.0, "seed": 3}, workers=0)
    jams = json.loads(path.read_text(encoding="utf-8"))["ring_jams"]
    ref = jam_branch(idm, n_cars, idm.H_C, a_values)
    assert jams["hopf"] == pytest.approx(1 / ref.hopf, rel=1e-12)
    assert jams["above_hopf"] == pytest.approx([1 / (0.999 * idm.CONTROL_C)], rel=1e-15)  # 0.999 a_c: no jam on 40 cars
    for row, rec in zip(jams["rows"], ref.records, strict=True):
        assert row["a"] == pytest.approx(1 / rec.a, rel=1e-15) and row["v"] == pytest.approx(rec.v, rel=1e-10)
        assert row["amplitude"] == pytest.approx(rec.amplitude, rel=1e-5)  # grid extremes of two phases of one wave
    summary = (path.parent / "phase_diagram.md").read_text(encoding="utf-8")
    assert "The ring's Hopf point: q = " in summary and "(at it or on its stable side)" in summary


# a-form and tau-form (tau = 1/a) of one law: the same flow, so the same critical point and every kink constant
PAIRS = {
    # V_e with two inflections: the critical point is the one the flow meets first on its unstable side, the
    # largest a_n and so the smallest tau_n (the tau form took the largest tau_n, h_c = 4.19, and found no kinks)
    "two inflections": "(tanh(h - 2) + tanh(2) + (tanh(h - 6) + tanh(6)) / 2)",
    # V_e depending on the control (V (1 + k/a) = V (1 + k tau)): c0 moves with it, so C0_SHIFT = k V'/a_c != 0
    "V_e of the control": "(tanh(h - 2) + tanh(2)) * (1 + CONTROL_TERM / 10)",
}


def _law_text(name: str, body: str, tau_form: bool) -> str:
    control, default = ("tau", "0.6") if tau_form else ("a", "1.5")
    ve = body.replace("CONTROL_TERM", "tau" if tau_form else "1 / a")
    F = f"({ve} - v) / tau" if tau_form else f"a * ({ve} - v)"
    return (f"from sympy import symbols, tanh\n\nh, v = symbols('h v', real=True)\n{control} = symbols('{control}', "
            f"positive=True)\nF = {F}\nparameters = {{{control}: {default}}}\ncontrol = {control}\nname = '{name}'\n")


@pytest.mark.full
@pytest.mark.parametrize("case", list(PAIRS))
def test_the_a_and_tau_forms_of_a_law_agree(tmp_path, case):
    a, t = (derived(tmp_path, f"law_{form}", _law_text(f"law_{form}", PAIRS[case], form == "tau")) for form in ("a", "tau"))
    assert a.REDUCTION == t.REDUCTION == "mKdV" and (a.CONTROL_SIDE, t.CONTROL_SIDE) == (1, -1)
    assert t.CONTROL_C == pytest.approx(1 / a.CONTROL_C, rel=1e-13) and t.H_C == pytest.approx(a.H_C, rel=1e-13)
    bad = {n: (getattr(t, n), getattr(a, n)) for n in (*KINK, "C0_SHIFT")
           if not getattr(t, n) == pytest.approx(getattr(a, n), rel=1e-11, abs=1e-14)}
    assert not bad, bad
    if case == "V_e of the control":
        assert a.C0_SHIFT == pytest.approx(0.1 * 1.0 / a.CONTROL_C, rel=1e-12)  # k V'(h_c) / a_c, V'(2) = 1
